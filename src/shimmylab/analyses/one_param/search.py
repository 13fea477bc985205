"""Orbit branches that no Hopf point of the window reaches (paper Fig. 4).

:func:`isolated_branches` reaches them from the Hopf points of another force (an isola, as
at 650 kN); :func:`attractor_branches` continues the periodic motion a long simulation
settles on where straight rolling is unstable and no known branch has a stable orbit.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from shimmylab.analyses.one_param.branches import duplicate, join_branches, on_known
from shimmylab.analyses.one_param.equilibria import equilibrium_branch
from shimmylab.analyses.one_param.inputs import check_mesh, check_range, describe, si_key
from shimmylab.analyses.one_param.orbits import orbit_branch
from shimmylab.analyses.one_param.windows import both_ways
from shimmylab.analyses.simulation import default_model
from shimmylab.errors import InputError
from shimmylab.model.params import Gear, default_gear
from shimmylab.progress import Progress
from shimmylab.results import Branch

if TYPE_CHECKING:
    from shimmylab.model.base import Model


def isolated_branches(
    model: Model,
    gear: Gear,
    Fz: float,
    mode: str,
    *,
    lower: float = 0.5,
    upper: float = 180.0,
    known: list[Branch] | None = None,
    step: float = 50e3,
    ntst: int = 40,
    ncol: int = 4,
    on_progress: Progress | None = None,
    counts: dict[str, int] | None = None,
    fixed: dict[str, float] | None = None,
) -> list[Branch]:
    """Orbit branches of ``mode`` at force ``Fz`` that no Hopf point of this force reaches.

    Walks the vertical force away from ``Fz`` in steps of ``step`` (first down, then up)
    until straight rolling has a Hopf point of ``mode`` in the velocity window; follows the
    orbits born there; takes the largest stable orbit (the largest one if none is stable);
    continues it in Fz at fixed V back to ``Fz``; and from there continues it in V.  The
    result is dropped if it duplicates a branch in ``known`` (same V, same period).

    Returns
    -------
    list of Branch
        The V-branch found at ``Fz`` (empty if none).
    """
    from shimmylab.analyses.stability import linear_hopf_points
    from shimmylab.model.base import NoEquilibriumError

    check_mesh(ntst, ncol)
    for sign in (-1, 1):
        for k in range(1, 20):
            ref = Fz + sign * k * step
            if ref < 0 or ref > 2e6:
                break
            try:
                hopf = [h for h in linear_hopf_points(model, gear, ref, lower, upper)
                        if h.mode == mode]
            except NoEquilibriumError:
                break  # no straight rolling at this force (nor, as a rule, further out)
            if not hopf:
                continue
            eq = equilibrium_branch(model, gear, "V", lower, upper, Fz=ref, fixed=fixed)
            hs = [h for h in eq.of_kind("H") if h.data.get("mode") == mode]
            if not hs:
                continue
            base = orbit_branch(model, gear, hs[0], "V", lower=lower, upper=upper, Fz=ref,
                                ntst=ntst, ncol=ncol, fixed=fixed)
            stable = np.nonzero(base["stable"])[0]
            pool = stable if stable.size else np.arange(len(base))
            i = int(pool[np.argsort(base["V"][pool])[pool.size // 2]])  # mid-window orbit
            v0 = float(base["V"][i])
            path = orbit_branch(model, gear, (base, i), "Fz", lower=min(ref, Fz),
                                upper=max(ref, Fz), V=v0, ntst=ntst, ncol=ncol, fixed=fixed)
            if path.stop != "boundary" or abs(path["Fz"][-1] - Fz) > 1e-6 * max(Fz, 1.0):
                continue  # lost on the way: try a force further away
            found = orbit_branch(model, gear, (path, len(path) - 1), "V", lower=lower,
                                 upper=upper, Fz=Fz, ntst=ntst, ncol=ncol, on_progress=on_progress,
                                 counts=counts, mode=mode, fixed=fixed)
            if found.stop != "closed loop" and "closed" not in found.message:
                back = orbit_branch(model, gear, (path, len(path) - 1), "V", lower=lower,
                                    upper=upper, Fz=Fz, ntst=ntst, ncol=ncol,
                                    on_progress=on_progress, counts=counts, mode=mode,
                                    direction=-1, fixed=fixed)
                found = join_branches(back, found)
            found.attrs["reached_from"] = {"Fz_N": ref, "V_m_s": v0, "mode": mode}
            if duplicate(found, known or []):
                continue  # a branch already known (near the top of Ht the mode names
                # of the two pairs swap): look further away for the one asked for
            return [found]
    return []


def attractor_branches(
    model: Model | None = None,
    gear: Gear | None = None,
    parameter: str = "V",
    lower: float = 0.5,
    upper: float = 180.0,
    *,
    at: float,
    x_eq: np.ndarray | None = None,
    known: list[Branch] | None = None,
    V: float = 40.0,
    Fz: float = 150e3,
    ntst: int = 40,
    ncol: int = 4,
    on_progress: Progress | None = None,
    counts: dict[str, int] | None = None,
    fixed: dict[str, float] | None = None,
) -> tuple[list[Branch], list[str]]:
    """The orbit branch through the motion a long simulation settles on at ``parameter =
    at``, continued in both directions within ``[lower, upper]``.

    The simulation starts from the equilibrium ``x_eq`` (default straight rolling x*(p))
    displaced along its most unstable eigenvector by 10⁻³ in the largest position
    coordinate of an oscillatory group, and runs until that
    displacement has had time to grow a thousandfold twice over and 300 periods of the
    oscillation more (at most 300 s).  Nothing is simulated where the equilibrium is
    stable at ``at`` or a ``known`` branch has a stable orbit there.

    Returns
    -------
    branches, notes
        The branch found (none if the motion is a known orbit, or no periodic orbit) and
        notes on what was found instead of a periodic orbit.
    """
    from shimmylab.analyses.simulation import STRAIGHT_ROLLING, simulate, summarize

    model = model or default_model()
    gear = gear or default_gear(model)
    lo, hi = check_range(parameter, lower, upper)
    lo, hi = min(lo, hi), max(lo, hi)
    known = list(known or [])
    if any(_stable_at(b, parameter, at) for b in known):
        return [], []
    ops = {"V": V, "Fz": Fz}
    over = {k: v for k, v in (fixed or {}).items() if k not in ops}
    if parameter in ops:
        ops[parameter] = at
    else:
        over[parameter] = at
    p = model.param_vector(gear, ops["V"], ops["Fz"], **over)
    x_eq = model.straight_rolling(p) if x_eq is None else np.asarray(x_eq, dtype=float)
    lam, vecs = np.linalg.eig(model.compiled().jac(x_eq, p))
    k = int(np.argmax(lam.real))
    if lam[k].real <= 0:
        return [], []
    v = np.real(vecs[:, k]) if np.any(np.real(vecs[:, k])) else np.imag(vecs[:, k])
    # 10⁻³ in the largest position of an oscillatory group (its first state; velocities
    # are ω times larger and would make the displacement tiny)
    where_pos = [idx[0] for g, idx in model.groups.items() if g in model.oscillatory_groups]
    size = float(np.max(np.abs(v[where_pos]))) if where_pos else 0.0
    largest = float(np.max(np.abs(v)))
    # (a mode with next to no displacement, e.g. a real one in the rates: its largest part)
    x0 = x_eq + 1e-3 * v / (size if size > 1e-6 * largest else largest)
    period = 2 * np.pi / abs(lam[k].imag) if lam[k].imag != 0 else 1.0 / lam[k].real
    t_end = float(min(2 * np.log(1e3) / lam[k].real + 300 * period, 300.0))
    where = describe(parameter, at)
    traj = simulate(ops["V"], ops["Fz"], gear=gear.replace(**over) if over else gear,
                    model=model, x0=x0, t_end=t_end, dt_out=period / 25)
    if traj.status != "success":
        return [], [f"a simulation at {where} from straight rolling (unstable there) did not "
                    f"finish ({traj.message}): no orbit branch was continued from it"]
    motion = summarize(traj).motion
    if motion == STRAIGHT_ROLLING or not motion.endswith("shimmy"):
        return [], [f"straight rolling is unstable at {where}, but a simulation of "
                    f"{t_end:.3g} s from it settles on no periodic orbit ({motion}): no orbit "
                    f"branch was continued from it"]
    try:
        found = both_ways(model, gear, traj, parameter, lo, hi, counts=counts, ntst=ntst,
                          ncol=ncol, on_progress=on_progress, fixed=fixed, V=ops["V"],
                          Fz=ops["Fz"])
    except InputError as err:
        return [], [f"a simulation at {where} settles on {motion}, but no periodic orbit "
                    f"could be started from its last period: {err}"]
    if on_known(found, sorted({0, len(found) // 2}), known):
        return [], []
    found.attrs["found_by"] = {"simulation": motion, "parameter": parameter,
                               si_key(parameter): at, "t_end_s": t_end}
    found.attrs["notes"] = [f"found by a simulation at {where}, which settles on {motion} (no "
                            f"orbit branch found before passes there stable), and continued "
                            f"from it"]
    return [found], []


def _stable_at(b: Branch, parameter: str, at: float) -> bool:
    """Whether orbit branch ``b`` has a stable orbit at ``parameter = at`` (both points of
    a step across it stable)."""
    if b.kind != "periodic" or b.parameter != parameter:
        return False
    mu, st = b[parameter], np.asarray(b["stable"], dtype=bool)
    across = (mu[:-1] - at) * (mu[1:] - at) <= 0
    return bool(np.any(across & st[:-1] & st[1:]))
