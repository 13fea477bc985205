"""Sweeps: the definition file, the per-point analyses, checkpoints and resuming, and runs on
a real dask.distributed cluster of two worker processes (also with a worker killed) that
equal the local run bit for bit."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from shimmylab.cli import main
from shimmylab.errors import InputError
from shimmylab.sweep import parse_spec, run_sweep
from shimmylab.sweep.analyses import evaluate_point
from shimmylab.sweep.run import SweepInterrupted
from shimmylab.sweep.store import parts_folder

STABILITY = """
[sweep]
analysis = "stability"
chunk = 7
[grid]
V = "5:150:6"
Fz = ["100 kN", "300 kN", "500 kN"]
"""

# slow enough per chunk (about 0.3 s) for a kill to land mid-sweep
SLOW = """
[sweep]
analysis = "summary"
chunk = 2
[fixed]
Fz = "150 kN"
[grid]
V = "5:150:30"
[options]
t_end = "20 s"
rtol = 1e-11
"""


def identical(a: xr.Dataset, b: xr.Dataset) -> None:
    """Equal bit for bit: same variables, coordinates, attributes and values."""
    xr.testing.assert_identical(a, b)
    for name in a.variables:
        va, vb = a[name].values, b[name].values
        if va.dtype.kind == "f":
            assert np.array_equal(va.view(np.int64), vb.view(np.int64)), name
        else:
            assert np.array_equal(va, vb), name


def load(path: Path) -> xr.Dataset:
    with xr.open_dataset(path) as ds:
        return ds.load()


# ------------------------------------------------------------------ the definition file
def test_grid_and_samples():
    spec = parse_spec("""
