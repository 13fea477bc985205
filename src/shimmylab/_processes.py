"""Processes that never outlive the shimmylab process that started them.

Every worker process shimmylab starts (stage workers of ``paper``, the pools of the
bifurcation set and stress map, the workers of a local dask cluster) calls
:func:`die_with_parent` first.  Two mechanisms back each other up:

* on Linux the kernel's parent-death signal (``prctl(PR_SET_PDEATHSIG, SIGKILL)``): the
  worker is killed the moment the thread that started it ends, even when the parent was
  killed with SIGKILL;
* on every POSIX system a daemon thread that polls :func:`os.getppid` and ends the worker
  when it has been re-parented (its parent died).

:func:`terminate_as_interrupt` makes SIGTERM (and SIGHUP) behave like Ctrl-C in the main
process, so that ``finally`` blocks run: pools are stopped and temporary folders removed.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType

__all__ = ["die_with_parent", "terminate_as_interrupt"]

_PR_SET_PDEATHSIG = 1
_POLL_S = 0.5


def die_with_parent(parent_pid: int | None = None) -> None:
    """End this process (SIGKILL) as soon as its parent process is gone.

    Parameters
    ----------
    parent_pid
        Process id of the parent to watch; default :func:`os.getppid` now.  Passing the id
        the parent had when it started the child closes the gap where the parent died
        before this call.
    """
    parent = os.getppid() if parent_pid is None else int(parent_pid)
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):  # no prctl: the watchdog below still works
            pass
    if os.getppid() != parent:  # the parent died before the signal was armed
        os._exit(1)
    if hasattr(os, "getppid"):
        thread = threading.Thread(target=_watch, args=(parent,), name="shimmylab-parent-watch",
                                  daemon=True)
        thread.start()


def _watch(parent: int) -> None:
    import time

    while True:
        time.sleep(_POLL_S)
        if os.getppid() != parent:
            os.kill(os.getpid(), signal.SIGKILL)


def _interrupt(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt(f"signal {signal.Signals(signum).name}")


@contextmanager
def terminate_as_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM and SIGHUP raise KeyboardInterrupt in the main thread.

    Outside the main thread (where signal handlers cannot be set) the block runs unchanged.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    wanted = [signal.SIGTERM] + ([signal.SIGHUP] if hasattr(signal, "SIGHUP") else [])
    previous = {s: signal.signal(s, _interrupt) for s in wanted}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
