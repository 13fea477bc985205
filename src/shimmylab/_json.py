"""Standard JSON for every file and ``--json`` output of shimmylab.

:func:`jsonable` turns results into plain JSON values: numpy scalars and arrays into numbers
and lists, complex numbers into ``[real, imag]``, paths into strings, and every NaN or
infinite number into ``null`` (JSON has no such numbers; where a non-finite value means
something, e.g. an unlimited life, the producer says so in a key of its own).
:func:`dumps` writes with ``allow_nan=False``, so a non-standard token can never slip out.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["dumps", "jsonable"]


def jsonable(obj: Any) -> Any:
    """A copy of ``obj`` made of dicts, lists, strings, finite numbers, bools and None."""
    if obj is None or isinstance(obj, bool):
        return obj
    if isinstance(obj, str):  # names read with surrogate escapes: shown as \xNN
        return obj.encode("utf-8", "backslashreplace").decode("utf-8")
    if isinstance(obj, int):
        return obj
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return jsonable(float(obj))
    if isinstance(obj, complex | np.complexfloating):
        z = complex(obj)
        return [jsonable(z.real), jsonable(z.imag)]
    if isinstance(obj, np.ndarray):
        return [jsonable(x) for x in obj.tolist()] if obj.ndim else jsonable(obj.item())
    if isinstance(obj, Mapping):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple | set | frozenset):
        return [jsonable(x) for x in obj]
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    if hasattr(obj, "as_dict"):
        return jsonable(obj.as_dict())
    return str(obj)


def dumps(obj: Any, *, indent: int | None = 2) -> str:
    """Standard JSON text of ``obj`` (see :func:`jsonable`); UTF-8 characters kept."""
    return json.dumps(jsonable(obj), indent=indent, ensure_ascii=False, allow_nan=False)
