"""Where a sweep runs: the embedded local cluster, or a dask scheduler given by its address.

The local cluster listens on 127.0.0.1 only (scheduler, workers and dashboard), so no
other machine can reach it.  Its worker processes run :func:`dask_setup` first: they ignore
Ctrl-C (the terminal sends SIGINT to the whole process group; the client alone decides how
the run ends and closes the cluster) and die with the client process, even when it is
killed with SIGKILL.

A scheduler address is checked for its form before anything connects, and the connection
has a hard deadline: distributed's own timeouts do not bound every step of the handshake
(a server that accepts and never answers held a connection for minutes), so the address is
first probed (TCP connect, then the scheduler's ``identity`` reply) in a thread that is
abandoned at the deadline.  Results and the sweep definition travel to and from the
scheduler by pickle: connect only to a scheduler (and workers) you trust.
"""

from __future__ import annotations

import asyncio
import ipaddress
import logging
import os
import re
import socket
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from shimmylab.errors import InputError
from shimmylab.units import DisplayValue

__all__ = ["CONNECT_TIMEOUT_S", "LOOPBACK", "SCHEMES", "connect", "dask_setup", "local_cluster",
           "quiet_dask", "scheduler_address"]

CONNECT_TIMEOUT_S = 15.0
"""Longest time a connection to a scheduler may take, s."""

LOOPBACK = "127.0.0.1"
SCHEMES = ("tcp", "tls")
"""Protocols of a scheduler address (distributed's TCP, and TCP with TLS)."""

_PARENT_ENV = "SHIMMYLAB_SWEEP_CLIENT_PID"
_LABEL = r"[A-Za-z0-9](?:[A-Za-z0-9-]{0,61}[A-Za-z0-9])?"
_ADDRESS = re.compile(rf"(?:(?P<scheme>[A-Za-z][A-Za-z0-9+.-]*)://)?"
                      rf"(?P<host>\[[0-9A-Fa-f:.]+\]|{_LABEL}(?:\.{_LABEL})*\.?)"
                      rf"(?::(?P<port>\d{{1,5}}))?")
_FORM = "tcp://HOST:PORT or tls://HOST:PORT (a host name or IP address, a port 1-65535)"


def _shown(text: str) -> Any:
    """The address as it is shown in a message: cut to 80 characters."""
    return text if len(text) <= 80 else DisplayValue(f"{text[:60]!r}... ({len(text)} characters)")


def scheduler_address(given: str | None, environ: dict[str, str] | None = None
                      ) -> tuple[str | None, str]:
    """The checked scheduler address and where it came from.

    Parameters
    ----------
    given
        ``--scheduler`` (None: not given).
    environ
        Environment to read ``DASK_SCHEDULER_ADDRESS`` from (default ``os.environ``); an
        empty value counts as unset.

    Returns
    -------
    tuple
        ``(address, parameter)``: ``scheme://host:port`` (a missing scheme is ``tcp``) or
        None for the local cluster, and ``"scheduler"`` or ``"DASK_SCHEDULER_ADDRESS"``.

    Raises
    ------
    InputError
        At once, for anything but ``[tcp|tls://]HOST:PORT``.
    """
    name = "scheduler"
    if given is None:
        env = os.environ if environ is None else environ
        given, name = env.get("DASK_SCHEDULER_ADDRESS") or None, "DASK_SCHEDULER_ADDRESS"
        if given is None:
            return None, name
    if not isinstance(given, str):
        raise InputError(name, given, f"an address {_FORM}")
    text = given.strip()
    match = _ADDRESS.fullmatch(text) if len(text) <= 300 else None
    if match is None:
        raise InputError(name, _shown(given), f"an address {_FORM}")
    scheme = (match["scheme"] or "tcp").lower()
    if scheme not in SCHEMES:
        raise InputError(name, _shown(given), f"an address {_FORM}; the protocol {scheme!r} "
                         "is not supported")
    host = match["host"]
    if host.startswith("["):
        try:
            ipaddress.IPv6Address(host[1:-1])
        except ValueError:
            raise InputError(name, _shown(given), f"an address {_FORM}; {host} is not an IPv6 "
                             "address") from None
    elif len(host) > 253:
        raise InputError(name, _shown(given), f"an address {_FORM}; the host name is too long")
    if match["port"] is None:
        raise InputError(name, _shown(given), f"an address {_FORM}; the port is missing")
    port = int(match["port"])
    if not 1 <= port <= 65535:
        raise InputError(name, _shown(given), f"an address {_FORM}; port {port} is out of range")
    return f"{scheme}://{host}:{port}", name


# ------------------------------------------------------------------ connecting
def _host_port(address: str) -> tuple[str, int]:
    rest = address.split("://", 1)[1]
    host, port = rest.rsplit(":", 1)
    return host.strip("[]"), int(port)


def _within(seconds: float, work: Callable[[], Any]) -> tuple[bool, Any, BaseException | None]:
    """Run ``work`` in a daemon thread for at most ``seconds``: (finished, result, error).

    A thread that does not finish in time is abandoned: it is a daemon, holds nothing of the
    caller's, and ends by itself when its connection is closed or times out.
    """
    box: dict[str, Any] = {}

    def target() -> None:
        try:
            box["result"] = work()
        except BaseException as err:  # noqa: BLE001 - handed to the caller as a value
            box["error"] = err

    thread = threading.Thread(target=target, name="shimmylab-connect", daemon=True)
    thread.start()
    thread.join(max(seconds, 0.0))
    if thread.is_alive():
        return False, None, None
    return True, box.get("result"), box.get("error")


