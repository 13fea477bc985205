"""The one way long-running library functions report how far they are.

A function that runs long takes ``on_progress``, any callable of the :class:`Progress`
shape, and calls it as ``on_progress(done, total, what)``: ``done`` units of work finished
out of ``total`` (None when the total is not known in advance), ``what`` a short text saying
what the units are or which part is running.  The callback only watches: what it returns is
ignored, and the results are returned by the function, never passed to the callback.

>>> def show(done: int, total: int | None, what: str) -> None:
...     print(f"{done}/{total or '?'} {what}")
>>> from shimmylab.sweep import run_sweep  # doctest: +SKIP
>>> run_sweep(spec, "out.nc", on_progress=show)  # doctest: +SKIP
"""

from __future__ import annotations

from typing import Protocol

__all__ = ["Progress", "quiet"]


class Progress(Protocol):
    """``on_progress(done, total, what)``: ``done`` of ``total`` units finished (``total``
    None if not known), ``what`` what is being done, in a few words."""

    def __call__(self, done: int, total: int | None, what: str) -> None: ...


def quiet(done: int, total: int | None, what: str) -> None:
    """A :class:`Progress` that shows nothing."""
