"""Sweeps: the definition file, the per-point analyses, checkpoints and resuming, and runs on
a real dask.distributed cluster of two worker processes (also with a worker killed) that
equal the local run bit for bit."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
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
     "options.start", ("> 0",)),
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
    assert code == 2 and "an existing TOML file" in capsys.readouterr().err


# ------------------------------------------------------------------ local runs
@pytest.fixture(scope="module")
def local_address():
    """One LocalCluster of two worker processes shared by the tests that run small sweeps."""
    import logging

    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=":0", silence_logs=logging.ERROR) as cluster:
        yield cluster.scheduler_address


def test_stability_sweep_equals_the_direct_computation(tmp_path, thota, gear):
    from shimmylab.analyses.stability import modes

    spec = parse_spec(STABILITY)
    outcome = run_sweep(spec, tmp_path / "s.nc", workers=2)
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

    def stop_after_first(done, total):
        calls.append(done)
        if done > 0:
            raise KeyboardInterrupt

    with pytest.raises(SweepInterrupted) as err:
        run_sweep(spec, tmp_path / "s.nc", progress=stop_after_first, **at)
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


def test_basin_command(tmp_path, capsys, local_address):
    code = main(["basin", "--V", "100", "--Fz", "420kN", "--amplitude", "1:10:2",
                 "--direction", "0deg:270deg:4", "--out", str(tmp_path / "b.nc"), "--plot",
                 str(tmp_path / "b.png"), "--scheduler", local_address, "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and data["n_points"] == 8
    assert data["outcome_shares"]["lateral"] == 0.5
    assert (tmp_path / "b.png").stat().st_size > 0
    code = main(["basin", "--states", "psi,psi", "--out", str(tmp_path / "c.nc")])
    assert code == 2 and "--states" in capsys.readouterr().err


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


def test_killed_run_resumes_to_the_identical_result(slow_reference, tmp_path):
    spec, reference = slow_reference
    out = tmp_path / "killed.nc"
    proc = subprocess.Popen(_cli("sweep", str(spec), "--out", str(out), "--workers", "2"),
                            env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    _wait_for_chunks(parts_folder(out), 3, proc)
    os.killpg(proc.pid, signal.SIGKILL)  # the whole run: client and its local workers
    proc.wait()
    stored = len(list(parts_folder(out).glob("chunk-*.npz")))
    assert 3 <= stored < 15 and not out.exists()
    done = subprocess.run(_cli("sweep", str(spec), "--out", str(out), "--resume", "--json"),
                          env=_env(), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    data = json.loads(done.stdout)
    assert data["reused"] == 2 * stored and data["computed"] == 30 - 2 * stored
    identical(load(out), reference)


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
