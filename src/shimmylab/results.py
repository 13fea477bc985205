"""Result objects: trajectories (and, later, branches, special points, diagrams).

Results are plain objects holding arrays in SI units with the metadata needed to interpret
them; they export to CSV and netCDF (via xarray, units as attributes) and never print.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import xarray as xr

    from shimmylab.analyses.simulation import Summary
    from shimmylab.model.base import Model
    from shimmylab.model.params import Gear


def atomic_write(path: str | os.PathLike[str], write: object) -> Path:
    """Call ``write(tmp_path)`` and move the finished file onto ``path`` in one rename."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", dir=target.parent)
    os.close(fd)
    try:
        write(Path(tmp))  # type: ignore[operator]
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target


@dataclass(frozen=True, eq=False)
class Trajectory:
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

    def to_netcdf(self, path: str | os.PathLike[str]) -> Path:
        """Write netCDF-4 atomically."""
        ds = self.to_dataset()
        return atomic_write(path, lambda tmp: ds.to_netcdf(tmp, engine="netcdf4"))

    def to_csv(self, path: str | os.PathLike[str]) -> Path:
        """Write CSV atomically; the header names each column with its unit."""
        cols = ["t"] + list(self.model.state_names) + [q.name for q in self.model.outputs]
        units = ["s"] + [s.unit for s in self.model.states] + [q.unit for q in
                                                              self.model.outputs]
        table = np.column_stack([self.t, self.x] + [self.outputs[q.name]
                                                    for q in self.model.outputs])
        header = ",".join(f"{c} [{u}]" for c, u in zip(cols, units, strict=True))

        def write(tmp: Path) -> None:
            np.savetxt(tmp, table, delimiter=",", header=header, comments="", fmt="%.10g")

        return atomic_write(path, write)

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write by extension: ``.nc`` netCDF, ``.csv`` CSV."""
        suffix = Path(path).suffix.lower()
        if suffix == ".nc":
            return self.to_netcdf(path)
        if suffix == ".csv":
            return self.to_csv(path)
        from shimmylab.errors import InputError

        raise InputError("out", str(path), "a file name ending in .nc (netCDF) or .csv")
