"""Standard JSON for every file and ``--json`` output of shimmylab.

:func:`jsonable` turns results into plain JSON values: numpy scalars and arrays into numbers
and lists, complex numbers into ``[real, imag]``, paths into strings, and every NaN or
infinite number into ``null`` (JSON has no such numbers).  A non-finite value of a mapping
entry ``key`` is stated beside it as ``key_nonfinite`` (``"+inf"``, ``"-inf"`` or ``"nan"``),
so that an unlimited safe life reads ``"seconds_to_failure": null,
"seconds_to_failure_nonfinite": "+inf"`` (``annotate=False`` leaves these notes out, for
records that shimmylab reads back into the same fields).
:func:`dumps` writes with ``allow_nan=False``, so a non-standard token can never slip out.
Every JSON text shimmylab writes (files, ``--json`` output, attributes of netCDF files,
the texts its fingerprints hash) is made by :func:`dumps`.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["dumps", "jsonable"]


def jsonable(obj: Any, *, annotate: bool = True) -> Any:
    """A copy of ``obj`` made of dicts, lists, strings, finite numbers, bools and None.

    With ``annotate`` (the default) a non-finite value of a mapping entry ``key`` is also
    described by an entry ``key_nonfinite``.
    """
    return _plain(obj, annotate)


def _plain(obj: Any, annotate: bool) -> Any:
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
        return _plain(float(obj), annotate)
    if isinstance(obj, complex | np.complexfloating):
        z = complex(obj)
        return [_plain(z.real, annotate), _plain(z.imag, annotate)]
    if isinstance(obj, np.ndarray):
        return ([_plain(x, annotate) for x in obj.tolist()] if obj.ndim
                else _plain(obj.item(), annotate))
    if isinstance(obj, Mapping):
        out: dict[str, Any] = {}
        for k, v in obj.items():
            out[str(k)] = _plain(v, annotate)
            why = _nonfinite(v) if annotate else None
            if why is not None:  # say what the null stands for
                out[f"{k}_nonfinite"] = why
        return out
    if isinstance(obj, list | tuple | set | frozenset):
        return [_plain(x, annotate) for x in obj]
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    if hasattr(obj, "as_dict"):
        return _plain(obj.as_dict(), annotate)
    return str(obj)


def _nonfinite(value: Any) -> str | None:
    """``"+inf"``, ``"-inf"`` or ``"nan"`` for a non-finite real number, else None."""
    if isinstance(value, bool) or not isinstance(value, float | np.floating):
        return None
    x = float(value)
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "+inf" if x > 0 else "-inf"
    return None


def dumps(obj: Any, *, indent: int | None = 2, sort_keys: bool = False,
          annotate: bool = True) -> str:
    """Standard JSON text of ``obj`` (see :func:`jsonable`); UTF-8 characters kept.

    ``indent=None`` writes one line (``", "`` and ``": "`` between items, as
    :func:`json.dumps`); ``sort_keys`` orders the keys of every mapping (for texts that
    are hashed); ``annotate=False`` leaves out the ``key_nonfinite`` notes.
    """
    return json.dumps(jsonable(obj, annotate=annotate), indent=indent, ensure_ascii=False,
                      allow_nan=False, sort_keys=sort_keys)