[sweep]
analysis = "stability"
seed = 3
[fixed]
Fz = "150 kN"
[grid]
V = "10:100:4"
[sample]
n = 4000
c_psi = { dist = "uniform", rel = 0.2 }
L = { dist = "normal", std = "0.01 m" }
k_psi = { dist = "lognormal", sigma = 0.1 }
e = { dist = "triangular", low = "0.1 m", high = "0.14 m" }
""")
    assert spec.dims == ("V", "sample") and spec.shape == (4, 4000)
    assert spec.n_points == 16000
    c = spec.samples["c_psi"]
    assert 240 <= c.min() and c.max() <= 360 and abs(c.mean() - 300) < 2
    assert abs(spec.samples["L"].mean() - 0.3) < 1e-3
    assert abs(spec.samples["L"].std() - 0.01) < 5e-4
    assert abs(np.median(spec.samples["k_psi"]) - 380e3) < 3e3
    e = spec.samples["e"]
    assert 0.1 <= e.min() and e.max() <= 0.14 and abs(e.mean() - (0.1 + 0.12 + 0.14) / 3) < 1e-3
    point = spec.point(4000 * 2 + 17)
    assert point["V"] == 70.0 and point["Fz"] == 150e3
    assert point["c_psi"] == c[17]
    again = parse_spec(spec.source)
    assert again.fingerprint == spec.fingerprint
    assert parse_spec(spec.source.replace("seed = 3", "seed = 4")).fingerprint != \
        spec.fingerprint


@pytest.mark.parametrize(("text", "parameter"), [
    ("[sweep\nanalysis = 1", "SPEC"),
    ("[sweep]\nanalysis = 'fourier'", "sweep.analysis"),
    ("[sweep]\nanalysis = 'stability'\n[grid]\nV = '1:2:3'\n[fixd]\nFz = 1", "[fixd]"),
    ("[sweep]\nanalysis = 'stability'\n[grid]\nV = '1:2:3'\nbogus = '1:2:3'\n"
     "[fixed]\nFz = 1", "grid.bogus"),
    ("[sweep]\nanalysis = 'stability'\n[grid]\nV = '1:2:3'", "Fz"),
    ("[sweep]\nanalysis = 'stability'\n[grid]\nV = '5:1:3'\n[fixed]\nFz = 1", "grid.V"),
    ("[sweep]\nanalysis = 'stability'\n[grid]\nV = '1:5'\n[fixed]\nFz = 1", "grid.V"),
    ("[sweep]\nanalysis = 'stability'\n[grid]\nV = '1:5:3'\n[fixed]\nFz = '3 m'",
     "Fz"),
    ("[sweep]\nanalysis = 'stability'\n[grid]\nV = '1:5:3'\n[fixed]\nFz = 1\nV = 2",
     "grid.V"),
    ("[sweep]\nanalysis = 'stability'\n[fixed]\nV = 1\nFz = 1\n[sample]\nn = 5\n"
     "c_psi = { dist = 'beta' }", "sample.c_psi.dist"),
    ("[sweep]\nanalysis = 'stability'\n[fixed]\nV = 1\nFz = 1\n[sample]\nn = 5\n"
     "c_psi = { dist = 'normal', std = -1 }", "sample.c_psi.std"),
    ("[sweep]\nanalysis = 'summary'\n[fixed]\nV = 1\nFz = 1\n[options]\nt_end = 'long'",
     "options.t_end"),
    ("[sweep]\nanalysis = 'summary'\n[fixed]\nV = 1\nFz = 1\n[options]\ncolour = 1",
     "options.colour"),
    ("[sweep]\nanalysis = 'summary'\nchunk = 0\n[fixed]\nV = 1\nFz = 1", "sweep.chunk"),
])
def test_malformed_spec_is_one_line(text, parameter):
    with pytest.raises(InputError) as err:
        parse_spec(text)
    assert err.value.parameter == parameter
    assert "\n" not in str(err.value)


_BASE = "[sweep]\nanalysis = 'stability'\n"
_ONE = _BASE + "[fixed]\nFz = 1\nV = 1\n"


@pytest.mark.parametrize(("text", "parameter", "words"), [
    # the size of a sweep, from the counts alone
    (_BASE + "[fixed]\nFz = 1\n[grid]\nV = '1:250:1000000000'", "grid.V",
     ("1000000000 points", "at most 10000000")),
    (_BASE + "[fixed]\nFz = 1\n[grid]\nV = '1:250:20000000'", "grid.V",
     ("20000000 points", "at most 10000000")),
    (_BASE + "[fixed]\nFz = 1\n[grid]\nV = '1:250:99999999999999999999'", "grid.V",
     ("more than 10^12 points", "at most 10000000")),
    (_BASE + "[grid]\nV = '1:250:5000'\nFz = '1kN:300kN:5000'", "SPEC",
     ("25000000 points (V 5000 × Fz 5000)", "at most 10000000")),
    (_BASE + "[grid]\nV = '1:250:5000'\n[fixed]\nFz = 1\n[sample]\nn = 10000000\n"
     "c_psi = { dist = 'uniform', rel = 0.1 }", "SPEC", ("V 5000 × sample 10000000",)),
    # numbers that TOML accepts and a sweep cannot use
    (_BASE + "[fixed]\nFz = nan\nV = 1", "Fz", ("finite",)),
    (_BASE + "[fixed]\nFz = 1\n[grid]\nV = [inf, 2]", "grid.V", ("finite",)),
    (_BASE + "chunk = 99999999999999999999\n[fixed]\nFz = 1\nV = 1", "sweep.chunk",
     ("[1, 100000]",)),
    (_BASE + "chunk = 1e400\n[fixed]\nFz = 1\nV = 1", "sweep.chunk", ("[1, 100000]",)),
    (_ONE + "[sample]\nn = -5\nc_psi = { dist = 'uniform', rel = 0.1 }", "sample.n",
     ("[1, 10000000]",)),
    (_ONE + "[sample]\nn = 99999999999999999999\nc_psi = { dist = 'uniform', rel = 0.1 }",
     "sample.n", ("[1, 10000000]",)),
    (_BASE + "seed = -1\n[fixed]\nFz = 1\nV = 1", "sweep.seed", ("[0, ",)),
    (_BASE + "chunk = 1\n[fixed]\nFz = 1\n[grid]\nV = '1:250:2000000'", "sweep.chunk",
     ("at least 2 points per chunk", "at most 1000000 chunks")),
    (_ONE + "[sample]\nn = 5\nc_psi = { dist = 'uniform', rel = 1e308 }", "sample.c_psi",
     ("finite",)),
    (_ONE + "[sample]\nn = 5\nc_psi = { dist = 'uniform', low = -1e308, high = 1e308 }",
     "sample.c_psi", ("finite",)),
    (_ONE + "[sample]\nn = 5\nc_psi = { dist = 'lognormal', sigma = 1e300 }",
     "sample.c_psi", ("finite",)),
    (_ONE + "[sample]\nn = 5\nc_psi = { dist = 'normal', std = nan }",
     "sample.c_psi.std", ("finite",)),
    # options: a physical range and a work limit per point
    ("[sweep]\nanalysis = 'summary'\n[fixed]\nFz = 1\nV = 1\n[options]\nt_end = 1e300",
     "options.t_end", ("at most 3600 s",)),
    ("[sweep]\nanalysis = 'summary'\n[fixed]\nFz = 1\nV = 1\n[options]\ndt_out = 1e-300",
     "options.dt_out", ("at most 1000000 output samples",)),
    ("[sweep]\nanalysis = 'summary'\n[fixed]\nFz = 1\nV = 1\n[options]\ndt_out = 30",
     "options.dt_out", ("at most t_end = 20 s",)),
    ("[sweep]\nanalysis = 'summary'\n[fixed]\nFz = 1\nV = 1\n[options]\nrtol = 1e-300",
     "options.rtol", ("[1e-13, 0.1]",)),
    ("[sweep]\nanalysis = 'stress'\n[fixed]\nFz = 1\nV = 1\n[options]\nr_link = 1e300",
     "options.r_link", ("at most 2 m",)),
    ("[sweep]\nanalysis = 'stress'\n[fixed]\nFz = 1\nV = 1\n[options]\nt_settle = inf",
     "options.t_settle", ("finite",)),
    ("[sweep]\nanalysis = 'basin'\n[fixed]\nFz = 1\nV = 1\n[grid]\namplitude = [1]\n"
     "direction = [0]\n[options]\nt_max = 1e300", "options.t_max", ("at most 3600 s",)),
    ("[sweep]\nanalysis = 'continuation'\n[fixed]\nFz = 1\n[options]\nstart = -5",
     "options.start", ("a value of V in [0.1 m/s, 1e4 m/s]",)),
    ("[sweep]\nanalysis = 'continuation'\n[fixed]\nFz = 1\n[options]\nstart = 300",
     "options.stop", ("other than start",)),
])
def test_sizes_and_numbers_are_checked_before_anything_is_built(text, parameter, words):
    """Refused in one line naming the parameter, the value and the limit; the size of the
    sweep from the counts alone (a 10⁹-point axis allocates nothing: the peak is measured)."""
    import tracemalloc

    tracemalloc.start()
    try:
        with pytest.raises(InputError) as err:
            parse_spec(text)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert err.value.parameter == parameter
    message = str(err.value)
    assert "\n" not in message and all(w in message for w in words), message
    assert peak < 20e6  # a 10⁷-point axis alone would take 80 MB


def test_largest_sweep_is_accepted():
    spec = parse_spec(_BASE + "[grid]\nV = '1:250:1000'\nFz = '1kN:300kN:10000'")
    assert spec.n_points == 10_000_000 and spec.shape == (1000, 10000)
    assert spec.grid["V"][-1] == 250.0 and spec.grid["Fz"][0] == 1e3


def test_malformed_spec_on_the_command_line(tmp_path, capsys):
    spec = tmp_path / "bad.toml"
    spec.write_text("[sweep]\nanalysis = 'stability'\n[grid]\nV = '1:2:x'\n[fixed]\nFz = 1\n")
    code = main(["sweep", str(spec), "--out", str(tmp_path / "s.nc")])
    _, err = capsys.readouterr()
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("error: grid.V = ")
    assert not (tmp_path / "s.nc").exists() and not parts_folder(tmp_path / "s.nc").exists()
    code = main(["sweep", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "s.nc")])
    assert code == 2 and "no such file" in capsys.readouterr().err


# ------------------------------------------------------------------ local runs
@pytest.fixture(scope="module")
def local_address():
    """One LocalCluster of two worker processes shared by the tests that run small sweeps."""
    import logging

    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR) as cluster:
        yield cluster.scheduler_address


# ------------------------------------------------------------------ scheduler addresses
@pytest.mark.parametrize("address", [
    "foo://127.0.0.1:8786", "http://127.0.0.1:8786", "inproc://127.0.0.1:1", "tcp://127.0.0.1",
    "tls://", "tcp://", "garbage", "", "  ", "tcp://:8786", "tcp://127.0.0.1:0",
    "tcp://127.0.0.1:65536", "tcp://127.0.0.1:123456", "tcp://127.0.0.1:-1",
    "tcp://127.0.0.1:8786/status", "tcp://host name:8786", "tcp://[::zz]:8786",
    "tcp://" + "a" * 300 + ":1", "tcp://127.0.0.1:8786\nrm -rf", "x" * 5000,
])
def test_malformed_scheduler_address_is_one_line_before_anything(tmp_path, address, monkeypatch):
    spec = parse_spec(STABILITY)
    out = tmp_path / "s.nc"
    with pytest.raises(InputError) as err:
        run_sweep(spec, out, scheduler=address)
    message = str(err.value)
    assert err.value.parameter == "scheduler" and "tcp://HOST:PORT" in message
    assert "\n" not in message and len(message) < 400
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", address)
    if address.strip():  # empty counts as unset: the local cluster would start
        with pytest.raises(InputError) as err:
            run_sweep(spec, out)
        assert err.value.parameter == "DASK_SCHEDULER_ADDRESS"
    assert os.listdir(tmp_path) == []


def test_scheduler_address_forms():
    from shimmylab.sweep.cluster import scheduler_address

    env: dict[str, str] = {}
    assert scheduler_address("tcp://10.0.0.5:8786", env) == ("tcp://10.0.0.5:8786", "scheduler")
    assert scheduler_address(" 10.0.0.5:8786 ", env)[0] == "tcp://10.0.0.5:8786"
    assert scheduler_address("TLS://node-1.example.org:1", env)[0] == \
        "tls://node-1.example.org:1"
    assert scheduler_address("tcp://[::1]:65535", env)[0] == "tcp://[::1]:65535"
    assert scheduler_address(None, env) == (None, "DASK_SCHEDULER_ADDRESS")
    assert scheduler_address(None, {"DASK_SCHEDULER_ADDRESS": ""})[0] is None
    assert scheduler_address(None, {"DASK_SCHEDULER_ADDRESS": "h:2"}) == \
        ("tcp://h:2", "DASK_SCHEDULER_ADDRESS")


@pytest.fixture
def hostile_server():
    """Start a TCP server on 127.0.0.1 that misbehaves in the way asked; its address."""
    import socket
    import threading

    servers, connections = [], []

    def start(kind: str) -> str:
        srv = socket.socket()
        srv.bind(("127.0.0.1", 0))
        srv.listen(8)
        servers.append(srv)
        port = srv.getsockname()[1]
        if kind == "closed":  # nothing listens on the port any more
            srv.close()
            return f"tcp://127.0.0.1:{port}"

        def serve():
            while True:
                try:
                    conn, _ = srv.accept()
                except OSError:
                    return
                connections.append(conn)
                try:
                    if kind == "http":  # an HTTP server: reads the request, answers HTML
                        conn.recv(65536)
                        conn.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Type: text/html\r\n"
                                     b"\r\n<html><body>not dask</body></html>" * 20)
                    elif kind == "chatter":  # answers at once, with noise
                        conn.sendall(bytes(range(256)) * 4)
                except OSError:
                    pass  # "silent": accepts and never answers

        threading.Thread(target=serve, daemon=True).start()
        return f"tcp://127.0.0.1:{port}"

    yield start
    for c in connections + servers:
        c.close()


@pytest.mark.parametrize("kind", ["silent", "http", "chatter", "closed"])
def test_unusable_scheduler_fails_within_the_timeout(tmp_path, hostile_server, kind):
    """distributed's own timeouts do not bound its handshake (a silent server held the run
    for 600 s); the connection has a hard deadline and leaves nothing behind."""
    import dask.distributed  # noqa: F401 - its first import is not part of the deadline

    address = hostile_server(kind)
    spec = parse_spec(STABILITY)
    t0 = time.monotonic()
    with pytest.raises(InputError) as err:
        run_sweep(spec, tmp_path / "new" / "s.nc", scheduler=address, connect_timeout=0.5)
    elapsed = time.monotonic() - t0
    assert elapsed < 0.5 + 1.5, elapsed  # the deadline, and the start of a thread or two
    message = str(err.value)
    assert err.value.parameter == "scheduler" and address in message and "\n" not in message
    reason = {"silent": "within 0.5 s", "http": "dask protocol", "chatter": "dask protocol",
              "closed": "connection refused"}[kind]
    assert reason in message, message
    assert os.listdir(tmp_path) == []  # no checkpoint folder, no lock file, no folder


def test_an_output_that_is_not_a_result_file_is_refused_at_once(tmp_path):
    spec = parse_spec(STABILITY)
    (tmp_path / "s.nc").mkdir()
    (tmp_path / "s.nc" / "mine.txt").write_text("")
    with pytest.raises(InputError, match="a file name; this is a folder"):
        run_sweep(spec, tmp_path / "s.nc")
    (tmp_path / "x.nc.parts").mkdir()  # named like a checkpoint folder, holding a foreign file
    (tmp_path / "x.nc.parts" / "mine.txt").write_text("")
    with pytest.raises(InputError, match="files that shimmylab did not write"):
        run_sweep(spec, tmp_path / "x.nc")
    assert sorted(os.listdir(tmp_path)) == ["s.nc", "x.nc.parts"]
    assert os.listdir(tmp_path / "x.nc.parts") == ["mine.txt"]


def test_unusable_scheduler_on_the_command_line(tmp_path, hostile_server, capsys, monkeypatch):
    import shimmylab.sweep.cluster as cluster

    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT_S", 0.5)
    spec_file = tmp_path / "s.toml"
    spec_file.write_text(STABILITY)
    address = hostile_server("silent")
    code = main(["sweep", str(spec_file), "--out", str(tmp_path / "s.nc"), "--scheduler",
                 address])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert err.startswith(f"error: --scheduler = '{address}': the address of a running dask "
                          "scheduler; ") and err.endswith("within 0.5 s\n")
    assert sorted(os.listdir(tmp_path)) == ["s.toml"]


def _listening() -> list[tuple[int, str, int]]:
    """(pid, address, port) of every listening socket of this process and its children."""
    import psutil

    me = psutil.Process()
    found = []
    for proc in [me, *me.children(recursive=True)]:
        try:
            found += [(proc.pid, c.laddr.ip, c.laddr.port) for c in proc.net_connections("inet")
                      if c.status == psutil.CONN_LISTEN]
        except psutil.NoSuchProcess:
            pass
    return found


def test_stability_sweep_equals_the_direct_computation(tmp_path, thota, gear):
    """... on the embedded local cluster, which listens on 127.0.0.1 only."""
    from shimmylab.analyses.stability import modes

    spec = parse_spec(STABILITY)
    seen = {}

    def started(n, address, dashboard):
        seen.update(workers=n, address=address, dashboard=dashboard, sockets=_listening())

    outcome = run_sweep(spec, tmp_path / "s.nc", workers=2, on_start=started)
    assert seen["workers"] == 2 and seen["address"] is None
    sockets = seen["sockets"]  # scheduler, dashboard, 2 nannies, 2 workers and more
    assert len({pid for pid, _, _ in sockets}) >= 3 and len(sockets) >= 6
    assert {ip for _, ip, _ in sockets} == {"127.0.0.1"}, sockets
    ds = load(tmp_path / "s.nc")
    assert outcome.computed == 18 and outcome.reused == 0 and outcome.failed == 0
    assert ds["max_real"].dims == ("V", "Fz") and ds.attrs["spec"] == STABILITY
    assert ds.attrs["fingerprint"] == spec.fingerprint
    VV, FF = np.meshgrid(ds["V"].values, ds["Fz"].values, indexing="ij")
    m = modes(thota, thota.param_vector(gear, VV, FF))
    # point by point against the batched eigenvalues (seeded from neighbours): last bits
    np.testing.assert_allclose(ds["max_real"].values, m.max_real, rtol=1e-9, atol=1e-12)
    assert np.array_equal(ds["stable"].values, m.stable.astype(int))
    assert not parts_folder(tmp_path / "s.nc").exists()


def test_a_worker_is_not_a_scheduler(tmp_path, local_address):
    from dask.distributed import Client

    with Client(local_address, set_as_default=False) as client:
        worker = next(iter(client.scheduler_info()["workers"]))
    with pytest.raises(InputError, match="it is not a dask scheduler .it answered as 'Worker'"):
        run_sweep(parse_spec(STABILITY), tmp_path / "s.nc", scheduler=worker)
    assert os.listdir(tmp_path) == []


def test_failed_points_are_recorded_not_fatal(tmp_path, local_address):
    spec = parse_spec("""
