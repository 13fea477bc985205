"""Thin- or thick-walled circular tube sections of the strut and their stresses.

Conventions
-----------
* ``N_axial`` is positive in **compression** (the strut carries Fz cos φ), so the axial
  normal stress is −N/A.
* ``M_x`` is the lateral bending moment, ``M_t`` the torsional moment about the strut axis.
* A point of the outer fibre is located by the angle θc from the bending plane's extreme
  fibre: the bending stress there is M_x (D/2) cos θc / I, largest at θc = 0.
* **Stress concentration**: static stresses (yield, ultimate) are multiplied by the
  station's elastic factor ``Kt``; stresses for fatigue by the fatigue notch factor ``Kf``
  (``Kf_effective``: Kf if given, else Kt — conservative).  The one factor multiplies both the
  normal and the shear stress of the station.

Default section
---------------
No section of the Table 1 gear is published; :func:`default_section` is **derived** from the
bending stiffness of Table 1 by treating the strut as a cantilever of length lg loaded at the
tip, kδ = 3 E I / lg:

    I = kδ lg / (3 E) = 6.1e6 N m/rad × 2.5 m / (3 × 200e9 Pa) = 2.5417e-5 m⁴.

With a 15 mm wall, π/64 (D⁴ − (D − 0.030 m)⁴) = 2.5417e-5 m⁴ gives D = 0.17734 m; the
section uses D = 177.3 mm, whose I = 2.5398e-5 m⁴ is 0.07 % below the target (a 175 mm tube
would be 4.2 % below).  Material AISI 4340.  This is a plausible strut, not a sourced one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shimmylab.errors import InputError
from shimmylab.limits import check_count
from shimmylab.model.params import ParamSpec
from shimmylab.structures.materials import Material, material

__all__ = ["DEFAULT_D_M", "DEFAULT_N_PLANES", "DEFAULT_T_M", "STATION_SPECS", "StressResult",
           "TubeSection", "default_section", "plane_angles", "plane_normal_stress", "stresses"]

#: Outer diameter and wall of :func:`default_section`, m (derived, see the module text).
DEFAULT_D_M = 0.1773
DEFAULT_T_M = 0.015

#: Material planes of the critical-plane fatigue evaluation: β every 5° in [0°, 180°).  A
#: plane off the true critical one by Δβ sees the amplitude cos 2Δβ times smaller; with
#: Basquin's b ≈ −0.1 a 5° grid (Δβ ≤ 2.5°) loses at most about 4 % of the damage, a 10°
#: grid up to 15 % (and misses 45°, the plane of pure torsion).
DEFAULT_N_PLANES = 36

#: Most fibre angles or material planes of one evaluation (a work limit: the stresses of a
#: history of m samples take m × angles × planes values).
MAX_ANGLES = 3600


STATION_SPECS: dict[str, ParamSpec] = {
    s.name: s for s in (
        ParamSpec("D", "D", "outer diameter of the tube", "m", display_unit="mm",
                  lower=0.01, upper=2.0,
                  reason="strut tubes of light aircraft are a few centimetres across, those "
                         "of the largest transports about half a metre"),
        ParamSpec("t", "t", "wall thickness of the tube", "m", display_unit="mm",
                  lower=0.5e-3, upper=1.0,
                  reason="a wall below 0.5 mm is a foil, not a strut; and t < D/2"),
        ParamSpec("Kt", "Kt", "elastic stress concentration factor", "1",
                  lower=1.0, upper=10.0,
                  reason="1 is no notch; the factors of real details are a few, see "
                         "Peterson's charts"),
        ParamSpec("Kf", "Kf", "fatigue notch factor", "1", lower=1.0, upper=10.0,
                  reason="Kf = 1 + q (Kt − 1) with the notch sensitivity q in [0, 1], so "
                         "1 <= Kf <= Kt"),
    )
}
"""Ranges of the station values of a gear file's ``[[station]]`` tables (SI)."""


def _station_value(station: str, key: str, value: object) -> float:
    """A station value checked against :data:`STATION_SPECS`; errors name the station."""
    name = f"{station}: {key}"
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating):
        raise InputError(name, value, "must be a number")
    try:
        return STATION_SPECS[key].check(float(value))
    except InputError as err:
        raise InputError(name, err.value, err.allowed) from None


