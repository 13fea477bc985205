"""Result objects: trajectories (and, later, branches, special points, diagrams).

Results are plain objects holding arrays in SI units with the metadata needed to interpret
them; they export to CSV and netCDF (via xarray, units as attributes) and never print.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab._files import atomic_folder, atomic_write
from shimmylab._json import dumps, jsonable
from shimmylab._netcdf import NETCDF_LOCK, read_netcdf, write_netcdf
from shimmylab.kinds import BranchKind, Located, PointKind

__all__ = ["Branch", "SpecialPoint", "StateHistory", "Trajectory", "atomic_folder",
           "atomic_write", "find_special", "load_branches", "save_branches"]

if TYPE_CHECKING:
    import xarray as xr

    from shimmylab.analyses.simulation import Summary
    from shimmylab.model.base import Model
    from shimmylab.model.params import Gear


class StateHistory:
    """What a simulated history offers besides its fields: the outcome, the derived
    outputs and lookup by name.  Subclasses have ``model``, ``x`` (N, n), ``p`` (the
    parameters, one vector or one per sample) and ``status``."""

    model: Model
    x: np.ndarray
    p: np.ndarray
    status: str

    @property
    def success(self) -> bool:
        return self.status == "success"

    @cached_property
    def outputs(self) -> dict[str, np.ndarray]:
        """Derived outputs of the model (δ*, α, θ, F_Kλ, M_Kα, strut moments, …), SI."""
        return self.model.compiled().outputs(self.x, self.p)

    def __getitem__(self, name: str) -> np.ndarray:
        """A state or output time series by name."""
        if name in self.model.state_names:
            return self.x[:, self.model.index(name)]
        if name in self.outputs:
            return self.outputs[name]
        raise KeyError(f"{name!r} is neither a state nor an output of {self.model.name}")


@dataclass(frozen=True, eq=False)
class Trajectory(StateHistory):
    """A simulated time history at a fixed operating point.

    Attributes
    ----------
    t
        Times, s, shape (N,).
    x
        States, shape (N, n), in the units of ``model.states``.
    V, Fz
        Operating point, m/s and N.
    p
        The parameter vector used (order of ``model.parameters``).
    status, message
        ``"success"`` or the integrator's reason for stopping, with advice.
    nfev, n_accept, n_reject
        Right-hand-side evaluations and accepted / rejected steps.
    """

    model: Model
    gear: Gear
    V: float
    Fz: float
    p: np.ndarray
    t: np.ndarray
    x: np.ndarray
    status: str = "success"
    message: str = ""
    nfev: int = 0
    n_accept: int = 0
    n_reject: int = 0
    rtol: float = float("nan")
    attrs: dict[str, object] = field(default_factory=dict)


    def _display(self) -> tuple[str, list[tuple[str, str]]]:
        t = np.asarray(self.t)
        span = f"{t[0]:.6g} to {t[-1]:.6g} s" if t.size else "empty"
        return (f"Trajectory of {self.model.name}", [
            ("V", f"{self.V:.6g} m/s"), ("Fz", _shown("Fz", self.Fz)),
            ("t", f"{span} ({t.size} samples)"), ("status", self.status),
            ("gear", self.gear.name), ("steps", f"{self.n_accept} accepted, "
                                                f"{self.n_reject} rejected")])

    def __repr__(self) -> str:
        from shimmylab._display import one_line

        return one_line(self)

    def _repr_html_(self) -> str:
        from shimmylab._display import html_table

        return html_table(self)

    def summary(self, settle_fraction: float = 0.5) -> Summary:
        """Frequencies, amplitudes and classification of the settled motion."""
        from shimmylab.analyses.simulation import summarize

        return summarize(self, settle_fraction)

    # ------------------------------------------------------------------ export
    def to_dataset(self) -> xr.Dataset:
        """An xarray Dataset with dimension ``t`` and units as attributes."""
        import xarray as xr

        data = {}
        for i, s in enumerate(self.model.states):
            data[s.name] = ("t", self.x[:, i], {"units": s.unit, "long_name": s.description,
                                                "symbol": s.symbol})
        for q in self.model.outputs:
            data[q.name] = ("t", self.outputs[q.name], {"units": q.unit,
                                                       "long_name": q.description,
                                                       "symbol": q.symbol})
        attrs: dict[str, object] = {
            "model": self.model.name, "gear": self.gear.name, "V_m_s": self.V, "Fz_N": self.Fz,
            "status": self.status, "nfev": self.nfev, "rtol": self.rtol,
            "parameters": ",".join(self.model.parameters),
            "parameter_values": self.p.tolist(),
        }
        attrs.update(self.attrs)
        return xr.Dataset(data, coords={"t": ("t", self.t, {"units": "s", "long_name": "time"})},
                          attrs=attrs)

    def to_netcdf(self, path: str | os.PathLike[str], parameter: str = "out") -> Path:
        """Write netCDF-4 atomically (``parameter`` names the destination in messages)."""
        ds = self.to_dataset()
        return atomic_write(path, lambda tmp: write_netcdf(ds, tmp, engine="netcdf4"), parameter)

    def to_csv(self, path: str | os.PathLike[str], parameter: str = "out") -> Path:
        """Write CSV atomically; the header names each column with its unit."""
        cols = ["t"] + list(self.model.state_names) + [q.name for q in self.model.outputs]
        units = ["s"] + [s.unit for s in self.model.states] + [q.unit for q in
                                                              self.model.outputs]
        table = np.column_stack([self.t, self.x] + [self.outputs[q.name]
                                                    for q in self.model.outputs])
        header = ",".join(f"{c} [{u}]" for c, u in zip(cols, units, strict=True))

        def write(tmp: Path) -> None:
            np.savetxt(tmp, table, delimiter=",", header=header, comments="", fmt="%.10g")

        return atomic_write(path, write, parameter)

    def save(self, path: str | os.PathLike[str], parameter: str = "out") -> Path:
        """Write by extension: ``.nc`` netCDF, ``.csv`` CSV (``parameter`` names the
        destination in messages)."""
        suffix = Path(path).suffix.lower()
        if suffix == ".nc":
            return self.to_netcdf(path, parameter)
        if suffix == ".csv":
            return self.to_csv(path, parameter)
        from shimmylab.errors import OutputError

        raise OutputError(parameter, str(path), "a file name ending in .nc (netCDF) or .csv")


# --------------------------------------------------------------------------- branches
@dataclass
class SpecialPoint:
    """A labelled point of a branch.

    Attributes
    ----------
    kind
        A :class:`~shimmylab.kinds.PointKind` (``"H"``, ``"SL"``, ``"TR"``, ``"HH"``, …;
        every value with its test function in ``docs/results.md``).
    label
        Display label, e.g. ``"Ht"``, ``"Hl"``, ``"SL"``, ``"Tt"``, with a running number
        (``"SL2"``, ``"R1-1"``: :func:`~shimmylab.kinds.point_label`) to make it unique on
        the branch.
    index
        Row of the point in the branch's columns.
    values
        The model's parameters at the point (SI), at least ``V`` and ``Fz``.
    period_s
        Period of the orbit (the Hopf period 2π/ω for Hopf points), s; NaN for others.
    stability
        ``"stable→unstable"``, ``"unstable→stable"`` or ``""`` (no change of stability).
    data
        Kind-specific numbers: ``l1`` and ``mode`` for Hopf points, ``rotation_number`` for
        torus points, multipliers, ...
    status, precision
        How it was found (:class:`~shimmylab.kinds.Located`, ``""`` if not recorded) and the
        width of the last bracket of its test function's zero, in the weighted arclength of
        the continuation (display units; None if not recorded).
    """

    kind: PointKind
    label: str
    index: int
    values: dict[str, float]
    period_s: float = float("nan")
    stability: str = ""
    data: dict[str, Any] = field(default_factory=dict)
    status: str = ""
    precision: float | None = None

    def __post_init__(self) -> None:
        self.kind = PointKind(self.kind)
        if self.status:
            self.status = Located(self.status)

    def __repr__(self) -> str:
        where = ", ".join(f"{k}={_shown(k, v)}" for k, v in self.values.items()
                          if k in ("V", "Fz"))
        return f"<{self.label} ({self.kind}) at {where}>"

    def _repr_html_(self) -> str:
        from shimmylab._display import table

        return table(f"{self.label} ({self.kind})", [
            (k, _shown(k, v)) for k, v in self.values.items()] + [
            ("period", f"{self.period_s:.6g} s"), ("stability", self.stability),
            ("status", f"{self.status} ({self.precision:.1e})" if self.precision is not None
             else self.status)])

    @property
    def frequency_Hz(self) -> float:
        return 1.0 / self.period_s if self.period_s > 0 else float("nan")

    def as_dict(self) -> dict[str, object]:
        out: dict[str, object] = {"type": str(self.kind), "label": self.label, "index": self.index}
        out.update({f"{k}_{unit_suffix(k)}": v for k, v in self.values.items()})
        out.update({"period_s": _finite_or_none(self.period_s),
                    "frequency_Hz": _finite_or_none(self.frequency_Hz),
                    "stability_change": self.stability})
        if self.status:
            out.update({"status": str(self.status), "precision_arclength": self.precision})
        out.update({k: jsonable(v, annotate=False) for k, v in self.data.items()})
        return out


def mark_located(specials: list[SpecialPoint], points: list[Any]) -> None:
    """Set ``status`` and ``precision`` of each special point from the continuation point
    it was built from (``points[sp.index]``, whose ``data["located"]`` the core sets)."""
    for sp in specials:
        if not 0 <= sp.index < len(points):
            continue
        found = points[sp.index].data.get("located")
        if found is not None:
            closed, width = found
            sp.status = Located.LOCATED if closed else Located.APPROXIMATE
            sp.precision = float(width)


def unit_suffix(name: str) -> str:
    """The unit suffix of a parameter's JSON key, from its spec's SI unit: ``m_s`` for V,
    ``N_m_s_rad`` for a damping in N*m*s/rad, ``kg_m2`` for kg*m**2; ``SI`` if unknown."""
    from shimmylab.model.params import OPERATING_SPECS, PARAM_SPECS
    from shimmylab.units import key_suffix

    spec = OPERATING_SPECS.get(name) or PARAM_SPECS.get(name)
    return "SI" if spec is None else key_suffix(spec.unit)


def _finite_or_none(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def _shown(name: str, value: float) -> str:
    """A value for a summary: forces in kN, everything else in SI."""
    from shimmylab._display import kn

    return kn(value) if name == "Fz" else f"{value:.6g}"


@dataclass(eq=False)
class Branch:
    """A one-parameter branch of equilibria or periodic orbits.

    Attributes
    ----------
    kind
        A :class:`~shimmylab.kinds.BranchKind`: ``"equilibrium"`` or ``"periodic"`` for
        one-parameter branches, ``"hopf"``, ``"sl"``, ``"torus"``, ``"grazing"`` or
        ``"hopf_extremum"`` for curves in two (or three) parameters.
    model_name, gear_name
        What was continued.
    parameter
        Name of the continued parameter (SI units throughout).
    columns
        Per-point arrays of equal length K: always ``<parameter>``, ``V``, ``Fz``,
        ``stable``, ``n_unstable``, ``arclength``; for equilibria ``x`` (K, n) and
        ``eigenvalues`` (K, n, complex); for orbits ``period_s``, ``frequency_Hz``,
        ``max_abs`` (K, n: max |x_i| over the orbit), ``max_psi_deg``, ``max_delta_star_mm``,
        ``max_lambda_m`` (where the model has them), ``multipliers`` (K, n, complex) and the
        orbit profiles ``profile_tau`` (K, nodes), ``profile_x`` (K, nodes, n).
    special_points
        Labelled points, in branch order.
    stop, message
        Why the run ended and what to change.
    """

    kind: BranchKind
    model_name: str
    gear_name: str
    parameter: str
    columns: dict[str, np.ndarray]
    special_points: list[SpecialPoint]
    stop: str = ""
    message: str = ""
    attrs: dict[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.kind = BranchKind(self.kind)

    def __repr__(self) -> str:
        labels = " ".join(sp.label for sp in self.special_points[:12])
        more = f" … +{len(self.special_points) - 12}" if len(self.special_points) > 12 else ""
        return (f"<Branch {self.kind} in {self.parameter}: {len(self)} points, "
                f"{self._span()}; {labels or 'no special points'}{more}; stop: {self.stop}>")

    def _span(self) -> str:
        values = np.asarray(self.columns[self.parameter], dtype=float)
        if not values.size:
            return "empty"
        return (f"{self.parameter} {_shown(self.parameter, float(values.min()))} to "
                f"{_shown(self.parameter, float(values.max()))}")

    def _repr_html_(self) -> str:
        rows = [("kind", str(self.kind)), ("model / gear", f"{self.model_name} / "
                                                            f"{self.gear_name}"),
                ("points", f"{len(self)} ({self._span()})"), ("stop", self.message)]
        rows += [(sp.label, ", ".join(f"{k} = {_shown(k, v)}" for k, v in sp.values.items()
                                      if k in ("V", "Fz", self.parameter)))
                 for sp in self.special_points]
        from shimmylab._display import table

        return table(f"Branch ({self.kind})", rows)

    def __len__(self) -> int:
        return int(self.columns[self.parameter].shape[0])

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def special(self, label: str) -> SpecialPoint:
        """The special point with this label (e.g. ``"SL2"``)."""
        for sp in self.special_points:
            if sp.label == label:
                return sp
        known = ", ".join(sp.label for sp in self.special_points) or "none"
        from shimmylab.errors import InputError

        raise InputError("label", label, f"a special point of this branch: {known}")

    def of_kind(self, kind: str) -> list[SpecialPoint]:
        return [sp for sp in self.special_points if sp.kind == kind]

    # ------------------------------------------------------------------ storage
    def to_dataset(self) -> xr.Dataset:
        """xarray Dataset with dimension ``point`` (complex columns split in real/imag)."""
        import xarray as xr

        data = {}
        for name, arr in self.columns.items():
            dims = ("point",) + tuple(f"{name}_dim{i}" for i in range(1, arr.ndim))
            if np.iscomplexobj(arr):
                data[f"{name}_real"] = (dims, arr.real)
                data[f"{name}_imag"] = (dims, arr.imag)
            else:
                data[name] = (dims, arr)
        attrs = {"kind": str(self.kind), "model": self.model_name, "gear": self.gear_name,
                 "parameter": self.parameter, "stop": self.stop, "message": self.message,
                 "special_points": dumps([sp.as_dict() for sp in self.special_points],
                                         indent=None),
                 "special_points_raw": dumps([_raw(sp) for sp in self.special_points],
                                             indent=None, annotate=False)}
        attrs.update({k: dumps(v, indent=None, annotate=False) for k, v in self.attrs.items()})
        return xr.Dataset(data, attrs=attrs)

    def to_netcdf(self, path: str | os.PathLike[str]) -> Path:
        ds = self.to_dataset()
        return atomic_write(path, lambda tmp: write_netcdf(ds, tmp, engine="netcdf4"))

    def special_points_json(self) -> str:
        return dumps([sp.as_dict() for sp in self.special_points])

    @classmethod
    def load(cls, path: str | os.PathLike[str], group: str | None = None) -> Branch:
        """Read a branch written by :meth:`to_netcdf` (or a group of :func:`save_branches`)."""
        import json

        ds = read_netcdf(path, engine="netcdf4", group=group)  # in memory, the file closed
        cols: dict[str, np.ndarray] = {}
        for name in ds.data_vars:
            key = str(name)
            if key.endswith("_imag"):
                continue
            if key.endswith("_real") and f"{key[:-5]}_imag" in ds:
                cols[key[:-5]] = ds[key].values + 1j * ds[f"{key[:-5]}_imag"].values
            else:
                cols[key] = ds[key].values
        a = dict(ds.attrs)
        raw = json.loads(a.pop("special_points_raw"))
        for d in raw:
            d["period_s"] = float("nan") if d["period_s"] is None else d["period_s"]
        specials = [SpecialPoint(**d) for d in raw]
        a.pop("special_points")
        extra = {k: json.loads(v) for k, v in a.items()
                 if k not in ("kind", "model", "gear", "parameter", "stop", "message")}
        return cls(a["kind"], a["model"], a["gear"], a["parameter"], cols, specials,
                   a["stop"], a["message"], extra)


def _raw(sp: SpecialPoint) -> dict[str, object]:
    return {"kind": str(sp.kind), "label": sp.label, "index": sp.index, "values": sp.values,
            "period_s": _finite_or_none(sp.period_s),
            "stability": sp.stability, "data": jsonable(sp.data, annotate=False),
            "status": str(sp.status), "precision": sp.precision}


def save_branches(path: str | os.PathLike[str], branches: list[Branch],
                  parameter: str = "out") -> Path:
    """Write several branches into one netCDF-4 file, one group per branch, atomically
    (``parameter`` names the destination in messages)."""
    def write(tmp: Path) -> None:
        for i, b in enumerate(branches):
            write_netcdf(b.to_dataset(), tmp, engine="netcdf4", group=f"branch{i}",
                         mode="w" if i == 0 else "a")

    return atomic_write(path, write, parameter)


def load_branches(path: str | os.PathLike[str], parameter: str = "from") -> list[Branch]:
    """Read the branches of a file written by :func:`save_branches` (or one branch).

    Raises
    ------
    InputError
        If ``path`` is not a regular file, not netCDF, or holds no shimmylab branches.
    """
    import netCDF4

    from shimmylab._inputs import regular_file
    from shimmylab.errors import InputError

    source = regular_file(path, parameter, "a netCDF file of branches")
    try:
        with NETCDF_LOCK, netCDF4.Dataset(source) as nc:
            groups = sorted(nc.groups, key=lambda g: int(g[6:]) if g[6:].isdigit() else 0)
        if not groups:
            return [Branch.load(source)]
        return [Branch.load(source, group=g) for g in groups]
    except (OSError, ValueError, KeyError, TypeError, RuntimeError):
        raise InputError(parameter, os.fspath(path), "a netCDF file of branches written by "
                         "shimmylab (continue --out or diagram --out)") from None


def find_special(branches: list[Branch], label: str) -> tuple[Branch, SpecialPoint]:
    """The branch and special point with ``label`` among several branches."""
    for b in branches:
        for sp in b.special_points:
            if sp.label == label:
                return b, sp
    from shimmylab.errors import InputError

    known = ", ".join(sp.label for b in branches for sp in b.special_points) or "none"
    raise InputError("label", label, f"a label of a stored special point: {known}")