[sweep]
analysis = "stability"
[fixed]
V = 40
Fz = "150 kN"
[sample]
n = 100
c_psi = { dist = "normal", mean = 20, std = 10 }
""")
    ds = run_sweep(spec, tmp_path / "s.nc", scheduler=local_address).dataset
    bad = ds["status"].values != "ok"
    assert bad.any() and (~bad).any()
    assert np.all(ds["c_psi"].values[bad] < 0) and np.all(ds["c_psi"].values[~bad] >= 0)
    assert all(s.startswith("c_psi = ") for s in ds["status"].values[bad])
    assert np.all(np.isnan(ds["max_real"].values[bad]))


def test_interrupted_run_resumes_to_the_identical_result(tmp_path, local_address):
    spec = parse_spec(STABILITY)
    at = {"scheduler": local_address}
    reference = run_sweep(spec, tmp_path / "ref.nc", **at).dataset
    calls = []

    def stop_after_first(done, total, what):
        calls.append(done)
        if done > 0:
            raise KeyboardInterrupt

    with pytest.raises(SweepInterrupted) as err:
        run_sweep(spec, tmp_path / "s.nc", on_progress=stop_after_first, **at)
    assert 1 <= err.value.stored < err.value.total == 3
    folder = parts_folder(tmp_path / "s.nc")
    assert folder.exists() and not (tmp_path / "s.nc").exists()
    with pytest.raises(InputError, match="pass --resume"):
        run_sweep(spec, tmp_path / "s.nc", **at)
    other = parse_spec(STABILITY.replace("chunk = 7", "chunk = 6"))
    with pytest.raises(InputError, match="different sweep definition"):
        run_sweep(other, tmp_path / "s.nc", resume=True, **at)
    stored = err.value.stored
    outcome = run_sweep(spec, tmp_path / "s.nc", resume=True, **at)
    assert outcome.reused == 7 * stored and outcome.computed == 18 - 7 * stored
    identical(load(tmp_path / "s.nc"), reference)
    assert not folder.exists()
    again = run_sweep(spec, tmp_path / "s.nc", resume=True)
    assert again.computed == 0 and again.reused == 18


def test_a_second_run_on_one_output_is_refused_and_a_dead_runs_lock_is_not(tmp_path):
    from shimmylab.sweep.store import OutputLock, lock_path

    spec = parse_spec(STABILITY)
    out = tmp_path / "s.nc"
    with OutputLock(out):  # as a running sweep holds it
        with pytest.raises(InputError) as err:
            run_sweep(spec, out, resume=True)
        assert "another shimmylab sweep on it is running" in str(err.value)
        assert sorted(os.listdir(tmp_path)) == [".s.nc.lock"]
    assert os.listdir(tmp_path) == []  # released and removed
    lock_path(out).write_text("12345\n")  # what a killed run leaves: a file nobody locks
    with OutputLock(out):
        assert lock_path(out).read_text() == f"{os.getpid()}\n"
    assert os.listdir(tmp_path) == []


def test_a_killed_write_and_damaged_chunks_are_cleaned_up(tmp_path, local_address, monkeypatch):
    """A run killed while writing the result leaves its temporary file; the next run removes
    it (and only it), finds the damaged chunks, computes only those and writes the result of
    an uninterrupted run."""
    import shimmylab.sweep.run as run_module
    from shimmylab.sweep.store import temporary_path

    spec = parse_spec(STABILITY.replace("chunk = 7", "chunk = 4"))  # chunks of 4 4 4 4 2
    at = {"scheduler": local_address}
    reference = run_sweep(spec, tmp_path / "ref.nc", **at).dataset
    out = tmp_path / "s.nc"

    def killed_while_writing(ds, target):
        temporary_path(target).write_bytes(b"CDF\x01 half a file")
        raise KeyboardInterrupt

    with monkeypatch.context() as m:
        m.setattr(run_module, "_write", killed_while_writing)
        with pytest.raises(SweepInterrupted, match="all 5 chunks are stored in s.nc.parts; "
                           "run again with --resume to write the result"):
            run_sweep(spec, out, **at)
    ours = [n for n in os.listdir(tmp_path) if n.endswith(".tmp")]
    assert len(ours) == 1 and ours[0].startswith(".s.nc.")
    (tmp_path / ".s.nc.0123abcd.tmp").mkdir()  # a killed .zarr write: a folder
    (tmp_path / ".s.nc.0123abcd.tmp" / "x").write_text("")
    foreign = ["s.nc.0123abcd.tmp", ".s.nc.0123abcd.tmp.keep", ".t.nc.0123abcd.tmp",
               ".s.nc.0123ABCZ.tmp", ".s.nc.tmp", "s.nc.old"]
    for name in foreign:
        (tmp_path / name).write_text("not shimmylab's")
    parts = parts_folder(out)
    chunk = [parts / f"chunk-{k:06d}.npz" for k in range(5)]
    chunk[0].write_bytes(chunk[0].read_bytes()[:200])  # truncated
    chunk[1].write_bytes(os.urandom(3000))  # garbage
    np.savez(chunk[2].with_suffix(".tmp.npz"), max_real=np.zeros(4))  # other arrays
    os.replace(chunk[2].with_suffix(".tmp.npz"), chunk[2])
    chunk[3].write_bytes(chunk[4].read_bytes())  # the right arrays, of 2 points instead of 4
    (parts / ".chunk-000004.npz.ab12cd_9").write_bytes(b"half")  # a killed chunk write

    outcome = run_sweep(spec, out, resume=True, **at)
    assert outcome.reused == 2 and outcome.computed == 16 and outcome.failed == 0
    identical(load(out), reference)
    left = sorted(os.listdir(tmp_path))
    assert left == sorted(["ref.nc", "s.nc", *foreign]), left
    assert all((tmp_path / n).read_text() == "not shimmylab's" for n in foreign)


def test_failures_after_the_start_are_one_line(tmp_path, monkeypatch, capsys):
    """A chunk that raises, or workers that cannot run the sweep: one line, exit 1, the
    stored chunks kept (workers in this process, so that the failures can be planted)."""
    import logging

    from dask.distributed import LocalCluster

    import shimmylab.sweep.run as run_module

    spec_file = tmp_path / "s.toml"
    spec_file.write_text(STABILITY)
    args = ["sweep", str(spec_file), "--out", str(tmp_path / "s.nc")]

    real = run_module.run_chunk

    def broken(spec, indices):
        if indices[0] == 7:
            raise ValueError("a bug\nin one chunk")
        return real(spec, indices)

    def unable(spec):
        raise ModuleNotFoundError("No module named 'shimmylab'")

    with LocalCluster(n_workers=1, processes=False, host="127.0.0.1", protocol="tcp",
                      dashboard_address=None, silence_logs=logging.CRITICAL) as cluster:
        args += ["--scheduler", cluster.scheduler_address]
        monkeypatch.setattr(run_module, "run_chunk", broken)
        assert main(args) == 1
        err = capsys.readouterr().err
        assert re.fullmatch(r"error: chunk 1 \(points 7–13\) failed \(ValueError: a bug in one "
                            r"chunk\); [012] of 3 chunks are stored in s.nc.parts; run again "
                            r"with --resume to continue\n", err), err
        monkeypatch.setattr(run_module, "warm_up", unable)
        assert main([*args, "--resume"]) == 1
        err = capsys.readouterr().err
        assert err == ("error: the workers cannot run the sweep (ModuleNotFoundError: No module "
                       "named 'shimmylab')\n")
    assert not (tmp_path / "s.nc").exists()


def test_basin_map_is_bistable_and_odd_symmetric(tmp_path, thota, gear, local_address):
    """At (100 m/s, 420 kN) both shimmies attract; x → −x maps the model onto itself, so a
    disturbance and its opposite lead to the same motion."""
    from shimmylab.analyses.regions import settled_motion

    spec = parse_spec("""
