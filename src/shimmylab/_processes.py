"""Processes that never outlive the shimmylab process that started them.

Every worker process shimmylab starts (stage workers of ``paper``, the pools of the
bifurcation set and stress map, the workers of a local dask cluster) calls
:func:`die_with_parent` first.  Two mechanisms back each other up:

* on Linux the kernel's parent-death signal (``prctl(PR_SET_PDEATHSIG, SIGKILL)``): the
  worker is killed the moment the thread that started it ends, even when the parent was
  killed with SIGKILL;
* on every POSIX system a daemon thread that polls :func:`os.getppid` and ends the worker
  when it has been re-parented (its parent died).

:func:`worker_init` is the initializer of every process pool: it calls
:func:`die_with_parent` and leaves Ctrl-C to the parent (the worker ignores SIGINT, so the
terminal's Ctrl-C, which reaches the whole foreground process group, prints no traceback
from the workers).  Pools are started within :func:`sigint_blocked_in_children`, so that
their workers are immune from their first instruction, also while they import their
modules.  When it is interrupted or fails, the parent stops its workers itself with
:func:`stop_workers`, at once and without waiting for the tasks in progress.

:func:`terminate_as_interrupt` makes SIGTERM (and SIGHUP) behave like Ctrl-C in the main
process, so that ``finally`` blocks run: pools are stopped and temporary folders removed;
an interrupt that happens to land in a finalizer is not lost (nor printed as a traceback).
multiprocessing's resource tracker (a process shared by the main process and every worker)
ends by itself once all of them are gone; :func:`quiet_resource_tracker` starts it without
its warning about the semaphores of killed workers.
"""

from __future__ import annotations

import _thread
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from types import FrameType
from typing import Any

__all__ = ["die_with_parent", "quiet_resource_tracker", "sigint_blocked_in_children",
           "stop_workers", "terminate_as_interrupt", "worker_init"]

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

    The parent-death signal follows the *thread* that started the process: pools must be
    started from a thread that outlives them (every shimmylab pool is created and joined in
    the same call).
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
    while True:
        time.sleep(_POLL_S)
        if os.getppid() != parent:
            os.kill(os.getpid(), signal.SIGKILL)


def worker_init(parent_pid: int) -> None:
    """Initializer of a pool worker started by process ``parent_pid``.

    The worker dies with its parent (:func:`die_with_parent`) and ignores SIGINT: Ctrl-C is
    handled by the parent, which stops its workers (:func:`stop_workers`), so the workers
    print no ``KeyboardInterrupt`` tracebacks.  Processes the worker starts inherit the
    ignored SIGINT.
    """
    die_with_parent(parent_pid)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@contextmanager
def sigint_blocked_in_children() -> Iterator[None]:
    """Processes started within the block (by this thread) start with SIGINT blocked.

    A blocked signal mask is inherited across ``fork`` and ``exec``, so a worker is immune
    to the terminal's Ctrl-C from its first instruction, also while it imports its
    modules (before :func:`worker_init` runs).  A Ctrl-C meanwhile is not lost: it is
    delivered to this process when the block ends (or at once, to another thread).
    """
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def quiet_resource_tracker() -> None:
    """Start multiprocessing's resource tracker, if it is not running, without its warning
    about leaked semaphores.

    A worker killed on purpose (Ctrl-C, SIGTERM, the death of its parent) cannot release
    the semaphores of the queues it made; the tracker removes them when every process is
    gone, as it should, but it would also print a warning on the user's terminal after the
    one line "interrupted".  Only the tracker's own warnings (messages starting with
    ``resource_tracker``) are silenced, and only in the tracker process.
    """
    if sys.platform == "win32":  # no resource tracker there
        return
    from multiprocessing import resource_tracker

    option = "ignore:resource_tracker:UserWarning"
    added = option not in sys.warnoptions
    if added:  # the tracker is started with this process's -W options
        sys.warnoptions.append(option)
    try:
        resource_tracker.ensure_running()
    finally:
        if added:
            sys.warnoptions.remove(option)


