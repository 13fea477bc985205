"""Linear stability of straight rolling over a (V, Fz) grid: growth rates, frequencies and
damping ratios of the tracked modes, and the exceptional points between them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from shimmylab.analyses.stability.modes import Modes, rest_jacobian
from shimmylab.analyses.stability.tracking import ModeTracking, tracked_modes
from shimmylab.errors import InputError

if TYPE_CHECKING:
    import xarray as xr

    from shimmylab.model.base import Model
    from shimmylab.model.params import Gear


def stability_map(model: Model, gear: Gear, V: np.ndarray, Fz: np.ndarray) -> xr.Dataset:
    """Linear stability of straight rolling over a (V, Fz) grid.

    Mode names follow the modes across the grid (:func:`tracked_modes`): where the two
    oscillatory modes are strongly coupled their energy shares are nearly equal, but the
    matched eigenpairs of neighbouring points keep their names.  Around an exceptional point
    (two eigenvalues coalesce) the naming is multivalued: going round it exchanges the two
    eigenvalues.  Such points come in pairs (two inside the Ht isola of the Thota model, at
    about (7.3 m/s, 542 kN) and (30 m/s, 494 kN)); a cut joins each pair along the edges
    where the two modes are least distinguishable, kept off the Hopf curves, and names pass
    between the eigenvalues only across it.  There a named mode's growth rate and frequency
    jump (between values of one sign: no zero level of a growth rate is made or broken).

    Parameters
    ----------
    V
        Forward velocities, m/s, 1-D.
    Fz
        Vertical forces, N, 1-D.

    Returns
    -------
    xarray.Dataset
        Dimensions ``(Fz, V)``; variables ``max_real`` (1/s), ``stable``, ``n_unstable``,
        ``naming_cut`` (points next to a cut) and, for each oscillatory mode,
        ``<mode>_real`` (1/s), ``<mode>_frequency`` (Hz), ``<mode>_damping_ratio``.
        Attributes ``exceptional_points`` (JSON list of ``{"V_m_s", "Fz_N",
        "eigenvalue_real_1_s", "eigenvalue_imag_rad_s"}``, located by Newton's method on
        the discriminant), ``naming_residues`` (cells the tracked names do not go round
        consistently, each holding an exceptional point or a failed match between
        neighbours), ``naming_unresolved_points`` and ``naming_disagreements`` (see
        :class:`ModeTracking`).
    """
    import xarray as xr

    from shimmylab._json import dumps
    from shimmylab.limits import MAX_MAP_POINTS, check_grid
    from shimmylab.model.params import check_forces, check_speeds

    V = check_speeds(V)
    Fz = check_forces(Fz)
    if V.ndim != 1 or Fz.ndim != 1:
        raise InputError("V, Fz", (V.shape, Fz.shape), "one-dimensional arrays")
    check_grid({"V": V.size, "Fz": Fz.size}, MAX_MAP_POINTS, "about 15 s and 1.6 GB")
    # names are tracked between neighbours: on the grid sorted along both axes
    sv, sf = np.argsort(V, kind="stable"), np.argsort(Fz, kind="stable")
    m, info = _map_modes(model, gear, V[sv], Fz[sf])
    cut = np.zeros(m.max_real.shape, dtype=bool)
    cut[:, :-1] |= info.cut_inner
    cut[:, 1:] |= info.cut_inner
    cut[:-1, :] |= info.cut_outer
    cut[1:, :] |= info.cut_outer
    eps = [e for e in (_exceptional_point(model, gear, V[sv], Fz[sf], i, j)
                       for i, j in info.residues) if e is not None]
    back = np.ix_(np.argsort(sf), np.argsort(sv))
    m = Modes(m.eigenvalues[back], m.codes[back], m.labels,
              {g: x[back] for g, x in m.participation.items()})
    cut, unresolved = cut[back], info.unresolved[back]
    coords = {"Fz": ("Fz", Fz, {"units": "N", "long_name": "vertical force"}),
              "V": ("V", V, {"units": "m/s", "long_name": "forward velocity"})}
    data = {
        "max_real": (("Fz", "V"), m.max_real, {"units": "1/s",
                                                "long_name": "largest real part"}),
        "stable": (("Fz", "V"), m.stable, {"long_name": "straight rolling stable"}),
        "n_unstable": (("Fz", "V"), (m.eigenvalues.real > 0).sum(-1),
                       {"long_name": "eigenvalues with positive real part"}),
    }
    for g in model.oscillatory_groups:
        lam = m.of(g)
        data[f"{g}_real"] = (("Fz", "V"), lam.real, {"units": "1/s",
                                                    "long_name": f"{g} mode growth rate"})
        data[f"{g}_frequency"] = (("Fz", "V"), np.abs(lam.imag) / (2 * np.pi),
                                  {"units": "Hz", "long_name": f"{g} mode frequency"})
        zeta = -lam.real / np.abs(lam)
        data[f"{g}_damping_ratio"] = (("Fz", "V"), zeta,
                                      {"units": "1", "long_name": f"{g} mode damping ratio"})
    data["naming_cut"] = (("Fz", "V"), cut, {
        "long_name": "mode names pass between eigenvalues next to this point (a cut between "
                     "exceptional points)"})
    attrs = {"model": model.name, "gear": gear.name, "exceptional_points": dumps(eps, indent=None),
             "naming_residues": len(info.residues),
             "naming_unresolved_points": int(unresolved.sum()),
             "naming_disagreements": info.disagreements}
    return xr.Dataset(data, coords=coords, attrs=attrs)


def _map_modes(model: Model, gear: Gear, V: np.ndarray, Fz: np.ndarray
               ) -> tuple[Modes, ModeTracking]:
    """:func:`tracked_modes` on the (Fz, V) grid.  If some branch reaches no point of
    unambiguous naming (a window wholly in the strongly coupled region, e.g. above 450 kN
    for the Thota model), the grid is extended below its least force by up to 60 rows to
    Fz = 0, where the tyre forces that couple the modes vanish, and the names are tracked
    from there."""
    m, info = tracked_modes(model, model.param_vector(gear, V[None, :], Fz[:, None]))
    if not info.unresolved.any() or Fz.size < 2 or Fz[0] <= 0:  # (Fz sorted)
        return m, info
    step = max(float(np.max(np.diff(Fz))), float(Fz[0]) / 60, 1e-300)
    below = np.linspace(0.0, Fz[0], int(np.ceil(Fz[0] / step)) + 1)[:-1]
    grid = np.concatenate([below, Fz])
    m2, info2 = tracked_modes(model, model.param_vector(gear, V[None, :], grid[:, None]))
    k = below.size
    if info2.unresolved[k:].sum() >= info.unresolved.sum():
        return m, info
    crop = Modes(m2.eigenvalues[k:], m2.codes[k:], m2.labels,
                 {g: s[k:] for g, s in m2.participation.items()})
    residues = tuple((i - k, j) for i, j in info2.residues if i >= k and i - k < Fz.size - 1)
    return crop, ModeTracking(info2.cut_inner[k:], info2.cut_outer[k:], residues,
                              info2.seeds[k:], info2.disagreements, info2.unresolved[k:])


def _exceptional_point(model: Model, gear: Gear, V: np.ndarray, Fz: np.ndarray, i: int,
                       j: int) -> dict[str, float] | None:
    """The exceptional point in grid cell (i, j), if there is one: the root of the
    discriminant (λ_a − λ_b)² of the two closest eigenvalues of positive imaginary part, by
    Newton's method (finite-difference Jacobian) from the cell's centre, accepted within 1.5
    cells of it."""
    v0, f0 = (V[j] + V[j + 1]) / 2, (Fz[i] + Fz[i + 1]) / 2
    dv, df = V[j + 1] - V[j], Fz[i + 1] - Fz[i]

    def pair(z: np.ndarray) -> tuple[complex, complex]:
        w = np.linalg.eigvals(rest_jacobian(model, model.param_vector(
            gear, v0 + z[0] * dv, f0 + z[1] * df)))
        u = w[w.imag > 0]
        if u.size < 2:
            return complex(np.nan), complex(np.nan)
        d = np.abs(u[:, None] - u[None, :]) + np.diag(np.full(u.size, np.inf))
        a, b = np.unravel_index(int(np.argmin(d)), d.shape)
        return complex(u[a]), complex(u[b])

    def residual(z: np.ndarray) -> np.ndarray:
        la, lb = pair(z)
        d = (la - lb) ** 2 / max(abs(la), 1e-300) ** 2
        return np.array([d.real, d.imag])

    z = np.zeros(2)
    for _ in range(30):
        r = residual(z)
        h = 1e-7
        jac = np.column_stack([(residual(z + h * e) - r) / h for e in np.eye(2)])
        if not (np.all(np.isfinite(jac)) and np.all(np.isfinite(r))):
            return None
        try:
            step = np.linalg.solve(jac, -r)
        except np.linalg.LinAlgError:
            return None
        z = z + step
        if np.max(np.abs(z)) > 3 or np.max(np.abs(step)) < 1e-12:
            break
    la, lb = pair(z)
    if not (np.max(np.abs(z)) <= 1.5 and abs(la - lb) <= 1e-5 * abs(la)):
        return None
    return {"V_m_s": float(v0 + z[0] * dv), "Fz_N": float(f0 + z[1] * df),
            "eigenvalue_real_1_s": float((la.real + lb.real) / 2),
            "eigenvalue_imag_rad_s": float((la.imag + lb.imag) / 2)}