[sweep]
analysis = "basin"
[fixed]
V = 100
Fz = "420 kN"
[grid]
amplitude = [1, 10]
direction = "0deg:315deg:8"
""")
    ds = run_sweep(spec, tmp_path / "b.nc", scheduler=local_address).dataset
    out = ds["outcome"].values
    assert set(out.ravel()) == {"torsional", "lateral"}
    assert np.array_equal(out[:, :4], out[:, 4:])
    assert out[0, 0] == "torsional" and out[0, 2] == "lateral"
    direct = settled_motion(thota, gear, 100.0, 420e3, {"delta": 10 * np.radians(0.1)})
    assert direct.motion == "lateral shimmy" and out[1, 2] == "lateral"
    assert ds["delta_0"].values[1, 2] == pytest.approx(10 * np.radians(0.1))


def test_basin_command(tmp_path, capsys, local_address, gear):
    """... with --gear as in every command: the Table 1 gear under another name, in a folder
    whose name needs quoting in TOML."""
    folder = tmp_path / 'my "gears" \\ ü'
    folder.mkdir()
    (folder / "g.toml").write_text(f'name = "table one"\n[gear]\nc_psi = {gear.c_psi!r}\n')
    code = main(["basin", "--V", "100", "--Fz", "420kN", "--amplitude", "1:10:2",
                 "--direction", "0deg:270deg:4", "--out", str(tmp_path / "b.nc"), "--plot",
                 str(tmp_path / "b.png"), "--scheduler", local_address, "--json", "--gear",
                 str(folder / "g.toml")])
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and data["n_points"] == 8
    assert data["outcome_shares"]["lateral"] == 0.5
    assert (tmp_path / "b.png").stat().st_size > 0
    ds = load(tmp_path / "b.nc")
    assert ds.attrs["gear"] == "table one"
    assert tomllib.loads(ds.attrs["spec"])["sweep"]["gear"] == str(folder / "g.toml")
    assert json.loads(ds.attrs["gear_parameters_SI"]) == gear.as_dict()
    code = main(["basin", "--states", "psi,psi", "--out", str(tmp_path / "c.nc")])
    assert code == 2 and "--states" in capsys.readouterr().err
    code = main(["basin", "--gear", str(tmp_path / "none.toml"), "--out", str(tmp_path / "c.nc")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "none.toml" in err
    assert not (tmp_path / "c.nc").exists()


def test_evaluate_point_reports_bad_values(gear):
    result, status = evaluate_point("stability", "thota2009", gear, {"V": -1.0, "Fz": 1.0}, {})
    assert result == {} and status.startswith("V = ")


# ------------------------------------------------------------------ real processes
def _env() -> dict[str, str]:
    env = dict(os.environ)
    env.pop("DASK_SCHEDULER_ADDRESS", None)
    return env


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-c", "import sys; from shimmylab.cli import main; "
            "sys.exit(main(sys.argv[1:]))", *args]


def _wait_for_chunks(folder: Path, n: int, proc: subprocess.Popen, timeout: float = 120) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if folder.exists() and len(list(folder.glob("chunk-*.npz"))) >= n:
            return
        assert proc.poll() is None, "the sweep ended before it could be interrupted"
        time.sleep(0.05)
    raise AssertionError("no chunks appeared")


@pytest.fixture(scope="module")
def slow_reference(tmp_path_factory):
    """The slow sweep run locally by the command line (embedded LocalCluster, 2 workers)."""
    folder = tmp_path_factory.mktemp("slow")
    spec = folder / "slow.toml"
    spec.write_text(SLOW)
    out = folder / "local.nc"
    done = subprocess.run(_cli("sweep", str(spec), "--out", str(out), "--json"), env=_env(),
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["workers"] == os.cpu_count()
    return spec, load(out)


@pytest.fixture
def cluster(tmp_path):
    """A dask scheduler and two single-threaded worker processes, started here."""
    info = tmp_path / "scheduler.json"
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler",
                               "--scheduler-file", str(info), "--port", "0", "--no-dashboard"],
                              env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    t0 = time.monotonic()
    while not info.exists() and time.monotonic() - t0 < 60:
        time.sleep(0.1)
    workers = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker",
                                 "--scheduler-file", str(info), "--nthreads", "1", "--no-nanny",
                                 "--no-dashboard"], env=_env(), stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL) for _ in range(2)]
    procs += workers
    try:
        address = json.loads(info.read_text())["address"]
        from dask.distributed import Client

        with Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=60)
        yield address, workers
    finally:
        for p in procs:
            p.kill()
            p.wait()


def test_cluster_run_equals_local_run_with_a_worker_killed(slow_reference, cluster, tmp_path):
    spec, reference = slow_reference
    address, workers = cluster
    out = tmp_path / "cluster.nc"
    # the scheduler named by the environment (the basin test passes --scheduler)
    proc = subprocess.Popen(_cli("sweep", str(spec), "--out", str(out), "--json"),
                            env={**_env(), "DASK_SCHEDULER_ADDRESS": address},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for_chunks(parts_folder(out), 3, proc)
    workers[0].send_signal(signal.SIGKILL)  # a lost worker: its chunk runs again elsewhere
    stdout, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 0, stderr
    data = json.loads(stdout)
    assert data["scheduler"] == address and data["workers"] == 2
    assert data["computed"] == 30 and data["reused"] == 0
    identical(load(out), reference)


def _alive(procs, timeout: float = 15.0) -> list[int]:
    """The processes of ``procs`` still running after up to ``timeout`` s (zombies count as
    ended: their parent is gone and whoever adopted them reaps them when it likes)."""
    import psutil

    t0 = time.monotonic()
    while True:
        alive = []
        for p in procs:
            try:
                if p.is_running() and p.status() != psutil.STATUS_ZOMBIE:
                    alive.append(p.pid)
            except psutil.NoSuchProcess:
                pass
        if not alive or time.monotonic() - t0 > timeout:
            return alive
        time.sleep(0.1)


def _files(folder: Path, *skip: str) -> dict[str, tuple[int, int]]:
    """Name → (size, modification time) of everything in ``folder`` but ``skip``."""
    return {str(p.relative_to(folder)): (p.stat().st_size, p.stat().st_mtime_ns)
            for p in folder.rglob("*") if p.relative_to(folder).parts[0] not in skip}


def test_interrupted_terminated_and_killed_runs_resume_to_the_identical_result(
        slow_reference, tmp_path, capsys):
    """Ctrl-C (SIGINT to the process group, as a terminal sends it), SIGTERM and SIGKILL to
    the main process of ``python -m shimmylab sweep``: each time no process of its tree
    survives, no file but the checkpoint folder and the lock file is touched, the first two
    end in one line and exit 130; a second sweep on the same output is refused at once while
    one runs; the last run resumes to the result of an uninterrupted run."""
    import psutil

    spec, reference = slow_reference
    out = tmp_path / "run [red].nc"  # rich markup in a file name is printed as it is
    parts, lock = parts_folder(out), f".{out.name}.lock"
    for name in ("notes.txt", ".run [red].nc.notmine.tmp", "run [red].nc.old", "run.nc.parts"):
        (tmp_path / name).write_text("not shimmylab's")
    before = _files(tmp_path)

    def start(*extra: str) -> subprocess.Popen:
        return subprocess.Popen([sys.executable, "-m", "shimmylab", "sweep", str(spec),
                                 "--out", str(out), "--workers", "1", *extra], env=_env(),
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                start_new_session=True)

    def stop(proc: subprocess.Popen, at_least: int, how) -> tuple[str, list[int]]:
        _wait_for_chunks(parts, at_least, proc)
        tree = psutil.Process(proc.pid).children(recursive=True)
        assert len(tree) >= 2  # the worker and the resource tracker
        how(proc)
        _, err = proc.communicate(timeout=120)
        return err, _alive(tree)

    def stored() -> int:
        return len(list(parts.glob("chunk-*.npz")))

    # 1. Ctrl-C in a terminal
    proc = start()
    err, alive = stop(proc, 2, lambda p: os.killpg(p.pid, signal.SIGINT))
    n1 = stored()
    assert proc.returncode == 130 and alive == []
    assert err == (f"interrupted: {n1} of 15 chunks are stored in {parts.name}; run again "
                   "with --resume to compute the rest\n")
    assert _files(tmp_path, parts.name) == before  # the lock file is gone as well

    # 2. SIGTERM to the main process; meanwhile a second run on the same output
    proc = start("--resume")
    _wait_for_chunks(parts, n1 + 1, proc)
    code = main(["sweep", str(spec), "--out", str(out), "--resume"])
    second = capsys.readouterr().err
    assert code == 2 and second.count("\n") == 1
    assert "another shimmylab sweep on it is running" in second
    err, alive = stop(proc, n1 + 2, lambda p: p.send_signal(signal.SIGTERM))
    n2 = stored()
    assert proc.returncode == 130 and alive == [] and n2 > n1
    assert err == (f"interrupted: {n2} of 15 chunks are stored in {parts.name}; run again "
                   "with --resume to compute the rest\n")
    assert _files(tmp_path, parts.name) == before

    # 3. SIGKILL to the main process alone: its workers must die with it
    proc = start("--resume")
    err, alive = stop(proc, n2 + 2, lambda p: p.kill())
    n3 = stored()
    assert proc.returncode == -signal.SIGKILL and alive == [] and 15 > n3 > n2
    assert _files(tmp_path, parts.name, lock) == before  # the dead run's lock file stays

    # 4. the lock of the dead run does not block; the result is the uninterrupted one
    done = subprocess.run(_cli("sweep", str(spec), "--out", str(out), "--resume"),
                          env=_env(), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0 and done.stderr == "", done.stderr
    assert f"wrote {out}: 30 points ({30 - 2 * n3} computed, {2 * n3} from the checkpoint, " \
        "0 failed)" in done.stdout
    identical(load(out), reference)
    assert _files(tmp_path, out.name) == before


def test_continuation_and_stress_points(gear, thota):
    """The continuation analysis finds the Hopf points the eigenvalue root finder finds; the
    stress analysis gives the loads of the stress command at (40 m/s, 150 kN)."""
    from shimmylab.analyses.stability import linear_hopf_points

    spec = parse_spec("[sweep]\nanalysis = 'continuation'\n[fixed]\nFz = '150 kN'\n")
    result, status = evaluate_point("continuation", "thota2009", gear, spec.point(0),
                                    spec.options)
    assert status == "ok" and result["n_hopf"] == 2
    roots = [h.V for h in linear_hopf_points(thota, gear, 150e3)]
    np.testing.assert_allclose(result["hopf_value"][:2], roots, rtol=1e-6)
    assert list(result["hopf_mode"][:2]) == ["torsional", "torsional"]
    assert np.all(result["hopf_l1"][:2] < 0) and np.isnan(result["hopf_value"][2])
    spec = parse_spec("[sweep]\nanalysis = 'stress'\n[fixed]\nV = 40\nFz = '150 kN'\n")
    result, status = evaluate_point("stress", "thota2009", gear, spec.point(0), spec.options)
    assert status == "ok" and result["motion"] == "torsional shimmy"
    assert result["M_t_amplitude"] == pytest.approx(51.38e3, rel=2e-3)
    # SWT critical-plane rate of shimmy_stress at this point (θc = 180°, plane β = 135°:
    # σ_n amplitude 99.4 MPa on mean −9.7 MPa, f / N = 2.13e-12 per s); worked by hand and
    # checked against rainflow over 60 s of simulated shimmy in
    # tests/structures/test_shimmy_stress.py (was 3.74e-10 with the signed von Mises stress)
    assert result["damage_rate"] == pytest.approx(2.127e-12, rel=0.01)


def test_sweep_of_another_model_carries_its_spec_and_groups(torsion, gear):
    """A sweep names its model by spec (what worker processes build it from); the points of
    a torsion-only stability sweep are its eigenvalues at straight rolling, with outputs of
    its one oscillatory group; the basin analysis disturbs that group's two states."""
    from shimmylab.analyses.stability import modes
    from shimmylab.sweep.analyses import ANALYSES, basin_outcomes, basin_states
    from shimmylab.sweep.run import run_chunk

    spec = parse_spec('[sweep]\nanalysis = "stability"\nmodel = "torsion_only"\n'
                      '[fixed]\nFz = 150e3\n[grid]\nV = "20:60:3"\n')
    assert spec.model_spec == ("torsion_only", ())
    assert spec.gear.name == "torsion_only"  # the model's own preset by default
    out = run_chunk(spec, np.arange(spec.n_points))
    assert set(out) == {"max_real", "stable", "torsional_growth_rate", "torsional_frequency",
                        "torsional_damping_ratio", "status"}
    p = torsion.param_vector(gear, np.array([20.0, 40.0, 60.0]), 150e3)
    assert np.allclose(out["max_real"], modes(torsion, p).max_real, rtol=1e-12)
    assert basin_states(torsion, {}) == ["psi", "psi_dot"]
    assert basin_outcomes(torsion) == {"none": 0, "torsional": 1, "unsettled": -1}
    names = [o.name for o in ANALYSES["basin"].outputs(torsion, {"states": None})]
    assert "psi_0" in names and "psi_dot_0" in names


