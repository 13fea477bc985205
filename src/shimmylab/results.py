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
        return atomic_write(path, lambda tmp: ds.to_netcdf(tmp, engine="netcdf4"), parameter)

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
        ``"H"`` (Hopf), ``"LP"`` (fold of equilibria), ``"BP"`` (branch point), ``"SL"``
        (saddle-node of limit cycles), ``"TR"`` (torus / Neimark–Sacker), ``"PD"`` (period
        doubling), ``"EP"`` (end point).
    label
        Display label, e.g. ``"Ht"``, ``"Hl"``, ``"SL"``, ``"Tt"``, with a running number
        (``"SL2"``) to make it unique on the branch.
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
    """

    kind: str
    label: str
    index: int
    values: dict[str, float]
    period_s: float = float("nan")
    stability: str = ""
    data: dict[str, Any] = field(default_factory=dict)

    @property
    def frequency_Hz(self) -> float:
        return 1.0 / self.period_s if self.period_s > 0 else float("nan")

    def as_dict(self) -> dict[str, object]:
        out: dict[str, object] = {"type": self.kind, "label": self.label, "index": self.index}
        out.update({f"{k}_{unit_suffix(k)}": v for k, v in self.values.items()})
        out.update({"period_s": _finite_or_none(self.period_s),
                    "frequency_Hz": _finite_or_none(self.frequency_Hz),
                    "stability_change": self.stability})
        out.update({k: _jsonable(v) for k, v in self.data.items()})
        return out


def unit_suffix(name: str) -> str:
    """The unit suffix of a parameter's JSON key, from its spec's SI unit: ``m_s`` for V,
    ``N_m_s_rad`` for a damping in N*m*s/rad, ``kg_m2`` for kg*m**2; ``SI`` if unknown."""
    from shimmylab.model.params import OPERATING_SPECS, PARAM_SPECS

    spec = OPERATING_SPECS.get(name) or PARAM_SPECS.get(name)
    if spec is None:
        return "SI"
    if spec.unit in ("", "1"):
        return "1"
    return spec.unit.replace("**", "").replace("*", "_").replace("/", "_")


def _finite_or_none(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def _jsonable(v: object) -> object:
    if isinstance(v, complex | np.complexfloating):
        z = complex(v)
        return [z.real, z.imag]
    if isinstance(v, np.ndarray):
        if np.iscomplexobj(v):
            return [[float(z.real), float(z.imag)] for z in v.ravel()]
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, float):
        return _finite_or_none(v)
    return v


@dataclass(eq=False)
class Branch:
    """A one-parameter branch of equilibria or periodic orbits.

    Attributes
    ----------
    kind
        ``"equilibrium"`` or ``"periodic"``.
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

    kind: str
    model_name: str
    gear_name: str
    parameter: str
    columns: dict[str, np.ndarray]
    special_points: list[SpecialPoint]
    stop: str = ""
    message: str = ""
    attrs: dict[str, object] = field(default_factory=dict)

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
        import json

        import xarray as xr

        data = {}
        for name, arr in self.columns.items():
            dims = ("point",) + tuple(f"{name}_dim{i}" for i in range(1, arr.ndim))
            if np.iscomplexobj(arr):
                data[f"{name}_real"] = (dims, arr.real)
                data[f"{name}_imag"] = (dims, arr.imag)
            else:
                data[name] = (dims, arr)
        attrs = {"kind": self.kind, "model": self.model_name, "gear": self.gear_name,
                 "parameter": self.parameter, "stop": self.stop, "message": self.message,
                 "special_points": json.dumps([sp.as_dict() for sp in self.special_points]),
                 "special_points_raw": json.dumps([_raw(sp) for sp in self.special_points])}
        attrs.update({k: json.dumps(_jsonable(v)) for k, v in self.attrs.items()})
        return xr.Dataset(data, attrs=attrs)

    def to_netcdf(self, path: str | os.PathLike[str]) -> Path:
        ds = self.to_dataset()
        return atomic_write(path, lambda tmp: ds.to_netcdf(tmp, engine="netcdf4"))

    def special_points_json(self) -> str:
        import json

        return json.dumps([sp.as_dict() for sp in self.special_points], indent=2)

    @classmethod
    def load(cls, path: str | os.PathLike[str], group: str | None = None) -> Branch:
        """Read a branch written by :meth:`to_netcdf` (or a group of :func:`save_branches`)."""
        import json

        import xarray as xr

        with xr.open_dataset(path, engine="netcdf4", group=group) as ds:
            ds.load()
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
    return {"kind": sp.kind, "label": sp.label, "index": sp.index, "values": sp.values,
            "period_s": _finite_or_none(sp.period_s),
            "stability": sp.stability, "data": {k: _jsonable(v) for k, v in sp.data.items()}}


def save_branches(path: str | os.PathLike[str], branches: list[Branch],
                  parameter: str = "out") -> Path:
    """Write several branches into one netCDF-4 file, one group per branch, atomically
    (``parameter`` names the destination in messages)."""
    def write(tmp: Path) -> None:
        for i, b in enumerate(branches):
            b.to_dataset().to_netcdf(tmp, engine="netcdf4", group=f"branch{i}",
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
        with netCDF4.Dataset(source) as nc:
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
    raise InputError("--from", label, f"a label of a stored special point: {known}")