async def _identity(address: str, timeout: float) -> dict[str, Any]:
    """What the server at ``address`` says it is (the ``identity`` request of distributed)."""
    from distributed.comm import connect as comm_connect
    from distributed.security import Security

    comm = await comm_connect(address, timeout=timeout,
                              **Security().get_connection_args("client"))
    try:
        await comm.write({"op": "identity", "reply": True})
        reply = await comm.read()
    finally:
        comm.abort()
    return reply if isinstance(reply, dict) else {"reply": type(reply).__name__}


def _why(err: BaseException) -> str:
    text = " ".join(str(err).split())
    text = text if len(text) <= 120 else text[:117] + "..."
    return f"{type(err).__name__}: {text}" if text else type(err).__name__


def connect(address: str, *, timeout: float | None = None, parameter: str = "scheduler"
            ) -> Any:
    """A ``dask.distributed`` client of the scheduler at ``address``, within ``timeout`` s.

    The address is probed first: a TCP connection, then distributed's handshake and the
    scheduler's ``identity`` reply, each under the same deadline, in a thread that is
    abandoned when the deadline passes.  Only then is the client made (under what remains
    of the deadline).

    Raises
    ------
    InputError
        One line naming the address and why it is not a usable scheduler: unknown host,
        connection refused, no answer within the timeout, or not a dask scheduler.
    """
    import distributed  # noqa: F401 - imported before the clock starts
    from dask.distributed import Client

    timeout = CONNECT_TIMEOUT_S if timeout is None else timeout
    deadline = time.monotonic() + timeout
    allowed = "the address of a running dask scheduler"

    def refuse(reason: str) -> InputError:
        return InputError(parameter, _shown(address), f"{allowed}; {reason}")

    host, port = _host_port(address)

    def tcp() -> None:
        with socket.create_connection((host, port), timeout=max(timeout, 0.01)):
            pass

    done, _, err = _within(timeout, tcp)
    if not done or isinstance(err, TimeoutError):
        raise refuse(f"no answer within {timeout:g} s")
    if isinstance(err, socket.gaierror):
        raise refuse(f"unknown host {host!r}")
    if isinstance(err, ConnectionRefusedError):
        raise refuse(f"nothing listens on port {port} (connection refused)")
    if err is not None:
        raise refuse(f"cannot connect ({_why(err)})")

    def probe() -> dict[str, Any]:
        left = deadline - time.monotonic()
        return asyncio.run(asyncio.wait_for(_identity(address, left), left))

    done, reply, err = _within(deadline - time.monotonic(), probe)
    if not done or isinstance(err, TimeoutError | asyncio.TimeoutError):
        raise refuse(f"no dask handshake within {timeout:g} s")
    if err is not None:
        raise refuse(f"it does not speak the dask protocol ({_why(err)})")
    if reply.get("type") != "Scheduler":
        kind = reply.get("type", "something else")
        raise refuse(f"it is not a dask scheduler (it answered as {str(kind)[:40]!r})")

    def client() -> Any:
        left = max(deadline - time.monotonic(), 0.5)
        made = Client(address, timeout=f"{left}s", set_as_default=False)
        if time.monotonic() > deadline + 1.0:  # the caller has given up: do not leak it
            made.close()
        return made

    done, made, err = _within(max(deadline - time.monotonic(), 0.5), client)
    if not done:
        raise refuse(f"no connection within {timeout:g} s")
    if err is not None:
        raise refuse(f"the connection failed ({_why(err)})")
    return made


# ------------------------------------------------------------------ the local cluster
def local_cluster(n_workers: int) -> tuple[Any, Any]:
    """(client, cluster): ``n_workers`` single-threaded worker processes on 127.0.0.1."""
    from dask.distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                           host=LOOPBACK, dashboard_address=f"{LOOPBACK}:0",
                           worker_dashboard_address=None, silence_logs=logging.CRITICAL,
                           preload=[__name__], env={_PARENT_ENV: str(os.getpid())})
    try:
        return Client(cluster, set_as_default=False), cluster
    except BaseException:
        cluster.close()
        raise


def dask_setup(worker: Any) -> None:
    """Preload of the local cluster's workers (run in each worker process at its start).

    The worker ignores SIGINT, so that Ctrl-C in a terminal (SIGINT to the whole process
    group) reaches only the client, which ends the run and stops the workers; and it dies
    with the client process (:func:`shimmylab._processes.die_with_parent`).
    """
    import signal

    from shimmylab._processes import die_with_parent

    parent = os.environ.get(_PARENT_ENV)
    die_with_parent(int(parent) if parent and parent.isdigit() else None)
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the main thread of the worker process: nothing to do
        pass


@contextmanager
def quiet_dask() -> Iterator[None]:
    """Within the block the ``distributed`` loggers of this process print nothing.

    Every failure a sweep meets is reported as one line by the caller; distributed's own log
    lines (lost connections, closing comms, tracebacks of cancelled tasks) are noise then.
    """
    import distributed  # noqa: F401 - its import sets the levels of its loggers

    roots = ("distributed", "tornado", "asyncio")
    names = [n for n in list(logging.root.manager.loggerDict)
             if n in roots or n.startswith(tuple(f"{r}." for r in roots))]
    loggers = [logging.getLogger(n) for n in sorted(set(names) | set(roots))]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        for lg, level in zip(loggers, levels, strict=True):
            lg.setLevel(level)