def test_a_gear_file_gives_the_sweep_its_model_and_laws(tmp_path, capsys):
    """Only a gear file: the sweep runs its model with the laws it picks (what the worker
    processes build); the stress of a torsional shimmy with the linear tyre law is that of
    ``stress --gear`` with the same file, not of the default stretched string."""
    from shimmylab.sweep.run import run_chunk

    (tmp_path / "linear.toml").write_text('model = "thota2009"\n[tyre]\nmodel = "linear"\n',
                                          encoding="utf-8")
    text = ('[sweep]\nanalysis = "stress"\ngear = "linear.toml"\n'
            '[fixed]\nV = 40\nFz = "150 kN"\n')
    spec = parse_spec(text, base=tmp_path)
    assert spec.model == "thota2009" and dict(spec.model_spec[1])["tyre"] == "linear"
    linear = run_chunk(spec, np.arange(1))["M_t_amplitude"][0]
    string = run_chunk(parse_spec(text.replace('gear = "linear.toml"\n', "")),
                       np.arange(1))["M_t_amplitude"][0]
    assert abs(linear / string - 1) > 0.01  # the laws differ away from straight rolling
    capsys.readouterr()
    code = main(["stress", "--V", "40", "--Fz", "150kN", "--gear",
                 str(tmp_path / "linear.toml"), "--json"])
    assert code == 0
    direct = json.loads(capsys.readouterr().out)["loads"]["M_t"]["amplitude_N_m"]
    assert linear == pytest.approx(direct, rel=1e-9)
    with pytest.raises(InputError, match="sweep.model"):
        parse_spec(text.replace("[fixed]", 'model = "torsion_only"\n[fixed]'), base=tmp_path)


def test_basin_scales_default_to_the_models_disturbances(torsion):
    """Without options.scales a basin disturbs each state by its model's typical size:
    1° and 0.1° for ψ and δ of the 2009 model, 1° and 10°/s for ψ and ψ̇ of torsion-only."""
    thota_spec = parse_spec('[sweep]\nanalysis = "basin"\n[fixed]\nV = 100\nFz = "420 kN"\n'
                            '[grid]\namplitude = "1:2:2"\n')
    assert thota_spec.options["states"] == ["psi", "delta"]
    assert thota_spec.options["scales"] == pytest.approx(np.radians([1.0, 0.1]), rel=1e-12)
    spec = parse_spec('[sweep]\nanalysis = "basin"\nmodel = "torsion_only"\n[fixed]\nV = 100\n'
                      'Fz = "150 kN"\n[grid]\namplitude = "1:2:2"\n')
    assert spec.options["states"] == ["psi", "psi_dot"]
    assert spec.options["scales"] == pytest.approx(np.radians([1.0, 10.0]), rel=1e-12)
