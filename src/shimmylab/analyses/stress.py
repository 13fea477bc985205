"""Shimmy stress analysis at one operating point: loads, stresses, margins and fatigue.

:func:`shimmy_stress` simulates the gear from a small disturbance until the motion settles
(:func:`~shimmylab.analyses.simulation.simulate`, classified by
:func:`~shimmylab.analyses.simulation.summarize`).  Straight rolling carries only the
static loads of its computed equilibrium x*(p) (the model's load outputs there).  A
settled single-frequency shimmy is refined to its periodic orbit by shooting and sampled
over one period: the loads and stresses of that period are the limit cycle's, and the
fatigue damage rate is f · Σ n/N of its cycles (no counting over time needed).  Motion
that does not settle to one frequency (quasiperiodic shimmy, Fig. 5c) is treated as a
transient: rainflow over the simulated stress history after the first quarter.

Fatigue is evaluated by the Smith–Watson–Topper critical-plane approach (Socie & Marquis,
*Multiaxial Fatigue*, SAE 2000, ch. 5): at every fibre angle θc of the station and on every
material plane β of its surface (:func:`~shimmylab.structures.sections.plane_normal_stress`,
σ_n = σ cos²β + τ sin 2β with the fatigue notch factor), the history of the plane's normal
stress is counted and corrected for its mean like a uniaxial stress; the worst angle and
plane are reported.  In torsional shimmy the alternating stress is the shear τ, which
loads the planes near β = 45° in tension and compression.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab.errors import InputError
from shimmylab.model.params import Gear, default_gear

if TYPE_CHECKING:
    import xarray as xr

    from shimmylab.model.base import Model
    from shimmylab.structures import TubeSection


@dataclass
class StressReport:
    """Loads, stresses, margins and fatigue of the motion at one operating point (SI)."""

    V: float
    Fz: float
    motion: str
    frequency_Hz: float
    station: str
    material: str
    material_source: str
    loads: dict[str, dict[str, float]]
    von_mises_max_Pa: float
    tau_max_Pa: float
    critical_angle_rad: float
    critical_time_s: float
    damage_per_s: float | None
    seconds_to_failure: float | None
    fatigue_angle_rad: float | None
    fatigue_plane_rad: float | None
    """Normal angle β of the critical plane to the strut axis, rad (None without shimmy)."""
    route: str
    margins: dict[str, Any] | None = None
    warnings: list[str] = field(default_factory=list)
    history: dict[str, np.ndarray] = field(default_factory=dict, repr=False)
    """Time (s) and, at the critical angle, σ, τ and von Mises (Pa), static (Kt)."""

    def _display(self) -> tuple[str, list[tuple[str, str]]]:
        from shimmylab._display import kn

        life = ("no fatigue damage" if self.seconds_to_failure is None
                else f"{self.seconds_to_failure:.4g} s to failure")
        return (f"Stress at {self.station}", [
            ("V", f"{self.V:.6g} m/s"), ("Fz", kn(self.Fz)), ("motion", self.motion),
            ("von Mises max", f"{self.von_mises_max_Pa / 1e6:.4g} MPa"),
            ("tau max", f"{self.tau_max_Pa / 1e6:.4g} MPa"), ("fatigue", life),
            ("frequency", f"{self.frequency_Hz:.5g} Hz"), ("material", self.material),
            ("route", self.route)])

    def __repr__(self) -> str:
        from shimmylab._display import one_line

        return one_line(self)

    def _repr_html_(self) -> str:
        from shimmylab._display import html_table

        return html_table(self)

    def to_dataset(self) -> xr.Dataset:
        """The stress history at the critical angle (dimension ``t_s``, SI) with the rest of
        the report as JSON attributes."""
        import xarray as xr

        from shimmylab._json import dumps

        hist = dict(self.history)
        t = np.asarray(hist.pop("t_s", np.zeros(0)), dtype=float)
        data = {k: ("t_s", np.asarray(v, dtype=float)) for k, v in hist.items()
                if np.size(v) == t.size}
        attrs = {k: dumps(v, indent=None) for k, v in self.as_dict().items()}
        return xr.Dataset(data, coords={"t_s": t}, attrs=attrs)

    def as_dict(self) -> dict[str, Any]:
        """Everything but the history (JSON-ready, SI)."""
        from dataclasses import asdict

        out = asdict(self)
        out.pop("history")
        return out


def shimmy_stress(
    V: float,
    Fz: float,
    *,
    model: Model | None = None,
    gear: Gear | None = None,
    section: TubeSection | None = None,
    r_link_m: float = 0.15,
    limit_loads: dict[str, float] | None = None,
    method: str = "swt",
    gamma: float | None = None,
    scatter: float = 3.0,
    t_settle: float = 40.0,
    n_angles: int = 16,
    n_planes: int = 36,
    x0: dict[str, float] | None = None,
) -> StressReport:
    """Stress analysis of the motion the gear settles to at (V m/s, Fz N).

    Parameters
    ----------
    section
        The station (default :func:`~shimmylab.structures.default_section`).
    r_link_m
        Torque-link lever arm, m (the link force is M_t / r_link).
    limit_loads
        ``{'N_axial': N, 'M_x': N m, 'M_t': N m}``; with it the margins against yield at limit
        and ultimate at 1.5 × limit, and a warning when a shimmy peak exceeds a limit.
    method, gamma
        Mean-stress correction (``"swt"``, ``"walker"`` with γ, ``"goodman"``); γ, whenever
        given, must be in (0, 1] (it has no effect unless the method is Walker; see
        :func:`~shimmylab.structures.fatigue.check_mean_stress`).
    scatter
        Life scatter factor of the safe life, in [1, 20].
    t_settle
        Simulated time, s, before the motion is classified.
    n_angles
        Fibre angles round the circumference (≥ 16).
    n_planes
        Material planes of the critical-plane fatigue evaluation, β = π j / n_planes
        (default 36, every 5°, as
        :data:`~shimmylab.structures.sections.DEFAULT_N_PLANES`).
    x0
        Initial state ``{state: value}`` (SI; the states not named at straight rolling);
        default straight rolling with the leading coordinate of the model's last
        oscillatory group displaced by 1e-3 (δ of the 2009 model, whose lateral
        disturbance excites both of its modes through the tyre; ψ of a torsion-only model).
    """
    from shimmylab.analyses.one_param import last_period
    from shimmylab.analyses.simulation import (
        default_model,
        equilibrium,
        leading_state,
        simulate,
        summarize,
    )
    from shimmylab.limits import check_count
    from shimmylab.model.params import check_operating_point
    from shimmylab.numerics.shooting import (
        ShootingError,
        orbit_states,
        periodic_orbit_by_shooting,
    )
    from shimmylab.structures import default_section, internal_loads, margins, stresses
    from shimmylab.structures import fatigue as fat
    from shimmylab.structures.loads import check_r_link
    from shimmylab.structures.margins import check_limit_loads
    from shimmylab.structures.sections import MAX_ANGLES, plane_angles, plane_normal_stress

    model = model or default_model()
    gear = gear or default_gear(model)
    section = section or default_section()
    # every input checked before the simulation starts
    V, Fz = check_operating_point(V, Fz)
    r_link_m = check_r_link(r_link_m)
    if limit_loads is not None:
        limit_loads = check_limit_loads(limit_loads)
    fat.check_mean_stress(method, gamma)
    scatter = fat.check_scatter(scatter)
    check_count("n_angles", n_angles, 16, MAX_ANGLES, "fibre angles")
    check_count("n_planes", n_planes, 1, MAX_ANGLES, "planes")
    from shimmylab.structures.loads import load_outputs

    load_outputs(model)  # a model without a torsional moment: one line before simulating
    p = model.param_vector(gear, V, Fz)
    x_eq = equilibrium(model, p)
    if x0 is None:
        groups = model.oscillatory_groups
        lead = leading_state(model, groups[-1] if groups else None)
        x0 = {model.states[lead].name: float(x_eq[lead]) + 1e-3}
    traj = simulate(V, Fz, gear=gear, model=model, t_end=t_settle, x0=x0, dt_out=1e-3)
    summary = summarize(traj)
    motion = summary.motion
    warnings: list[str] = []
    route = "none"
    if motion == "straight rolling":
        t = traj.t[-2:]
        x = np.tile(x_eq, (2, 1))  # static loads of straight rolling
        source: Any = (t, x, traj.p)
        freq = 0.0
    elif "quasiperiodic" in motion:
        keep = traj.t >= 0.25 * traj.t[-1]
        source = (traj.t[keep] - traj.t[keep][0], traj.x[keep], traj.p)
        freq = float("nan")
        route = "rainflow over the simulated history"
    else:
        tp, xp = last_period(traj.t, traj.x, model)
        try:
            x_orbit, T, _ = periodic_orbit_by_shooting(model, traj.p, xp[0], tp[-1] - tp[0])
        except ShootingError as err:
            raise InputError("V, Fz", (V, Fz), f"a point where the settled shimmy is a "
                             f"periodic orbit ({err})") from err
        t = np.linspace(0.0, T, 513)
        source = (t, orbit_states(model, traj.p, x_orbit, t), traj.p)
        freq = 1.0 / T
        route = "f · Σ n/N over one period of the orbit"
    loads = internal_loads(model, source, r_link_m=r_link_m)
    static = stresses(section, loads.N_axial, loads.M_x, loads.M_t, n_angles, kind="static",
                      M_y=loads.M_y)
    fatigue = stresses(section, loads.N_axial, loads.M_x, loads.M_t, n_angles,
                       kind="fatigue", M_y=loads.M_y)
    rate: float | None = None
    life: float | None = None
    angle: float | None = None
    plane: float | None = None
    if route != "none":
        sigma_f, b = section.material.require_fatigue()
        sigma_u = section.material.sigma_u_Pa
        # σ_n(t, θc, β): one history per fibre angle and plane, one plane at a time (the
        # quasiperiodic history is long)
        beta = plane_angles(n_planes)
        duration = float(loads.t[-1] - loads.t[0])
        rates = np.zeros((fatigue.theta.size, beta.size))
        for j in range(beta.size):
            s_n = plane_normal_stress(fatigue, beta[j])[:, :, 0]
            for k in range(fatigue.theta.size):
                rates[k, j] = (
                    fat.damage_rate_periodic(s_n[:-1, k], freq, sigma_f, b, method, gamma,
                                             sigma_u)
                    if route.startswith("f") else
                    fat.damage_rate(s_n[:, k], duration, sigma_f, b, method, gamma, sigma_u))
        ka, ja = np.unravel_index(int(np.argmax(rates)), rates.shape)
        rate = float(rates[ka, ja])
        angle, plane = float(fatigue.theta[ka]), float(beta[ja])
        life = fat.time_to_failure_s(rate, scatter)
    else:
        rate, life = 0.0, float("inf")
    k_crit = int(np.argmin(np.abs(static.theta - static.theta_crit)))
    mg = None
    if limit_loads is not None:
        m = margins(section, limit_loads, loads.peaks())
        mg = {"MS_yield": m.MS_yield, "MS_ultimate": m.MS_ultimate,
              "exceeds_limit": dict(m.exceeds_limit)}
        if m.warning:
            warnings.append(m.warning)
    return StressReport(
        V=float(V), Fz=float(Fz), motion=motion, frequency_Hz=freq, station=section.name,
        material=section.material.name, material_source=section.material.source,
        loads=loads.summary(), von_mises_max_Pa=float(static.von_mises_max),
        tau_max_Pa=float(np.max(np.abs(static.tau))),
        critical_angle_rad=float(static.theta_crit),
        critical_time_s=float(loads.t[static.i_crit]), damage_per_s=rate,
        seconds_to_failure=life, fatigue_angle_rad=angle, fatigue_plane_rad=plane,
        route=route, margins=mg,
        warnings=warnings,
        history={"t_s": loads.t, "sigma_Pa": static.sigma[:, k_crit],
                 "tau_Pa": static.tau, "von_mises_Pa": static.von_mises[:, k_crit]})

