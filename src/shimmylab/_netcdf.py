"""netCDF reads and writes that are safe from several threads of one process.

The netCDF-C and HDF5 libraries are not thread-safe, and xarray's own locks do not cover
everything (opening, closing, groups): two stages of ``shimmylab paper`` writing and reading
their files at once crashed the process.  Every netCDF access of shimmylab goes through
these functions, which hold one process-wide lock.
"""

from __future__ import annotations

import os
import threading
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import xarray as xr

NETCDF_LOCK = threading.RLock()
"""Held during every call into the netCDF libraries (re-entrant: a read may nest)."""


def write_netcdf(ds: xr.Dataset, path: str | os.PathLike[str], **options: Any) -> None:
    """``ds.to_netcdf(path, **options)`` under :data:`NETCDF_LOCK`."""
    with NETCDF_LOCK:
        ds.to_netcdf(path, **options)


def read_netcdf(path: str | os.PathLike[str], **options: Any) -> xr.Dataset:
    """The dataset at ``path`` (``xarray.open_dataset`` options), loaded into memory and the
    file closed, under :data:`NETCDF_LOCK`."""
    import xarray as xr

    with NETCDF_LOCK, xr.open_dataset(path, **options) as ds:
        return ds.load()