@dataclass(frozen=True)
class TubeSection:
    """A circular tube at a station of the strut.

    Attributes
    ----------
    name
        Station name, e.g. ``"strut root"``.
    D_m, t_m
        Outer diameter and wall thickness, m; t < D/2 (ranges in :data:`STATION_SPECS`).
    material
        The tube's :class:`~shimmylab.structures.materials.Material`.
    Kt
        Elastic stress concentration factor (in [1, 10]) for static stresses.
    Kf
        Fatigue notch factor (1 ≤ Kf ≤ Kt) for fatigue stresses; ``None``: use Kt.
    """

    name: str
    D_m: float
    t_m: float
    material: Material
    Kt: float = 1.0
    Kf: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise InputError("name", self.name, "must be a non-empty string")
        D = _station_value(self.name, "D", self.D_m)
        t = _station_value(self.name, "t", self.t_m)
        if not t < D / 2:
            raise InputError(f"{self.name}: t", self.t_m,
                             f"must be < D/2 = {D / 2:g} m (a tube has a bore)")
        if not isinstance(self.material, Material):
            raise InputError(f"{self.name}: material", self.material, "must be a Material")
        kt = _station_value(self.name, "Kt", self.Kt)
        kf = None
        if self.Kf is not None:
            kf = _station_value(self.name, "Kf", self.Kf)
            if kf > kt:
                raise InputError(f"{self.name}: Kf", self.Kf, f"must be <= Kt = {kt:g} "
                                 "(Kf = 1 + q (Kt − 1) with the notch sensitivity q in [0, 1])")
        object.__setattr__(self, "D_m", D)
        object.__setattr__(self, "t_m", t)
        object.__setattr__(self, "Kt", kt)
        object.__setattr__(self, "Kf", kf)

    @property
    def d_m(self) -> float:
        """Bore diameter D − 2t, m."""
        return self.D_m - 2 * self.t_m

    @property
    def A(self) -> float:
        """Area π/4 (D² − d²), m²."""
        return math.pi / 4 * (self.D_m ** 2 - self.d_m ** 2)

    @property
    def I(self) -> float:  # noqa: E743 - the engineering symbol
        """Second moment of area about a diameter π/64 (D⁴ − d⁴), m⁴."""
        return math.pi / 64 * (self.D_m ** 4 - self.d_m ** 4)

    @property
    def J(self) -> float:
        """Polar second moment of area 2 I, m⁴."""
        return 2 * self.I

    @property
    def Kf_effective(self) -> float:
        """The fatigue factor used: Kf if given, else Kt."""
        return self.Kf if self.Kf is not None else self.Kt


def default_section() -> TubeSection:
    """The derived strut section of the Table 1 gear: AISI 4340 tube, D 177.3 mm, t 15 mm
    (I = kδ lg / (3E); see the module text for the arithmetic)."""
    return TubeSection("strut (derived from k_delta)", DEFAULT_D_M, DEFAULT_T_M,
                       material("AISI 4340"))


@dataclass(frozen=True)
class StressResult:
    """Stresses on the outer fibre of a station over time and angle (Pa).

    Attributes
    ----------
    theta
        Angles θc of the fibre points, rad, shape (n,), from 0 (extreme bending fibre).
    sigma
        Normal stress, shape (m, n) (tension positive), factor applied.
    tau
        Torsional shear stress, shape (m,), factor applied.
    von_mises
        √(σ² + 3τ²), shape (m, n).
    factor, kind
        The stress concentration factor applied and which one (``"static"``: Kt,
        ``"fatigue"``: Kf_effective).
    i_crit, theta_crit, von_mises_max
        Instant (index into time), angle and value of the largest von Mises stress.
    """

    theta: np.ndarray
    sigma: np.ndarray
    tau: np.ndarray
    von_mises: np.ndarray
    factor: float
    kind: str
    i_crit: int
    theta_crit: float
    von_mises_max: float


