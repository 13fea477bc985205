"""Linear stability of straight rolling (the equilibrium x = 0).

Eigenvalues of the Jacobian at x = 0, batched over any grid of parameter points; each
oscillatory eigenmode is named by the group of coordinates (torsional, lateral) that holds
most of its energy, not by the ordering of frequencies, which cross at high Fz.  Linear Hopf
points — a named mode's real part crossing zero — are located by a root finder on that real
part, and double-Hopf points (two modes critical at once) by a two-dimensional Newton solve.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab.errors import InputError
from shimmylab.numerics.eig import eig as batched_eig

if TYPE_CHECKING:
    import xarray as xr

    from shimmylab.model.base import Model
    from shimmylab.model.params import Gear

APERIODIC = "aperiodic"


@dataclass(frozen=True)
class Modes:
    """Eigenmodes of straight rolling at a batch of parameter points.

    Attributes
    ----------
    eigenvalues
        Complex eigenvalues, 1/s, shape ``(..., n)``, sorted so that named oscillatory modes
        come first (in the model's group order, each followed by its conjugate), then the
        remaining eigenvalues by decreasing real part.
    codes
        Integer label of each eigenvalue, an index into ``labels``; shape ``(..., n)``.
    labels
        Mode names: a group name for an oscillatory mode (the member of the conjugate pair
        with positive imaginary part), ``"<group>*"`` for its conjugate, ``"aperiodic"`` for
        real eigenvalues, ``"unnamed"`` for complex ones no group claimed.
    participation
        Group → share of that group in each eigenvector, shape ``(..., n)``.
    """

    eigenvalues: np.ndarray
    codes: np.ndarray
    labels: tuple[str, ...]
    participation: dict[str, np.ndarray]

    @property
    def names(self) -> np.ndarray:
        """Mode name of each eigenvalue (object array of the shape of ``eigenvalues``)."""
        return np.array(self.labels, dtype=object)[self.codes]

    def of(self, mode: str) -> np.ndarray:
        """The eigenvalue of the named mode at each point, NaN where there is none."""
        hit = self.codes == self.labels.index(mode)
        return np.where(hit.any(-1), np.sum(np.where(hit, self.eigenvalues, 0), -1),
                        np.nan + 0j)

    @property
    def frequency_Hz(self) -> np.ndarray:
        """Damped frequency |Im λ| / 2π, Hz."""
        return np.abs(self.eigenvalues.imag) / (2 * np.pi)

    @property
    def damping_ratio(self) -> np.ndarray:
        """ζ = −Re λ / |λ| (dimensionless; negative for growing modes)."""
        mag = np.abs(self.eigenvalues)
        return np.where(mag > 0, -self.eigenvalues.real / np.where(mag > 0, mag, 1), 0.0)

    @property
    def growth_rate(self) -> np.ndarray:
        """Re λ, 1/s (positive: the mode grows)."""
        return self.eigenvalues.real

    @property
    def max_real(self) -> np.ndarray:
        """Largest real part over all eigenvalues, 1/s."""
        return self.eigenvalues.real.max(axis=-1)

    @property
    def stable(self) -> np.ndarray:
        """True where every eigenvalue has negative real part."""
        return self.max_real < 0


def _put(arr: np.ndarray, idx: np.ndarray, value: Any, where: np.ndarray) -> None:
    """arr[..., idx] = value where ``where`` (idx, where of the batch shape)."""
    old = np.take_along_axis(arr, idx[..., None], -1)[..., 0]
    np.put_along_axis(arr, idx[..., None], np.where(where, value, old)[..., None], -1)


def _order_modes(model: Model, w: np.ndarray, v: np.ndarray, p: np.ndarray) -> Modes:
    """Name eigenvalues by participation and put them in a canonical order.

    Each oscillatory group in turn takes the free eigenvalue of positive imaginary part in
    which its share of the energy is largest, and the conjugate of that eigenvalue; the
    remaining eigenvalues follow by decreasing real part.
    """
    share = model.participation(v, p)
    groups = model.oscillatory_groups
    labels = tuple(x for g in groups for x in (g, g + "*")) + (APERIODIC, "unnamed")
    upper = w.imag > 0
    codes = np.where(w.imag == 0, 2 * len(groups), 2 * len(groups) + 1)
    taken = np.zeros(w.shape, dtype=bool)
    for slot, g in enumerate(groups):
        score = np.where(upper & ~taken, share[g], -1.0)
        k = np.argmax(score, axis=-1)
        has = np.take_along_axis(score, k[..., None], -1)[..., 0] >= 0
        _put(codes, k, 2 * slot, has)
        _put(taken, k, True, has)
        target = np.conj(np.take_along_axis(w, k[..., None], -1))
        dist = np.where(taken | upper, np.inf, np.abs(w - target))
        c = np.argmin(dist, axis=-1)
        has_c = has & np.isfinite(np.take_along_axis(dist, c[..., None], -1)[..., 0])
        _put(codes, c, 2 * slot + 1, has_c)
        _put(taken, c, True, has_c)
    # named modes by code, the rest by decreasing real part
    key = np.where(taken, codes, len(labels)) + 0.5 - np.arctan(w.real) / np.pi
    order = np.argsort(key, axis=-1, kind="stable")
    return Modes(np.take_along_axis(w, order, -1), np.take_along_axis(codes, order, -1),
                 labels, {g: np.take_along_axis(s, order, -1) for g, s in share.items()})


def modes(model: Model, p: np.ndarray, x: np.ndarray | None = None) -> Modes:
    """Eigenmodes at the equilibrium ``x`` (default straight rolling, x = 0).

    Parameters
    ----------
    model
        The model.
    p
        Parameter vectors, shape ``(..., n_params)`` (see :meth:`Model.param_vector`).
    x
        Equilibrium state, shape ``(n,)`` or ``(..., n)``; default zeros.
    """
    p = np.asarray(p, dtype=float)
    if x is None:
        x = np.zeros(model.n_states)
    jac = model.compiled().jac(x, p)
    w, v = batched_eig(jac)
    return _order_modes(model, w, v, p)


def mode_eigenvalue(model: Model, p: np.ndarray, mode: str) -> np.ndarray:
    """The eigenvalue (Im > 0) of the named oscillatory mode, NaN where it has none."""
    return modes(model, p).of(mode)


# --------------------------------------------------------------------------- maps
def stability_map(model: Model, gear: Gear, V: np.ndarray, Fz: np.ndarray) -> xr.Dataset:
    """Linear stability of straight rolling over a (V, Fz) grid.

    Parameters
    ----------
    V
        Forward velocities, m/s, 1-D.
    Fz
        Vertical forces, N, 1-D.

    Returns
    -------
    xarray.Dataset
        Dimensions ``(Fz, V)``; variables ``max_real`` (1/s), ``stable``, ``n_unstable``
        and, for each oscillatory mode, ``<mode>_real`` (1/s), ``<mode>_frequency`` (Hz),
        ``<mode>_damping_ratio``.
    """
    import xarray as xr

    from shimmylab.limits import MAX_MAP_POINTS, check_grid
    from shimmylab.model.params import check_forces, check_speeds

    V = check_speeds(V)
    Fz = check_forces(Fz)
    if V.ndim != 1 or Fz.ndim != 1:
        raise InputError("V, Fz", (V.shape, Fz.shape), "one-dimensional arrays")
    check_grid({"V": V.size, "Fz": Fz.size}, MAX_MAP_POINTS, "about 15 s and 1.6 GB")
    p = model.param_vector(gear, V[None, :], Fz[:, None])
    m = modes(model, p)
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
    for g, cut in _naming_cuts({g: m.of(g) for g in model.oscillatory_groups}).items():
        data[f"{g}_cut"] = (("Fz", "V"), cut, {
            "long_name": f"{g} mode name jumps to another eigenvalue next to this point"})
    return xr.Dataset(data, coords=coords, attrs={"model": model.name, "gear": gear.name})


def _naming_cuts(lams: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Points next to a grid edge across which a mode's name passes to another eigenvalue.

    Names follow the energy share, so where two strongly coupled modes have equal shares the
    names swap between two eigenvalues that are themselves continuous.  Across such an edge
    the named real part jumps; a zero contour drawn there would be no Hopf curve.  An edge
    (a, b) is a cut for mode g if another mode's eigenvalue at b is closer to g's at a than
    g's own eigenvalue at b.
    """
    cuts = {}
    for g, lam in lams.items():
        cut = np.zeros(lam.shape, dtype=bool)
        for axis in (0, 1):
            a = [slice(None)] * 2
            b = [slice(None)] * 2
            a[axis], b[axis] = slice(None, -1), slice(1, None)
            own = np.abs(lam[tuple(a)] - lam[tuple(b)])
            swap = np.zeros(own.shape, dtype=bool)
            for h, other in lams.items():
                if h != g:
                    swap |= np.abs(lam[tuple(a)] - other[tuple(b)]) < own
            cut[tuple(a)] |= swap
            cut[tuple(b)] |= swap
        cuts[g] = cut
    return cuts


# --------------------------------------------------------------------------- Hopf points
@dataclass(frozen=True)
class LinearHopf:
    """A linear Hopf point of straight rolling: a named mode's real part is zero.

    Attributes
    ----------
    V, Fz
        Operating point, m/s and N.
    omega
        Angular frequency Im λ, rad/s.
    mode
        Name of the critical mode.
    crossing
        ``+1`` if the mode becomes unstable as the continued parameter increases, ``−1`` if
        it becomes stable.
    """

    V: float
    Fz: float
    omega: float
    mode: str
    crossing: int

    @property
    def frequency_Hz(self) -> float:
        return self.omega / (2 * np.pi)

    def as_dict(self) -> dict[str, float | str | int]:
        return {"V_m_s": self.V, "Fz_N": self.Fz, "frequency_Hz": self.frequency_Hz,
                "omega_rad_s": self.omega, "mode": self.mode, "crossing": self.crossing}


def _precise_eigenvalue(model: Model, p: np.ndarray, mode: str) -> complex:
    """The named mode's eigenvalue at one point, by LAPACK."""
    jac = model.compiled().jac(np.zeros(model.n_states), p)
    w, v = np.linalg.eig(jac)
    return complex(_order_modes(model, w, v, p).of(mode))


def linear_hopf_points(model: Model, gear: Gear, Fz: float, V_min: float = 0.5,
                       V_max: float = 300.0, n_grid: int = 600,
                       xtol: float = 1e-10) -> list[LinearHopf]:
    """Velocities where a mode of straight rolling crosses the imaginary axis at fixed Fz.

    A grid of ``n_grid`` velocities brackets the sign changes of each named mode's real
    part; each is then refined by Brent's method to ``xtol`` m/s on the real part of that
    mode computed by LAPACK.

    Parameters
    ----------
    Fz
        Vertical force, N.
    V_min, V_max
        Velocity window, m/s (``0 < V_min < V_max``).
    """
    from shimmylab.limits import check_count
    from shimmylab.model.params import OPERATING_SPECS, check_window

    V_min, V_max = check_window("V", (V_min, V_max))
    Fz = OPERATING_SPECS["Fz"].check(Fz)
    n_grid = check_count("n_grid", n_grid, 2, 100_000, "velocities")
    from scipy.optimize import brentq

    V = np.linspace(V_min, V_max, n_grid)
    p = model.param_vector(gear, V, Fz)
    m = modes(model, p)
    found: list[LinearHopf] = []
    for g in model.oscillatory_groups:
        re = m.of(g).real
        sign = np.sign(re)
        for i in np.nonzero(sign[:-1] * sign[1:] < 0)[0]:
            def f(v: float, g: str = g) -> float:
                return _precise_eigenvalue(model, model.param_vector(gear, v, Fz), g).real
            a, b = V[i], V[i + 1]
            fa, fb = f(a), f(b)
            if not (np.isfinite(fa) and np.isfinite(fb)) or fa * fb > 0:
                continue
            root = brentq(f, a, b, xtol=xtol, rtol=4 * np.finfo(float).eps)
            lam = _precise_eigenvalue(model, model.param_vector(gear, root, Fz), g)
            if abs(lam.real) > 1e-6 * abs(lam):  # a jump in mode naming, not a crossing
                continue
            found.append(LinearHopf(float(root), float(Fz), abs(lam.imag), g,
                                    1 if fb > fa else -1))
    return sorted(found, key=lambda h: h.V)


@dataclass(frozen=True)
class DoubleHopf:
    """Two modes critical at once: (V, Fz) with both real parts zero."""

    V: float
    Fz: float
    omegas: dict[str, float]

    def as_dict(self) -> dict[str, object]:
        return {"V_m_s": self.V, "Fz_N": self.Fz,
                "frequency_Hz": {k: w / (2 * np.pi) for k, w in self.omegas.items()}}


def double_hopf_points(model: Model, gear: Gear, V: np.ndarray, Fz: np.ndarray,
                       modes_pair: tuple[str, str] | None = None) -> list[DoubleHopf]:
    """Double-Hopf points of straight rolling inside a (V, Fz) window.

    Grid cells where both modes' real parts change sign are refined by a Newton-type solve
    (MINPACK ``hybr``) of Re λ_a(V, Fz) = Re λ_b(V, Fz) = 0.

    Parameters
    ----------
    V, Fz
        1-D grids, m/s and N, spanning the window to search.
    modes_pair
        The two mode names; default the model's first two oscillatory groups.
    """
    from scipy.optimize import root

    a, b = modes_pair or model.oscillatory_groups[:2]
    ds = stability_map(model, gear, V, Fz)
    ra, rb = ds[f"{a}_real"].values, ds[f"{b}_real"].values
    from scipy import ndimage

    def crossed(r: np.ndarray) -> np.ndarray:
        """Cells (i, j) in which the zero level of r passes."""
        q = np.stack([r[:-1, :-1], r[1:, :-1], r[:-1, 1:], r[1:, 1:]])
        return (np.nanmin(q, axis=0) < 0) & (np.nanmax(q, axis=0) > 0)

    # one start per connected patch of cells crossed by both zero levels
    labels, count = ndimage.label(crossed(ra) & crossed(rb), structure=np.ones((3, 3)))
    cells = []
    for i, j in ndimage.center_of_mass(np.ones_like(labels), labels, range(1, count + 1)):
        cells.append((float(np.interp(j + 0.5, np.arange(len(V)), V)),
                      float(np.interp(i + 0.5, np.arange(len(Fz)), Fz))))
    scale = np.array([V.max() - V.min(), Fz.max() - Fz.min()])

    def residual(z: np.ndarray) -> np.ndarray:
        v, fz = z * scale
        p = model.param_vector(gear, v, fz)
        return np.array([_precise_eigenvalue(model, p, a).real,
                         _precise_eigenvalue(model, p, b).real])

    out: list[DoubleHopf] = []
    for v0, f0 in cells:
        sol = root(residual, np.array([v0, f0]) / scale, method="hybr", tol=1e-13)
        v, fz = sol.x * scale
        if not sol.success or not (V.min() <= v <= V.max() and Fz.min() <= fz <= Fz.max()):
            continue
        if any(abs(d.V - v) < 1e-6 * scale[0] and abs(d.Fz - fz) < 1e-6 * scale[1]
               for d in out):
            continue
        p = model.param_vector(gear, v, fz)
        out.append(DoubleHopf(float(v), float(fz),
                              {g: abs(_precise_eigenvalue(model, p, g).imag) for g in (a, b)}))
    return sorted(out, key=lambda d: d.V)
