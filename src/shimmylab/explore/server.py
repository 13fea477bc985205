"""Serve the explorer: a threaded WSGI server on 127.0.0.1 (another host only when asked),
the browser opened on its address, a clean stop on Ctrl-C or SIGTERM."""

from __future__ import annotations

import errno
import ipaddress
import signal
import socket
import sys
import threading
import webbrowser
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from shimmylab.errors import InputError

if TYPE_CHECKING:
    from shimmylab.model.base import Model
    from shimmylab.model.params import Gear

LOOPBACK = "127.0.0.1"
DEFAULT_PORT = 8050


def is_loopback(host: str) -> bool:
    """True for an address of this machine only (127.0.0.0/8, ::1, localhost)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def check_host(host: str) -> str:
    """An address to listen on: ``localhost`` or an IP address (no name is looked up)."""
    if host == "localhost":
        return host
    try:
        ipaddress.ip_address(host)
    except ValueError:
        raise InputError("host", host, "an IP address of this machine, e.g. 127.0.0.1 "
                         "(or localhost)") from None
    return host


def check_port(port: int) -> int:
    """A TCP port number (0: any free port)."""
    if not isinstance(port, int) or isinstance(port, bool) or not 0 <= port <= 65535:
        raise InputError("port", port, "a TCP port from 1 to 65535 (0: any free port)")
    return port


def make_server(app: Any, host: str, port: int) -> Any:
    """The WSGI server of ``app`` bound to (host, port); one line if the port is taken."""
    import logging

    from werkzeug.serving import make_server as werkzeug_server

    logging.getLogger("werkzeug").setLevel(logging.WARNING)  # (no line per request)
    host, port = check_host(host), check_port(port)
    try:
        return werkzeug_server(host, port, app.server, threaded=True)
    except socket.gaierror as err:
        raise InputError("host", host, f"an address of this machine ({err})") from None
    except OSError as err:
        if err.errno == errno.EADDRNOTAVAIL:
            raise InputError("host", host, "an address of this machine (it has no such "
                             "address)") from None
        raise InputError("port", port, f"a free port on {host} ({err.strerror or err}); "
                         "give another with --port, or --port 0 for any free one") from None


def _pool(workers: int, model: Model, gear: Gear) -> Any:
    """Worker processes for the maps (spawned, dying with this process, Ctrl-C left to it,
    each loading the map's kernels at once); None for one worker: the request threads
    compute themselves."""
    if workers <= 1:
        return None
    import multiprocessing
    import os
    from concurrent.futures import ProcessPoolExecutor

    from shimmylab._processes import (
        quiet_resource_tracker,
        sigint_blocked_in_children,
        worker_init,
    )
    from shimmylab.explore.compute import warm_up

    quiet_resource_tracker()
    pool = ProcessPoolExecutor(max_workers=workers,
                               mp_context=multiprocessing.get_context("spawn"),
                               initializer=worker_init, initargs=(os.getpid(),))
    with sigint_blocked_in_children():  # the workers start here
        pool.warming = [pool.submit(warm_up, model, gear)  # type: ignore[attr-defined]
                        for _ in range(workers)]
    return pool


def _stop_pool(pool: Any) -> None:
    """Stop the workers.  Their first tasks (loading the kernels) are let finish first, up
    to 10 s: a pool stopped while it is still sending them makes multiprocessing's queue
    thread print a traceback of the closed pipe."""
    from concurrent.futures import wait

    from shimmylab._processes import stop_workers

    warming = [f for f in getattr(pool, "warming", []) if not f.cancel()]
    wait(warming, timeout=10.0)
    stop_workers(pool)


def serve(model: Model, gear: Gear, *, host: str = LOOPBACK, port: int = DEFAULT_PORT,
          open_browser: bool = True, say: Callable[[str], None] = print,
          warn: Callable[[str], None] | None = None, workers: int | None = None) -> int:
    """Run the explorer until Ctrl-C or SIGTERM; returns the exit code (0).

    ``say`` prints the address and the stop (one line each); the browser is opened on the
    address unless ``open_browser`` is false; ``warn`` (default: standard error) is told
    once the server is bound to an address other machines can reach.  ``workers``
    processes (default one per core) compute the maps and Hopf curves, so that several
    pages use every core."""
    import os

    from shimmylab.limits import MAX_WORKERS, check_count

    workers = check_count("workers", (os.cpu_count() or 1) if workers is None else workers, 1,
                          MAX_WORKERS, "processes")
    from shimmylab.explore.app import DEFAULT_GRID, make_app

    app = make_app(model, gear)
    server = make_server(app, host, port)
    if not is_loopback(host):
        (warn or (lambda text: print(text, file=sys.stderr)))(
            f"warning: serving on {host}: other machines that reach this address can use "
            "the explorer and run computations here")
    ex = app.explorer
    previous = signal.getsignal(signal.SIGTERM)

    def stop(*_: Any) -> None:  # SIGTERM: as Ctrl-C
        raise KeyboardInterrupt

    try:  # (from here on Ctrl-C, whenever it comes, stops the server cleanly)
        if threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGTERM, stop)
        # the modules the request threads and the warm-up import lazily, imported here
        # first: a thread that finds a module half-imported by another fails (plotly's
        # JSON encoder took pandas from sys.modules while xarray was importing it)
        import pandas  # noqa: F401
        import plotly.io  # noqa: F401
        import xarray  # noqa: F401

        ex.pool = _pool(workers, model, gear)

        def warm() -> None:  # the first map here, while the browser and the workers start
            try:
                ex.linear(gear, DEFAULT_GRID, here=True)
                ex.hopf(gear, here=True)
            except Exception:  # (the page computes it again and says what went wrong)
                pass

        threading.Thread(target=warm, daemon=True, name="shimmylab-explore-warm").start()
        url = f"http://{host if ':' not in host else f'[{host}]'}:{server.server_port}/"
        say(f"shimmylab explore: {url}  (Ctrl-C stops it)")
        if open_browser:
            threading.Timer(0.5, webbrowser.open, args=(url,)).start()
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()
        if ex.pool is not None:
            _stop_pool(ex.pool)
        if threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGTERM, previous)
    say("shimmylab explore: stopped")
    return 0