def stresses(section: TubeSection, N_axial: object, M_x: object, M_t: object,
             n_angles: int = 16, *, kind: str = "static", M_y: object = 0.0) -> StressResult:
    """Outer-fibre stresses of a tube under axial force, bending and torsion.

    σ(t, θc) = K (−N/A + (M_x cos θc + M_y sin θc) (D/2) / I),  τ(t) = K M_t (D/2) / J,
    von Mises √(σ² + 3τ²), with K = Kt (``kind="static"``) or Kf_effective
    (``kind="fatigue"``).

    Parameters
    ----------
    section
        The tube.
    N_axial, M_x, M_t
        Axial force (N, compression positive), lateral bending and torsional moments (N m):
        scalars or arrays of shape (m,), broadcast against each other.
    n_angles
        Number of equally spaced fibre angles θc = 2π k / n, k = 0 … n − 1 (≥ 1).
    kind
        ``"static"`` or ``"fatigue"``.
    M_y
        Longitudinal (fore–aft) bending moment, N m, about the axis normal to that of
        ``M_x`` (its fibre is θc = 90°); scalar or (m,), default 0.
    """
    if not isinstance(section, TubeSection):
        raise InputError("section", section, "must be a TubeSection")
    if isinstance(n_angles, bool) or not isinstance(n_angles, int | np.integer):
        raise InputError("n_angles", n_angles, "must be an integer >= 1")
    check_count("n_angles", n_angles, 1, MAX_ANGLES, "fibre angles")
    if kind == "static":
        factor = section.Kt
    elif kind == "fatigue":
        factor = section.Kf_effective
    else:
        raise InputError("kind", kind, "must be 'static' (Kt) or 'fatigue' (Kf)")
    arrays = []
    for name, value in (("N_axial", N_axial), ("M_x", M_x), ("M_t", M_t), ("M_y", M_y)):
        arr = np.atleast_1d(np.asarray(value, dtype=float))
        if arr.ndim != 1 or arr.size == 0:
            raise InputError(name, arr.shape, "must be a scalar or a non-empty 1-D array")
        if not np.all(np.isfinite(arr)):
            raise InputError(name, "non-finite value", "all values must be finite")
        arrays.append(arr)
    try:
        N, Mx, Mt, My = np.broadcast_arrays(*arrays)
    except ValueError:
        raise InputError("N_axial, M_x, M_t, M_y", tuple(a.shape for a in arrays),
                         "shapes must broadcast (same length or scalars)") from None
    theta = 2 * np.pi * np.arange(n_angles) / n_angles
    r = section.D_m / 2
    bend = Mx[:, None] * r * np.cos(theta)[None, :]
    if np.any(My):
        bend = bend + My[:, None] * r * np.sin(theta)[None, :]
    sigma = factor * (-N[:, None] / section.A + bend / section.I)
    tau = factor * Mt * r / section.J
    vm = np.sqrt(sigma ** 2 + 3 * tau[:, None] ** 2)
    i, k = np.unravel_index(int(np.argmax(vm)), vm.shape)
    return StressResult(theta, sigma, tau, vm, float(factor), kind, int(i),
                        float(theta[k]), float(vm[i, k]))


def _n_planes(n_planes: object) -> int:
    if isinstance(n_planes, bool) or not isinstance(n_planes, int | np.integer):
        raise InputError("n_planes", n_planes, "must be an integer >= 1")
    return check_count("n_planes", n_planes, 1, MAX_ANGLES, "planes")


def plane_angles(n_planes: int = DEFAULT_N_PLANES) -> np.ndarray:
    """Normal angles β_j = π j / n_planes, j = 0 … n_planes − 1, of the material planes, rad.

    β is the angle between a plane's normal and the strut axis, in the tangent plane of the
    outer surface; β and β + π are the same plane, so [0, π) covers them all.  β = 0 is the
    cross-section (normal stress σ), β = π/4 the plane of largest normal stress in pure
    torsion.  The default, 36 planes every 5°, contains 0°, 45°, 90° and 135°.
    """
    return np.pi * np.arange(_n_planes(n_planes)) / n_planes


def plane_normal_stress(result: StressResult, beta: object = None) -> np.ndarray:
    """Normal stress on material planes of the outer fibre, Pa, shape (m, n, p).

    ``beta`` holds the p normal angles of the planes to the strut axis, rad (a scalar or a
    1-D array; default :func:`plane_angles` (), 36 planes every 5°).  Pass a slice of the
    angles to bound the memory of a long history (m × n × p values).

    The free surface of the tube is in plane stress with σ_x = σ (axial), σ_θ = 0 and
    τ_xθ = τ.  On the plane whose normal makes the angle β with the axis, the stress
    transformation gives

        σ_n(t, θc, β) = σ cos²β + τ sin 2β  (= σ/2 + (σ/2) cos 2β + τ sin 2β),

    Mohr's circle (Dowling, *Mechanical Behavior of Materials*, 4th ed., Ch. 6).  The
    stress concentration factor of ``result`` is already in σ and τ.  For fatigue this is
    the critical-plane approach of Smith, Watson & Topper (J. Materials 5 (1970) 767–778)
    as set out by Socie & Marquis (*Multiaxial Fatigue*, SAE 2000, ch. 5): each plane's
    σ_n history is counted and corrected for its mean like a uniaxial stress, and the plane
    with the most damage is critical.  For pure axial stress β = 0 gives σ itself; for
    alternating torsion τ_a sin ωt on a constant σ_0, the plane β carries the amplitude
    τ_a |sin 2β| on the mean σ_0 cos²β: β = π/4 has τ_a on σ_0/2, and is the critical
    plane when σ_0 = 0 (with a compressive σ_0 the SWT critical plane turns beyond π/4,
    towards the axis's normal, where the compressive mean is smaller).
    """
    if not isinstance(result, StressResult):
        raise InputError("result", type(result).__name__, "must be a StressResult")
    angles = plane_angles() if beta is None else np.atleast_1d(np.asarray(beta, dtype=float))
    if angles.ndim != 1 or angles.size == 0 or not np.all(np.isfinite(angles)):
        raise InputError("beta", beta, "must be a finite angle or a 1-D array of angles, rad")
    out = np.multiply.outer(result.sigma, np.cos(angles) ** 2)
    out += np.multiply.outer(result.tau, np.sin(2 * angles))[:, None, :]
    return out
