"""Eigenmodes of straight rolling at each parameter point, named by their energy shares.

Eigenvalues of the Jacobian at the straight-rolling equilibrium x*(p), solved for at each
parameter point by the model (:meth:`~shimmylab.model.base.Model.straight_rolling`; x* = 0
for the 2009 model, a bent strut for models with longitudinal bending), batched over any
grid of parameter points.  Each oscillatory eigenmode is named by the model's group of
coordinates (its ``oscillatory_groups``, e.g. torsional, lateral) that holds most of its
energy, not by the ordering of frequencies, which cross at high Fz; this module names each
point on its own (names that follow their modes from point to point are those of
:mod:`~shimmylab.analyses.stability.tracking`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab.numerics.eig import eig as batched_eig

if TYPE_CHECKING:
    from shimmylab.model.base import Model


APERIODIC = "aperiodic"


def rest_jacobian(model: Model, p: np.ndarray) -> np.ndarray:
    """The Jacobian of ``model`` at its straight-rolling equilibrium x*(p), for parameter
    vectors ``p`` of shape ``(..., n_params)`` (result ``(..., n, n)``)."""
    p = np.asarray(p, dtype=float)
    return model.compiled().jac(model.straight_rolling(p), p)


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


SHARE_THRESHOLD = 0.7
"""A point names its oscillatory modes unambiguously when every oscillatory group has an energy
share above this in exactly one eigenvector of positive imaginary part.  Above 0.5 no
eigenvector can be claimed by two groups (the shares of one eigenvector sum to one); 0.7 asks
for a clear majority, so that e.g. the lateral mode of the Thota model at (1 m/s, 300 kN),
70 % torsional by energy, is not taken as a place to name the modes."""


def _put(arr: np.ndarray, idx: np.ndarray, value: Any, where: np.ndarray) -> None:
    """arr[..., idx] = value where ``where`` (idx, where of the batch shape)."""
    old = np.take_along_axis(arr, idx[..., None], -1)[..., 0]
    np.put_along_axis(arr, idx[..., None], np.where(where, value, old)[..., None], -1)


def upper_slots(w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The eigenvalues with positive imaginary part at each point, by decreasing imaginary
    part: their indices, shape ``(..., K)`` with K the largest count (padded with 0), and a
    mask of the slots that hold one."""
    up = w.imag > 0
    k = int(up.sum(-1).max()) if w.size else 0
    order = np.argsort(np.where(up, -w.imag, np.inf), axis=-1, kind="stable")[..., :k]
    valid = np.take_along_axis(up, order, -1)
    return np.where(valid, order, 0), valid