def stop_workers(pool: object, *, groups: bool = False, timeout: float = 5.0) -> None:
    """Kill the worker processes of a :class:`~concurrent.futures.ProcessPoolExecutor` now
    (SIGKILL: the tasks in progress are abandoned) and wait, up to ``timeout`` seconds,
    until they are gone, so that none of them writes anything after this call.

    Parameters
    ----------
    pool
        The executor (its ``_processes``, the live workers, are used).
    groups
        The workers lead their own process groups (they called ``os.setpgid(0, 0)``):
        kill each group, i.e. also the processes the workers started, and wait until the
        groups are empty.
    timeout
        Longest wait, s, for all of them together.
    """
    processes = list((getattr(pool, "_processes", None) or {}).values())
    led = []
    for proc in processes:
        if groups and hasattr(os, "killpg"):
            try:
                os.killpg(proc.pid, signal.SIGKILL)
                led.append(proc.pid)
                continue
            except OSError:  # not (yet) a group leader: the worker alone
                pass
        try:
            proc.kill()
        except (OSError, ValueError):  # already gone
            pass
    shutdown = getattr(pool, "shutdown", None)
    if shutdown is not None:
        shutdown(wait=False, cancel_futures=True)
    deadline = time.monotonic() + timeout
    for proc in processes:
        proc.join(max(0.0, deadline - time.monotonic()))
    # the processes the workers started are orphans now, reaped by init; a member left
    # after a second can only be a zombie of an init that does not reap
    deadline = min(deadline, time.monotonic() + 1.0)
    for pgid in led:
        while time.monotonic() < deadline:
            try:
                os.killpg(pgid, 0)
            except OSError:
                break
            time.sleep(0.01)


def _interrupt(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt(f"signal {signal.Signals(signum).name}")


def _redeliver(previous: Any, active: threading.Event) -> Callable[[Any], None]:
    """An ``sys.unraisablehook`` that delivers a lost interrupt again.

    Python runs signal handlers between any two bytecodes, also inside a finalizer or a
    weak-reference callback (matplotlib's callback registries, ``WeakKeyDictionary``); a
    KeyboardInterrupt raised there cannot propagate: Python prints "Exception ignored in
    ..." with a traceback and drops it, and the run goes on.  This hook prints nothing and
    sends the signal to the main thread again a moment later (the finalizer has returned
    by then), so the interrupt is raised in ordinary code, also while the main thread
    waits (a real signal interrupts the wait)."""

    def hook(unraisable: Any) -> None:
        err = unraisable.exc_value
        if not isinstance(err, KeyboardInterrupt):
            previous(unraisable)
            return
        name = str(err.args[0]) if err.args else ""
        signum = signal.SIGINT
        if name.startswith("signal ") and name[7:] in signal.Signals.__members__:
            signum = signal.Signals[name[7:]]

        def again() -> None:
            if not active.is_set() or not callable(signal.getsignal(signum)):
                return  # the block has ended: the signal would not be an interrupt now
            if hasattr(signal, "pthread_kill"):
                signal.pthread_kill(threading.main_thread().ident or 0, signum)
            else:
                _thread.interrupt_main(signum)

        try:
            timer = threading.Timer(0.01, again)
            timer.daemon = True
            timer.start()
        except RuntimeError:  # the interpreter is shutting down: nothing to interrupt
            pass

    return hook


@contextmanager
def terminate_as_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM and SIGHUP raise KeyboardInterrupt in the main thread,
    and an interrupt (Ctrl-C included) that lands in a finalizer or callback, where Python
    would print a traceback and drop it, is raised again in ordinary code.

    Outside the main thread (where signal handlers cannot be set) the block runs unchanged.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    wanted = [signal.SIGTERM] + ([signal.SIGHUP] if hasattr(signal, "SIGHUP") else [])
    previous = {s: signal.signal(s, _interrupt) for s in wanted}
    unraisable = sys.unraisablehook
    active = threading.Event()
    active.set()
    sys.unraisablehook = _redeliver(unraisable, active)
    try:
        yield
    finally:
        active.clear()
        sys.unraisablehook = unraisable
        for s, handler in previous.items():
            signal.signal(s, handler)
