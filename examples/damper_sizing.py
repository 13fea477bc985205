"""Damper sizing: the torsional damping cψ that keeps straight rolling stable over an envelope.

Run it as ``python examples/damper_sizing.py``.  It prints

1. the stabilising range of cψ over V 5–150 m/s × Fz 30–180 kN (``damper_study``) and the
   critical operating point of its lower end c_min;
2. at that point's Fz and with cψ = 0.9 c_min, the Hopf boundaries V_c of straight rolling
   and their sensitivity dV_c/dcψ (implicit differentiation of the Hopf system);
3. a check by simulation at the critical point with cψ = 0.9 c_min and 1.1 c_min: the
   critical mode's linear growth rate and the amplitude of ψ at the start and the end of the run.

It writes nothing.  With the compiled model in the cache it runs in about 10 s.
"""

from __future__ import annotations

import numpy as np

import shimmylab as sl
from shimmylab.analyses.damper import damper_study
from shimmylab.analyses.sensitivity import hopf_sensitivity
from shimmylab.analyses.stability import modes
from shimmylab.results import Trajectory

V_ENVELOPE = (5.0, 150.0)  # m/s
FZ_ENVELOPE = (30e3, 180e3)  # N
C_SEARCH = (0.0, 6000.0)  # N m s/rad


def psi_amplitude(traj: Trajectory, t0: float, t1: float) -> float:
    """Half the peak-to-peak range of ψ (rad) over t0 <= t <= t1."""
    sel = (traj.t >= t0) & (traj.t <= t1)
    psi = traj.x[sel, traj.model.state_names.index("psi")]
    return 0.5 * float(psi.max() - psi.min())


def main() -> None:
    model = sl.get_model("thota2009")
    gear = sl.preset("thota2009")

    study = damper_study(model, gear, V=V_ENVELOPE, Fz=FZ_ENVELOPE, c_psi=C_SEARCH)
    low = study.min_point
    print(f"envelope: V {V_ENVELOPE[0]:g}-{V_ENVELOPE[1]:g} m/s, "
          f"Fz {FZ_ENVELOPE[0] / 1e3:g}-{FZ_ENVELOPE[1] / 1e3:g} kN")
    print(f"stable for c_psi in [{study.c_min:.1f}, {study.c_max:.1f}] N m s/rad")
    print(f"c_min critical point: {low.mode} Hopf at V = {low.V:.3f} m/s, "
          f"Fz = {low.Fz / 1e3:.1f} kN ({low.source})")
    print(f"c_max critical point: {study.max_point.mode} Hopf at V = {study.max_point.V:.3f} m/s, "
          f"Fz = {study.max_point.Fz / 1e3:.1f} kN")

    # Sensitivity of the Hopf boundaries to cψ, a little below c_min at the critical Fz: the
    # torsional mode is unstable on a short interval of V, which closes as cψ grows.
    weak = gear.replace(c_psi=0.9 * study.c_min)
    sens = hopf_sensitivity(model, weak, low.Fz, V_min=V_ENVELOPE[0], V_max=V_ENVELOPE[1])
    print(f"Hopf boundaries at Fz = {low.Fz / 1e3:.1f} kN, c_psi = 0.9 c_min:")
    for b in sens.boundaries:
        side = "destabilising" if b.crossing > 0 else "stabilising"
        print(f"  {b.mode} V_c = {b.V:.3f} m/s ({side}), "
              f"dV_c/dc_psi = {b['c_psi'].dV_dp:+.4f} m/s per N m s/rad")

    # Check by simulation at the critical point.
    for factor in (0.9, 1.1):
        g = gear.replace(c_psi=factor * study.c_min)
        p = model.param_vector(g, low.V, low.Fz)
        growth = float(modes(model, p).of(low.mode).real)
        traj = sl.simulate(low.V, low.Fz, gear=g, t_end=20.0, x0={"psi": 0.01})
        a0, a1 = psi_amplitude(traj, 0.0, 1.0), psi_amplitude(traj, 19.0, 20.0)
        verdict = "grows" if a1 > a0 else "decays"
        print(f"c_psi = {factor:.1f} c_min: {low.mode} Re(lambda) = {growth:+.5f} 1/s, "
              f"psi amplitude {np.degrees(a0):.3f} deg -> {np.degrees(a1):.3f} deg ({verdict})")


if __name__ == "__main__":
    main()