def local_groups(share: dict[str, np.ndarray], groups: tuple[str, ...], slots: np.ndarray,
                  valid: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Naming at each point on its own, by energy share.

    Returns the group index of each slot (−1 for none): each group in turn takes the free
    slot in which its share is largest; whether the point is unambiguous (every group has a
    share above :data:`SHARE_THRESHOLD` in exactly one slot); and a margin, the smallest over
    the groups of (largest − second largest share among the slots).
    """
    shape = slots.shape
    out = np.full(shape, -1)
    taken = ~valid.copy()
    clear = np.ones(shape[:-1], dtype=bool)
    margin = np.full(shape[:-1], np.inf)
    for gi, g in enumerate(groups):
        s = np.where(valid, np.take_along_axis(share[g], slots, -1), -1.0)
        score = np.where(taken, -1.0, s)
        k = np.argmax(score, axis=-1) if shape[-1] else np.zeros(shape[:-1], dtype=int)
        if shape[-1]:
            has = np.take_along_axis(score, k[..., None], -1)[..., 0] >= 0
            _put(out, k, gi, has)
            _put(taken, k, True, has)
        clear &= (s > SHARE_THRESHOLD).sum(-1) == 1
        top = -np.sort(-s, axis=-1)
        second = top[..., 1] if shape[-1] > 1 else np.zeros(shape[:-1])
        first = top[..., 0] if shape[-1] else np.zeros(shape[:-1])
        margin = np.minimum(margin, first - np.maximum(second, 0.0))
    return out, clear, margin


def assemble_modes(model: Model, w: np.ndarray, share: dict[str, np.ndarray], slots: np.ndarray,
              valid: np.ndarray, slot_group: np.ndarray) -> Modes:
    """Modes from the group index of each slot: a named eigenvalue's conjugate is named
    ``<group>*``; named modes come first in group order, then the rest by decreasing real
    part."""
    groups = model.oscillatory_groups
    labels = tuple(x for g in groups for x in (g, g + "*")) + (APERIODIC, "unnamed")
    upper = w.imag > 0
    codes = np.where(w.imag == 0, 2 * len(groups), 2 * len(groups) + 1)
    taken = np.zeros(w.shape, dtype=bool)
    for gi in range(len(groups)):
        mine = valid & (slot_group == gi)
        has = mine.any(-1)
        k = np.take_along_axis(slots, np.argmax(mine, axis=-1)[..., None], -1)[..., 0] \
            if slots.shape[-1] else np.zeros(w.shape[:-1], dtype=int)
        _put(codes, k, 2 * gi, has)
        _put(taken, k, True, has)
        target = np.conj(np.take_along_axis(w, k[..., None], -1))
        dist = np.where(taken | upper, np.inf, np.abs(w - target))
        c = np.argmin(dist, axis=-1)
        has_c = has & np.isfinite(np.take_along_axis(dist, c[..., None], -1)[..., 0])
        _put(codes, c, 2 * gi + 1, has_c)
        _put(taken, c, True, has_c)
    key = np.where(taken, codes, len(labels)) + 0.5 - np.arctan(w.real) / np.pi
    order = np.argsort(key, axis=-1, kind="stable")
    return Modes(np.take_along_axis(w, order, -1), np.take_along_axis(codes, order, -1),
                 labels, {g: np.take_along_axis(s, order, -1) for g, s in share.items()})


def order_modes(model: Model, w: np.ndarray, v: np.ndarray, p: np.ndarray) -> Modes:
    """Name eigenvalues by participation at each point on its own, in a canonical order.

    Each oscillatory group in turn takes the free eigenvalue of positive imaginary part in
    which its share of the energy is largest, and the conjugate of that eigenvalue; the
    remaining eigenvalues follow by decreasing real part.  Where two modes are strongly
    coupled the shares are close and this naming can pass from one eigenvalue to the other
    between neighbouring points: scans and maps use :func:`tracked_modes` instead.
    """
    share = model.participation(v, p)
    slots, valid = upper_slots(w)
    local, _, _ = local_groups(share, model.oscillatory_groups, slots, valid)
    return assemble_modes(model, w, share, slots, valid, local)


def modes(model: Model, p: np.ndarray, x: np.ndarray | None = None) -> Modes:
    """Eigenmodes at the equilibrium ``x`` (default straight rolling, x*(p)).

    Parameters
    ----------
    model
        The model.
    p
        Parameter vectors, shape ``(..., n_params)`` (see :meth:`Model.param_vector`).
    x
        Equilibrium state, shape ``(n,)`` or ``(..., n)``; default straight rolling
        (:meth:`~shimmylab.model.base.Model.straight_rolling`).
    """
    p = np.asarray(p, dtype=float)
    jac = rest_jacobian(model, p) if x is None else model.compiled().jac(x, p)
    w, v = batched_eig(jac)
    return order_modes(model, w, v, p)


def mode_eigenvalue(model: Model, p: np.ndarray, mode: str) -> np.ndarray:
    """The eigenvalue (Im > 0) of the named oscillatory mode, NaN where it has none."""
    return modes(model, p).of(mode)


def precise_eigenvalue(model: Model, p: np.ndarray, mode: str) -> complex:
    """The named mode's eigenvalue at one point, by LAPACK, named at that point alone."""
    w, v = np.linalg.eig(rest_jacobian(model, p))
    return complex(order_modes(model, w, v, p).of(mode))


def point_name(model: Model, w: np.ndarray, v: np.ndarray, p: np.ndarray, k: int
                ) -> tuple[str | None, str]:
    """Naming of eigenvalue ``k`` of (w, v) at one point by energy share: the group if the
    point is unambiguous (:data:`SHARE_THRESHOLD`, else None), and the group that the naming
    of :func:`order_modes` gives it."""
    up = np.nonzero(w.imag > 0)[0]
    if k not in up:
        return None, "unnamed"
    share = model.participation(v[:, up][None], p[None])
    groups = model.oscillatory_groups
    s = np.array([share[g][0] for g in groups])  # (groups, slots)
    return _share_name(groups, s, int(np.nonzero(up == k)[0][0]))


def point_names(model: Model, w: list[np.ndarray], v: list[np.ndarray],
                p: list[np.ndarray], k: list[int]) -> list[tuple[str | None, str]]:
    """:func:`point_name` of many points (eigenvalues ``w[i]``, eigenvectors ``v[i]``,
    parameters ``p[i]``, eigenvalue ``k[i]``), with one participation call per number of
    eigenvalues with Im > 0 (the same names, without the per-point overhead)."""
    out: list[tuple[str | None, str]] = [(None, "unnamed")] * len(w)
    ups = [np.nonzero(wi.imag > 0)[0] for wi in w]
    groups = model.oscillatory_groups
    for size in {up.size for up in ups}:
        rows = [i for i, up in enumerate(ups) if up.size == size and k[i] in up]
        if not rows:
            continue
        share = model.participation(np.stack([v[i][:, ups[i]] for i in rows]),
                                    np.stack([p[i] for i in rows]))
        for r, i in enumerate(rows):
            s = np.array([share[g][r] for g in groups])
            out[i] = _share_name(groups, s, int(np.nonzero(ups[i] == k[i])[0][0]))
    return out


def _share_name(groups: tuple[str, ...], s: np.ndarray, mine: int) -> tuple[str | None, str]:
    """The names of :func:`point_name` from the shares ``s`` (groups, slots) of the
    eigenvalues with Im > 0, ``mine`` the slot of the named one (plain Python: a few
    groups and slots)."""
    rows = s.tolist()
    clear = all(sum(x > SHARE_THRESHOLD for x in r) == 1 for r in rows)
    column = [r[mine] for r in rows]
    top = max(column)
    unambiguous = groups[column.index(top)] if clear and top > SHARE_THRESHOLD else None
    free = [True] * len(rows[0]) if rows else []
    local = "unnamed"
    for g, r in zip(groups, rows, strict=True):
        if not any(free):
            break
        masked = [x if f else -1.0 for x, f in zip(r, free, strict=True)]
        j = masked.index(max(masked))
        free[j] = False
        if j == mine:
            local = g
            break
    return unambiguous, local
