"""A custom gear from scratch: gear file, linear stability, Hopf points, simulation, stresses.

Run it as ``python examples/custom_gear.py [OUT_DIR]``.  It writes the gear file
``regional.toml`` into OUT_DIR (default: a temporary folder that is removed afterwards) and
nothing anywhere else, then

1. reads the file back with :func:`shimmylab.io.gearfile.load_gear` and
   :func:`~shimmylab.io.gearfile.load_structure` (the gear and its strut station);
2. prints the eigenmodes of straight rolling at one operating point;
3. locates the linear Hopf points in V at a few vertical forces;
4. simulates one operating point inside the unstable range and prints the summary;
5. evaluates the strut stresses and fatigue life of that motion on the file's station.

The gear is illustrative: a lighter nose gear than Table 1 of Thota et al. (2009), with every
one of the 16 parameters given explicitly (no preset values are used).
"""

from __future__ import annotations

import math
import sys
import tempfile
from pathlib import Path

import shimmylab as sl
from shimmylab.analyses.stability import modes
from shimmylab.analyses.stress import shimmy_stress
from shimmylab.io.gearfile import load_gear, load_structure

GEAR_FILE = """\
name = "regional jet nose gear (illustrative)"

[gear]
e        = "10 cm"          # caster length
lg       = "2.0 m"          # gear height
k_psi    = "2.5e5 N m/rad"  # torsional stiffness of strut
c_psi    = "220 N m s/rad"  # torsional damping of strut
Iz       = "60 kg m^2"      # moment of inertia of strut about Z
k_delta  = "4.0e6 N m/rad"  # lateral bending stiffness of strut
c_delta  = "250 N m s/rad"  # lateral bending damping of strut
Ix       = "350 kg m^2"     # moment of inertia of strut about X
phi      = "7 deg"          # rake angle
R        = "0.30 m"         # radius of nose wheel
h        = "8 cm"           # contact patch length
c_lambda = "400 N m^2/rad"  # damping coefficient of elastic tyre
k_alpha  = "1.0 m/rad"      # self-aligning coefficient of tyre
k_lambda = 0.002            # restoring coefficient of tyre, 1/rad
L        = "0.25 m"         # relaxation length
alpha_m  = "10 deg"         # self-aligning moment limit

[[station]]
name = "strut root"
D = "150 mm"
t = "14 mm"
material = "AISI 4340"
Kt = 1.5
"""

FZ_LEVELS = (50e3, 100e3, 150e3)  # N


def run(out_dir: Path) -> None:
    path = out_dir / "regional.toml"
    path.write_text(GEAR_FILE, encoding="utf-8")
    gear = load_gear(path)
    (station,), _ = load_structure(path)
    model = sl.get_model("thota2009")
    print(f"gear: {gear.name}")
    print(f"  c_psi = {gear.c_psi:g} N m s/rad, phi = {math.degrees(gear.phi):.2f} deg, "
          f"e = {gear.e:g} m")
    print(f"  station: {station.name}, D = {station.D_m * 1e3:.1f} mm, "
          f"t = {station.t_m * 1e3:.1f} mm, {station.material.name}")

    V, Fz = 40.0, 100e3
    m = modes(model, model.param_vector(gear, V, Fz))
    print(f"straight rolling at V = {V:g} m/s, Fz = {Fz / 1e3:g} kN:")
    for name, lam, f_hz in zip(m.names, m.eigenvalues, m.frequency_Hz, strict=True):
        if lam.imag < 0:  # one of each complex-conjugate pair
            continue
        print(f"  {name:<10} Re = {lam.real:+9.4f} 1/s, f = {f_hz:7.3f} Hz")

    for level in FZ_LEVELS:
        points = sl.linear_hopf_points(model, gear, level, V_min=0.5, V_max=250.0)
        text = ", ".join(f"{h.mode} {h.V:.3f} m/s ({h.frequency_Hz:.2f} Hz)" for h in points)
        print(f"Hopf points at Fz = {level / 1e3:g} kN: {text or 'none'}")

    traj = sl.simulate(V, Fz, gear=gear, t_end=20.0, x0={"psi": 0.01})
    s = traj.summary()
    print(f"simulation at V = {V:g} m/s, Fz = {Fz / 1e3:g} kN, 20 s: {s.motion}, "
          f"f = {s.frequency_Hz['psi']:.2f} Hz, "
          f"psi amplitude {math.degrees(s.amplitude['psi']):.2f} deg")

    rep = shimmy_stress(V, Fz, model=model, gear=gear, section=station, t_settle=20.0)
    life_h = rep.seconds_to_failure / 3600 if rep.seconds_to_failure else math.inf
    print(f"stress at {station.name}: M_t amplitude {rep.loads['M_t']['amplitude'] / 1e3:.2f} "
          f"kN m, von Mises max {rep.von_mises_max_Pa / 1e6:.1f} MPa, "
          f"safe life {life_h:.3g} h of continuous shimmy")


def main(argv: list[str]) -> None:
    if len(argv) > 1:
        out = Path(argv[1])
        out.mkdir(parents=True, exist_ok=True)
        run(out)
    else:
        with tempfile.TemporaryDirectory(prefix="shimmylab-example-") as tmp:
            run(Path(tmp))


if __name__ == "__main__":
    main(sys.argv)
