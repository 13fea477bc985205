"""Hopf points of straight rolling: where a mode's real part crosses zero.

Linear Hopf points are found by a scan in V on a fixed logarithmic lattice with a search
for pairs of crossings between samples, refined by Newton's method on the extended Hopf
system (:mod:`~shimmylab.analyses.stability.hopf_point`) and named by their Hopf curve
(:func:`hopf_mode`); double-Hopf points (two modes critical at once) by a
two-dimensional Newton solve from the cells of a stability map.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab.analyses.stability.hopf_point import eigenvalue_slope, refine_hopf
from shimmylab.analyses.stability.maps import stability_map
from shimmylab.analyses.stability.modes import point_name, rest_jacobian, upper_slots
from shimmylab.analyses.stability.tracking import match_slots, slot_bases

if TYPE_CHECKING:
    from shimmylab.model.base import Model
    from shimmylab.model.params import Gear


@dataclass(frozen=True)
class LinearHopf:
    """A linear Hopf point of straight rolling: a mode's real part is zero.

    Attributes
    ----------
    V, Fz
        Operating point, m/s and N.
    omega
        Angular frequency Im λ, rad/s.
    mode
        Name of the critical mode: the name of the Hopf curve through the point
        (:func:`hopf_mode`).
    crossing
        ``+1`` if the mode becomes unstable as the continued parameter increases, ``−1`` if
        it becomes stable.
    mode_certain
        False if no point of the Hopf curve with an unambiguous naming was reached, so that
        ``mode`` is only the energy-share name at this point.
    """

    V: float
    Fz: float
    omega: float
    mode: str
    crossing: int
    mode_certain: bool = True

    @property
    def frequency_Hz(self) -> float:
        return self.omega / (2 * np.pi)

    def _display(self) -> tuple[str, list[tuple[str, str]]]:
        from shimmylab._display import kn

        return (f"Hopf point ({self.mode or 'unnamed'})", [
            ("V", f"{self.V:.6g} m/s"), ("Fz", kn(self.Fz)),
            ("f", f"{self.frequency_Hz:.5g} Hz"),
            ("becomes", "unstable" if self.crossing > 0 else "stable"),
            ("name certain", str(self.mode_certain))])

    def __repr__(self) -> str:
        from shimmylab._display import one_line

        return one_line(self)

    def _repr_html_(self) -> str:
        from shimmylab._display import html_table

        return html_table(self)

    def as_dict(self) -> dict[str, float | str | int | bool]:
        return {"V_m_s": self.V, "Fz_N": self.Fz, "frequency_Hz": self.frequency_Hz,
                "omega_rad_s": self.omega, "mode": self.mode, "crossing": self.crossing,
                "mode_certain": self.mode_certain}


class _Follower:
    """One oscillatory eigenvalue of straight rolling followed from point to point by LAPACK:
    at each new point the eigenvalue of positive imaginary part whose eigenvector has the
    largest coefficient along the reference eigenvector when expanded in the reference
    point's eigenvectors (as :func:`match_slots`)."""

    def __init__(self, model: Model, p: np.ndarray, target: complex) -> None:
        self.model = model
        w, v = self.eig(np.asarray(p, dtype=float)[None])
        up = np.nonzero(w[0].imag > 0)[0]
        if not up.size:
            raise ValueError("no oscillatory eigenvalue to follow")
        self.set_reference(w[0], v[0], int(up[np.argmin(np.abs(w[0, up] - target))]))

    def eig(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """LAPACK at a stack of points (NaN where the Jacobian is not finite)."""
        jac = rest_jacobian(self.model, p)
        n = self.model.n_states
        w = np.full(p.shape[:-1] + (n,), np.nan + 0j)
        v = np.zeros(p.shape[:-1] + (n, n), dtype=complex)
        ok = np.all(np.isfinite(jac), axis=(-1, -2))
        if ok.any():
            w[ok], v[ok] = np.linalg.eig(jac[ok])
        return w, v

    def set_reference(self, w: np.ndarray, v: np.ndarray, k: int) -> None:
        """Follow eigenvalue ``k`` of (w, v) from here on."""
        up = np.nonzero(w.imag > 0)[0]
        u = v[:, up] / np.linalg.norm(v[:, up], axis=0)
        uh = np.conj(u.T)
        try:
            rows = np.linalg.solve(uh @ u, uh)  # dual rows in the span of the eigenvectors
        except np.linalg.LinAlgError:
            rows = uh
        self.row = rows[int(np.nonzero(up == k)[0][0])]
        self.lam, self.k, self.w, self.v = complex(w[k]), k, w, v

    def at(self, p: np.ndarray) -> tuple[complex, float, tuple[Any, ...]]:
        """The followed eigenvalue at ``p``, the match quality (0 when it cannot be told
        from another eigenvalue) and the arguments of :meth:`set_reference` to move there."""
        w, v = self.eig(p[None])
        return self._pick(w[0], v[0])

    def at_many(self, p: np.ndarray) -> np.ndarray:
        """The followed eigenvalue at each of a stack of points."""
        w, v = self.eig(p)
        return np.array([self._pick(wi, vi)[0] for wi, vi in zip(w, v, strict=True)])

    def _pick(self, w: np.ndarray, v: np.ndarray) -> tuple[complex, float, tuple[Any, ...]]:
        up = np.nonzero(w.imag > 0)[0]
        if not (up.size and np.all(np.isfinite(w))):
            return complex(np.nan), 0.0, ()
        c = np.abs(self.row @ v[:, up]) / np.linalg.norm(v[:, up], axis=0)
        order = np.argsort(-c)
        best = float(c[order[0]])
        second = float(c[order[1]]) if c.size > 1 else 0.0
        k = int(up[order[0]])
        return complex(w[k]), (best - second) / best if best > 0 else 0.0, (w, v, k)

    def names(self, p: np.ndarray) -> tuple[str | None, str]:
        """:func:`point_name` of the followed eigenvalue at the reference point ``p``."""
        return point_name(self.model, self.w, self.v, p, self.k)


def hopf_mode(model: Model, p: np.ndarray, omega: float, *, max_steps: int = 1000
              ) -> tuple[str, bool]:
    """The name of the Hopf curve of straight rolling through the Hopf point ``p`` (critical
    eigenvalue ≈ iω), in the (V, Fz) plane with the other parameters of ``p`` held.

    The critical eigenvalue is continuous along a Hopf curve, so the curve has one name: the
    energy-share name at a point of it where the naming is unambiguous
    (:data:`SHARE_THRESHOLD`).  If ``p`` is such a point, that is the name.  Otherwise the
    zero level Re λ(V, Fz) = 0 of the critical eigenvalue is followed in both directions,
    the one at the lower force first (pseudo-arclength in display units, m/s and kN, steps
    up to 50; secant corrector along the gradient to |Re λ| ≤ 1e-6 |λ|; the eigenvalue
    followed by its eigenvector, :class:`_Follower`) until such a point is reached — the
    curve the two-parameter continuation (:func:`~shimmylab.analyses.two_param.hopf_curve`)
    computes and names the same way.

    Returns
    -------
    (str, bool)
        The name and True; or, if the curve closes, leaves V > 0 and Fz > 0 or takes more
        than ``max_steps`` steps each way before a point of unambiguous naming, the
        energy-share name at ``p`` and False.
    """
    from shimmylab.analyses.scales import mu_scale

    iv, ifz = model.param_index("V"), model.param_index("Fz")
    scale = np.array([mu_scale("V"), mu_scale("Fz")])
    p = np.asarray(p, dtype=float)
    start = _Follower(model, p, 1j * omega)
    name, local = start.names(p)
    if name is not None:
        return name, True

    def params(z: np.ndarray) -> np.ndarray:
        q = np.array(np.broadcast_to(p, np.shape(z)[:-1] + p.shape))
        q[..., iv], q[..., ifz] = z[..., 0] * scale[0], z[..., 1] * scale[1]
        return q

    z0 = np.array([p[iv], p[ifz]]) / scale

    def gradient(f: _Follower, z: np.ndarray, g0: float) -> np.ndarray:
        h = 1e-6 * np.maximum(1.0, np.abs(z))
        lam = f.at_many(params(z + np.diag(h)))
        return (lam.real - g0) / h

    class Arm:
        def __init__(self, sign: int) -> None:
            self.f = _Follower(model, p, 1j * omega)
            self.z = z0.copy()
            self.g = gradient(self.f, self.z, self.f.lam.real)
            self.t = sign * np.array([-self.g[1], self.g[0]]) / np.linalg.norm(self.g)
            self.h, self.travel, self.steps, self.done = 4.0, 0.0, 0, False

        def step(self) -> str | None:
            while self.h > 1e-6:
                z = self.z + self.h * self.t
                d = self.g / np.linalg.norm(self.g)  # correct along the last gradient:
                slope = float(np.linalg.norm(self.g))  # secant steps in the distance s
                s_prev, f_prev, s_now = np.nan, np.nan, 0.0
                state: tuple[Any, ...] = ()
                for _ in range(12):
                    lam, quality, state = self.f.at(params(z + s_now * d))
                    if not (np.isfinite(lam.real) and quality > 0.3):
                        state = ()
                        break
                    if abs(lam.real) <= 1e-6 * abs(lam):  # on the curve, for naming
                        break
                    if np.isfinite(s_prev) and s_now != s_prev and lam.real != f_prev:
                        slope = (lam.real - f_prev) / (s_now - s_prev)
                    s_prev, f_prev = s_now, lam.real
                    s_now -= lam.real / slope
                else:
                    state = ()
                z = z + s_now * d
                if not state or np.linalg.norm(z - self.z) > 1.5 * self.h:
                    self.h /= 2
                    continue
                if z[0] <= 0 or z[1] <= 0:
                    self.done = True  # left V > 0, Fz > 0
                    return None
                self.f.set_reference(*state)
                self.g = gradient(self.f, z, self.f.lam.real)
                if not (np.all(np.isfinite(self.g)) and np.any(self.g)):
                    self.done = True
                    return None
                t = np.array([-self.g[1], self.g[0]]) / np.linalg.norm(self.g)
                self.t = t if t @ self.t >= 0 else -t
                self.travel += float(np.linalg.norm(z - self.z))
                self.z, self.h = z, min(2 * self.h, 50.0)
                self.steps += 1
                if self.steps > max_steps or (self.travel > 4 * self.h
                                              and np.linalg.norm(z - z0) < self.h):
                    self.done = True  # out of steps, or round a closed curve
                return self.f.names(params(z))[0]
            self.done = True
            return None

    arms = [Arm(1), Arm(-1)]
    while not all(a.done for a in arms):
        # the arm at the lower force first: the tyre forces that couple the modes grow with
        # Fz, so the naming is clearer there
        arm = min((a for a in arms if not a.done), key=lambda a: a.z[1])
        name = arm.step()
        if name is not None:
            return name, True
    return local, False


PER_DECADE = 200
"""Samples per decade of V of the Hopf scan (:func:`linear_hopf_points`): neighbouring
samples differ by 1.2 %."""


def _scan_velocities(V_min: float, V_max: float, per_decade: int) -> np.ndarray:
    """The window's ends and the points 10^(k/per_decade) m/s between them: the same
    samples whatever the window, so a wider window only adds samples."""
    lo, hi = np.log10(V_min), np.log10(V_max)
    k = np.arange(np.ceil(lo * per_decade), np.floor(hi * per_decade) + 1)
    inner = 10.0 ** (k / per_decade)
    inner = inner[(inner > V_min * (1 + 1e-12)) & (inner < V_max * (1 - 1e-12))]
    return np.concatenate([[V_min], inner, [V_max]])


def _branches(w: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Oscillatory eigenvalues followed along a path of samples (:func:`match_slots` between
    neighbours): the index of each branch's eigenvalue at each sample, shape (branches, N),
    −1 where the branch has none.  A sample whose matrix is not finite ends every branch;
    new ones start after it."""
    n_pts = w.shape[0]
    finite = np.all(np.isfinite(w), axis=-1)
    slots, valid = upper_slots(np.where(finite[:, None], w, 0))
    valid &= finite[:, None]
    k = slots.shape[-1]
    cols, rows = slot_bases(np.where(finite[:, None, None], v, 0), slots, valid)
    perm = match_slots(rows[:-1], cols[1:])[0] if n_pts > 1 else np.zeros((0, k), dtype=int)
    branch: list[np.ndarray] = []
    edges = np.nonzero(np.diff(np.concatenate([[0], finite.astype(int), [0]])))[0]
    moved = np.nonzero((perm != np.arange(k)).any(-1))[0] + 1  # samples where slots move
    for start, stop in zip(edges[::2], edges[1::2], strict=True):  # runs of finite samples
        mine = np.full((k, n_pts), -1)
        cur = np.arange(k)
        marks = [start, *moved[(moved > start) & (moved < stop)].tolist(), stop]
        for a, b in zip(marks[:-1], marks[1:], strict=True):
            if a != start:
                cur = perm[a - 1][cur]
            mine[:, a:b] = np.where(valid[a:b, cur].T, slots[a:b, cur].T, -1)
        branch += list(mine)
    return np.array(branch) if branch else np.full((0, n_pts), -1)


_Param = Callable[[float], np.ndarray]


def _crossing(model: Model, f: _Follower, at: _Param, a: float, c: float, fa: float,
              fc: float, xtol: float) -> float:
    """The V in [a, c] where the followed eigenvalue's real part is zero (fa, fc at the
    ends): Newton on the extended Hopf system (:func:`refine_hopf`, 1e-12 relative) from
    the secant point and the eigenvector followed there; Brent's method to ``xtol`` if
    Newton fails, leaves [a, c] or lands on another eigenvalue."""
    v0 = a - fa * (c - a) / (fc - fa)
    lam, _, state = f.at(at(v0))
    if state:
        sol = refine_hopf(model, at(v0), state[1][:, state[2]], abs(lam.imag))
        if sol.converged and a <= sol.V <= c:
            on = f.at(at(sol.V))[0]
            if abs(on - 1j * abs(sol.omega)) <= 1e-6 * abs(on):
                return sol.V
    from scipy.optimize import brentq

    return float(brentq(lambda x: f.at(at(x))[0].real, a, c, xtol=xtol,
                        rtol=4 * np.finfo(float).eps))


def _extremum(model: Model, f: _Follower, at: _Param, lo: float, hi: float, s: float
              ) -> tuple[float, float]:
    """(V, Re λ(V)) at the extremum of the followed eigenvalue's real part in [lo, hi], a
    minimum if ``s`` is +1, a maximum if −1: the zero of d Re λ/dV (:func:`eigenvalue_slope`)
    by secant steps from the ends to 1e-8 relative; bounded minimisation (Brent, in log V)
    if the slopes at the ends do not bracket it that way or a step leaves [lo, hi]."""
    def slope(x: float) -> tuple[float, float]:
        lam, _, state = f.at(at(x))
        if not state:
            return np.nan, np.nan
        return lam.real, eigenvalue_slope(model, at(x), state[1], state[2]).real

    try:
        (_, g0), (_, g1) = slope(lo), slope(hi)
        x0, x1 = lo, hi
        if s * g0 < 0 < s * g1:
            for _ in range(50):
                x2 = x1 - g1 * (x1 - x0) / (g1 - g0)
                if not (lo <= x2 <= hi):
                    break
                r2, g2 = slope(x2)
                if not np.isfinite(g2):
                    break
                if abs(x2 - x1) <= 1e-8 * x2:
                    return x2, r2
                x0, g0, x1, g1 = x1, g1, x2, g2
                if g0 == g1:
                    break
    except np.linalg.LinAlgError:
        pass
    from scipy.optimize import minimize_scalar

    opt = minimize_scalar(lambda x: s * f.at(at(np.exp(x)))[0].real, method="bounded",
                          bounds=(np.log(lo), np.log(hi)), options={"xatol": 1e-8})
    return float(np.exp(opt.x)), s * float(opt.fun)


def linear_hopf_points(model: Model, gear: Gear, Fz: float, V_min: float = 0.5,
                       V_max: float = 300.0, per_decade: int = PER_DECADE,
                       xtol: float = 1e-10) -> list[LinearHopf]:
    """Velocities where a mode of straight rolling crosses the imaginary axis at fixed Fz.

    The samples are the window's ends and the points 10^(k/``per_decade``) m/s between them,
    the same whatever the window.  Each oscillatory eigenvalue is followed from sample to
    sample by its eigenvector (:func:`match_slots`), so that its real part is one continuous
    function of V.  A sign change of that real part between neighbouring samples is refined
    by Newton's method on the extended Hopf system (:func:`refine_hopf`, 1e-12 relative),
    from the eigenvector followed from the sample; by Brent's method to ``xtol`` m/s where
    Newton fails, leaves the bracket or lands on another eigenvalue.  A pair of crossings
    can hide between samples without a sign change; the real part then has an interior
    maximum below zero or minimum above zero among the samples: each such extremum is
    refined between its two neighbouring samples (secant steps on d Re λ/dV, else bounded
    minimisation), and if the refined extremum has the other sign, the two crossings on
    either side of it are located as above.  Each point is named by its Hopf curve
    (:func:`hopf_mode`).

    Guarantee: every crossing of the imaginary axis by a followed eigenvalue is found, as
    long as its real part has at most one extremum between any three consecutive samples
    (a factor 1.024 in V at the default 200 per decade).  It can still miss two or more
    pairs of crossings, or a wiggle with several extrema, squeezed between three samples;
    crossings where the following of the eigenvalues fails (next to an exceptional point,
    where two eigenvalues nearly coalesce; their real parts are equal there, so a crossing
    is missed only if the exceptional point lies on the imaginary axis); extrema whose
    sampled depth is at the level of rounding, 100 ε ‖J‖∞ (about 1e-10 1/s at 300 m/s for
    the Thota model, but above 1e17 m/s the tyre's V/σ makes it larger than the real parts
    themselves); and crossings by eigenvalues that become complex between two samples.

    Parameters
    ----------
    Fz
        Vertical force, N.
    V_min, V_max
        Velocity window, m/s (``0 < V_min < V_max``).
    per_decade
        Samples per decade of V.
    """
    from shimmylab.limits import check_count
    from shimmylab.model.params import OPERATING_SPECS, check_window

    V_min, V_max = check_window("V", (V_min, V_max))
    Fz = OPERATING_SPECS["Fz"].check(Fz)
    per_decade = check_count("per_decade", per_decade, 1, 10_000, "samples per decade")

    V = _scan_velocities(V_min, V_max, per_decade)
    p = model.param_vector(gear, V, Fz)
    jac = rest_jacobian(model, p)
    finite = np.all(np.isfinite(jac), axis=(-1, -2))
    n = model.n_states
    w = np.full((V.size, n), np.nan + 0j)
    v = np.zeros((V.size, n, n), dtype=complex)
    if finite.any():  # LAPACK: the polynomial route loses the small eigenvalues next to
        w[finite], v[finite] = np.linalg.eig(jac[finite])  # the tyre's −V/σ at high V
    slots = _branches(w, v)
    ok = slots >= 0
    # what rounding can do to an eigenvalue of J: 100 ε ‖J‖∞ (an extremum no deeper than
    # that may be rounding noise, e.g. above 1e17 m/s, where ‖J‖ grows with V/σ)
    noise = 100 * np.finfo(float).eps * np.where(finite, np.abs(np.where(
        finite[:, None, None], jac, 0)).sum(-1).max(-1), np.inf)
    lam = np.where(ok, w[np.arange(V.size)[None, :], np.maximum(slots, 0)], np.nan + 0j)
    found: list[tuple[float, complex, int]] = []

    iv = model.param_index("V")

    def at(x: float) -> np.ndarray:
        q = p[0].copy()
        q[iv] = x
        return q

    def follower(i: int, b: int) -> _Follower:
        return _Follower(model, p[i], complex(lam[b, i]))

    for b in range(slots.shape[0]):
        r = lam[b].real
        pos = r > 0
        brackets: list[tuple[int, float, float]] = [
            (int(i), V[i], V[i + 1])
            for i in np.nonzero(ok[b, :-1] & ok[b, 1:] & (pos[:-1] != pos[1:]))[0]]
        left, right = np.diff(r)[:-1], np.diff(r)[1:]  # at the samples 1 … N−2
        mid = slice(1, -1)
        hide = (ok[b, :-2] & ok[b, mid] & ok[b, 2:] & (left * right < 0)
                & (pos[:-2] == pos[mid]) & (pos[mid] == pos[2:])
                & ((left > 0) != pos[mid])  # a maximum below zero or a minimum above
                & (np.minimum(np.abs(left), np.abs(right)) > noise[mid]))
        for j in (np.nonzero(hide)[0] + 1).tolist():
            s = 1.0 if left[j - 1] < 0 else -1.0  # +1: a minimum, −1: a maximum
            vx, value = _extremum(model, follower(j, b), at, V[j - 1], V[j + 1], s)
            if s * value < 0:  # the extremum lies on the other side of zero
                brackets += [(j, V[j - 1], vx), (j, vx, V[j + 1])]
        for i, a, c in brackets:
            f = follower(i, b)
            fa, fc = f.at(at(a))[0].real, f.at(at(c))[0].real
            if not (np.isfinite(fa) and np.isfinite(fc)) or (fa > 0) == (fc > 0):
                continue
            root = _crossing(model, f, at, a, c, fa, fc, xtol)
            f = _Follower(model, p[i], complex(lam[b, i]))
            lam_root = f.at(at(root))[0]
            if not abs(lam_root.real) <= 1e-6 * abs(lam_root):
                continue  # the followed eigenvalue jumped: not a crossing
            if any(abs(root - x) <= 1e-9 * root and abs(lr - lam_root) <= 1e-6 * abs(lr)
                   for x, lr, _ in found):
                continue
            found.append((float(root), lam_root, 1 if fc > fa else -1))
    out = []
    for root, lam_root, crossing in sorted(found, key=lambda t: t[0]):
        name, certain = hopf_mode(model, at(root), abs(lam_root.imag))
        out.append(LinearHopf(root, float(Fz), abs(lam_root.imag), name, crossing, certain))
    return out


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

    The stability map on the grid (with names that follow the modes, :func:`stability_map`)
    gives the cells in which both modes' zero levels pass; from each connected patch of
    them, Re λ_a(V, Fz) = Re λ_b(V, Fz) = 0 is solved by a Newton-type method (MINPACK
    ``hybr``), each eigenvalue followed by its eigenvector from the start (:class:`_Follower`).

    A zero level is seen in a cell only if the mode's real part changes sign between the
    cell's corners: a Hopf curve that enters and leaves a cell between two corners, or a
    small closed one inside a cell, is missed.  The search is confined to the given grid
    (there is no default window to outgrow); refine the grid to resolve such curves.

    Parameters
    ----------
    V, Fz
        1-D grids, m/s and N, spanning the window to search.
    modes_pair
        The two mode names; default the model's first two oscillatory groups.
    """
    from scipy import ndimage
    from scipy.optimize import root

    a, b = modes_pair or model.oscillatory_groups[:2]
    V = np.asarray(V, dtype=float)
    Fz = np.asarray(Fz, dtype=float)
    ds = stability_map(model, gear, V, Fz)
    ra, rb = ds[f"{a}_real"].values, ds[f"{b}_real"].values

    def crossed(r: np.ndarray) -> np.ndarray:
        """Cells (i, j) in which the zero level of r passes."""
        q = np.stack([r[:-1, :-1], r[1:, :-1], r[:-1, 1:], r[1:, 1:]])
        return (np.nanmin(q, axis=0) < 0) & (np.nanmax(q, axis=0) > 0)

    # one start per connected patch of cells crossed by both zero levels
    labels, count = ndimage.label(crossed(ra) & crossed(rb), structure=np.ones((3, 3)))
    cells = []
    for i, j in ndimage.center_of_mass(np.ones_like(labels), labels, range(1, count + 1)):
        cells.append((float(np.interp(j + 0.5, np.arange(len(V)), V)),
                      float(np.interp(i + 0.5, np.arange(len(Fz)), Fz)),
                      int(round(i)), int(round(j))))
    scale = np.array([V.max() - V.min(), Fz.max() - Fz.min()])
    out: list[DoubleHopf] = []
    for v0, f0, i, j in cells:
        p0 = model.param_vector(gear, v0, f0)
        follow = {}
        for g in (a, b):  # the map's eigenvalue of each mode at the nearest grid point
            lam = ds[f"{g}_real"].values[i, j] + 2j * np.pi * ds[f"{g}_frequency"].values[i, j]
            follow[g] = _Follower(model, p0, complex(lam))

        def residual(z: np.ndarray, follow: dict[str, _Follower] = follow) -> np.ndarray:
            pp = model.param_vector(gear, *(z * scale))
            return np.array([follow[g].at(pp)[0].real for g in (a, b)])

        sol = root(residual, np.array([v0, f0]) / scale, method="hybr", tol=1e-13)
        v, fz = sol.x * scale
        if not sol.success or not (V.min() <= v <= V.max() and Fz.min() <= fz <= Fz.max()):
            continue
        if any(abs(d.V - v) < 1e-6 * scale[0] and abs(d.Fz - fz) < 1e-6 * scale[1]
               for d in out):
            continue
        p = model.param_vector(gear, v, fz)
        omegas = {g: abs(follow[g].at(p)[0].imag) for g in (a, b)}
        if abs(omegas[a] - omegas[b]) <= 1e-6 * omegas[a]:
            continue  # both followers on one eigenvalue: not two modes
        out.append(DoubleHopf(float(v), float(fz), omegas))
    return sorted(out, key=lambda d: d.V)
