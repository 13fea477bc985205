"""The explorer without a browser: its computations, its server driven over HTTP as the
page drives it (bad input answered beside the field, the server alive after it; exports),
and the command line (address, port)."""

from __future__ import annotations

import csv
import io
import subprocess
import sys
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from shimmylab.explore import compute
from shimmylab.model.params import preset
from shimmylab.model.thota2009 import Thota2009


@pytest.fixture(scope="module")
def served() -> Iterator[str]:
    from shimmylab.explore.app import make_app
    from shimmylab.explore.server import make_server

    server = make_server(make_app(Thota2009(), preset("thota2009")), "127.0.0.1", 0)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{server.server_port}/"
    server.shutdown()
    server.server_close()


def test_fields_give_one_line_per_bad_value() -> None:
    gear = preset("thota2009")
    new, errors = compute.gear_from_fields(gear, {"c_psi": "1000 N*m*s/rad", "k_psi": "-5",
                                                  "e": "3 furlongs"})
    assert new.c_psi == 1000.0 and new.k_psi == gear.k_psi and new.e == gear.e
    assert set(errors) == {"k_psi", "e"}
    assert errors["k_psi"].startswith("k_psi = -5") and "must be in" in errors["k_psi"]
    assert all("\n" not in m for m in errors.values())
    # a rule between parameters: refused as a whole, the message beside its parameter
    same, errors = compute.gear_from_fields(gear, {"h": "1 m"})
    assert same == gear and list(errors) == ["h"] and "2 R" in errors["h"]
    # the fields' text gives the gear back exactly
    model = Thota2009()
    back, errors = compute.gear_from_fields(gear, compute.shown_values(model, gear))
    assert not errors and back.as_dict() == pytest.approx(gear.as_dict(), rel=1e-11)


def test_linear_map_and_hopf_lines() -> None:
    model, gear = Thota2009(), preset("thota2009")
    labels = compute.linear_regions(model)
    assert labels[0] == "straight rolling stable" and len(labels) == 4

    def code_at(g: Any) -> int:
        m = compute.linear_map(model, g, 100)
        return int(m.code[np.argmin(np.abs(m.Fz - 150e3)), np.argmin(np.abs(m.V - 40.0))])

    assert labels[code_at(gear)] == "torsional mode unstable"
    assert code_at(gear.replace(c_psi=1000.0)) == 0
    lines = compute.hopf_lines(model, gear)
    kinds = {p["critical"] for p in lines if "critical" in p}
    assert kinds == {"subcritical", "supercritical"}
    points = [q for p in lines if "points" in p for q in p["points"]]
    assert {q["kind"] for q in points} == {"HH", "DH"}
    with pytest.raises(compute.InputError, match="grid"):
        compute.linear_map(model, gear, 7)


def test_point_analyses_at_the_paper_point() -> None:
    model, gear = Thota2009(), preset("thota2009")
    modes = {m["mode"]: m for m in compute.point_modes(model, gear, 40.0, 150e3)}
    assert modes["torsional"]["growing"] and not modes["lateral"]["growing"]
    ts = compute.time_series(model, gear, 40.0, 150e3, "delta", 1e-3, 2.0)
    assert ts["motion"] == "torsional shimmy"
    assert ts["frequency_Hz"] == pytest.approx(10.6, abs=0.3)
    assert list(ts["series"]) == ["psi", "delta", "lam"]
    orbits = compute.point_orbits(model, gear, 40.0, 150e3)
    assert len(orbits) == 1 and orbits[0]["stable"]
    # the orbit's frequency is the simulated one (two methods)
    assert orbits[0]["frequency_Hz"] == pytest.approx(ts["frequency_Hz"], abs=0.05)
    assert max(orbits[0]["multipliers_abs"]) == pytest.approx(1.0, abs=1e-6)  # trivial
    with pytest.raises(compute.InputError, match="t_end"):
        compute.time_series(model, gear, 40.0, 150e3, "delta", 1e-3, 1e4)


def test_server_answers_bad_input_beside_the_field_and_carries_on(served: str) -> None:
    from shimmylab.explore.client import Session

    s = Session(served)
    errors = s.set_fields({"k_psi": "-5"})
    assert errors["k_psi"].startswith("k_psi = -5") and not errors["c_psi"]
    assert s.gear["k_psi"] == preset("thota2009").k_psi
    errors = s.set_fields({"c_psi": "1000 N*m*s/rad"})
    assert s.gear["c_psi"] == 1000.0 and errors["k_psi"]  # still refused, still shown
    seconds, answer = s.draw_map(50)
    heat = next(t for t in answer["map"]["figure"]["data"] if t["type"] == "heatmap")
    i = int(np.argmin(np.abs(np.asarray(heat["y"]) - 150.0)))
    j = int(np.argmin(np.abs(np.asarray(heat["x"]) - 40.0)))
    assert heat["z"][i][j] == 0  # stable with the stiffer damper
    assert len(heat["x"]) == 50 and seconds > 0


def test_exports(served: str) -> None:
    from shimmylab.explore.client import Session
    from shimmylab.io.gearfile import load_gear

    s = Session(served)
    s.set_fields({"c_psi": "450 N*m*s/rad"})
    res = s.call("dl-gear.data", [{"id": "dl-gear", "property": "data"}],
                 [{"id": "dl-gear-button", "property": "n_clicks", "value": 1}],
                 [{"id": "gear", "property": "data", "value": s.gear}])
    text = res["dl-gear"]["data"]["content"]
    assert "c_psi" in text
    point = {"V": 40.0, "Fz": 150e3}
    res = s.call("dl-csv.data",
                 [{"id": "dl-nc", "property": "data"}, {"id": "dl-csv", "property": "data"},
                  {"id": "export-message", "property": "children"}],
                 [{"id": "dl-csv-button", "property": "n_clicks", "value": 1},
                  {"id": "dl-nc-button", "property": "n_clicks", "value": None}],
                 [{"id": "point", "property": "data", "value": point},
                  {"id": "gear", "property": "data", "value": s.gear},
                  {"id": "dist-state", "property": "value", "value": "delta"},
                  {"id": "dist-amp", "property": "value", "value": "0.001"},
                  {"id": "t-end", "property": "value", "value": "1"}])
    rows = list(csv.reader(io.StringIO(res["dl-csv"]["data"]["content"])))
    assert rows[1] == ["t_s", "psi_rad", "delta_rad", "lam_m"]
    assert float(rows[-1][0]) == pytest.approx(1.0)
    res = s.call("dl-csv.data",
                 [{"id": "dl-nc", "property": "data"}, {"id": "dl-csv", "property": "data"},
                  {"id": "export-message", "property": "children"}],
                 [{"id": "dl-nc-button", "property": "n_clicks", "value": 1},
                  {"id": "dl-csv-button", "property": "n_clicks", "value": 1}],
                 [{"id": "point", "property": "data", "value": point},
                  {"id": "gear", "property": "data", "value": s.gear},
                  {"id": "dist-state", "property": "value", "value": "delta"},
                  {"id": "dist-amp", "property": "value", "value": "0.001"},
                  {"id": "t-end", "property": "value", "value": "1"}])
    import base64

    import xarray as xr

    blob = base64.b64decode(res["dl-nc"]["data"]["content"])
    with tempfile.TemporaryDirectory() as tmp:
        nc = Path(tmp) / "point.nc"
        nc.write_bytes(blob)
        with xr.open_dataset(nc) as ds:
            assert ds.attrs["motion"] == "torsional shimmy" and ds["psi"].attrs["units"] == "rad"
            assert float(ds["t_s"][-1]) == pytest.approx(1.0)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "gear.toml"
        path.write_text(text)
        assert load_gear(path).c_psi == 450.0


def _answers(line: str) -> None:
    """Wait until the server whose address ``line`` prints answers a page request."""
    import re
    import urllib.request

    found = re.search(r"http://\S+/", line)
    assert found is not None, line
    with urllib.request.urlopen(found.group(0) + "_dash-layout", timeout=60) as r:
        r.read()


def _explore(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "shimmylab", "explore", "--no-browser", *args],
                          capture_output=True, text=True, timeout=60)


def test_bad_port_is_one_line() -> None:
    res = _explore("--port", "70000")
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "--port" in lines[0] and "70000" in lines[0]


def test_other_host_warns() -> None:
    import signal

    proc = subprocess.Popen([sys.executable, "-m", "shimmylab", "explore", "--no-browser",
                             "--port", "0", "--host", "0.0.0.0"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    first = proc.stdout.readline()
    _answers(first)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=20)
    assert "http://0.0.0.0:" in first
    assert "warning: serving on 0.0.0.0" in err
    assert proc.returncode == 0


def test_jobs_report_progress_and_old_curves_are_drawn_stale(monkeypatch) -> None:
    """The job mechanics (thread, progress, result, failure) with the curves' computation
    replaced by a quick one; the map draws a finished job's curves for its own gear, and
    faint and marked stale for any other."""
    import time as _time

    from shimmylab.explore import jobs as jobs_mod
    from shimmylab.explore.app import Explorer, map_figure

    gate = threading.Event()

    def quick(model: Any, gear: Any, on_progress: Any = None) -> dict[str, Any]:
        on_progress(1, 3, "curves")
        gate.wait(10)
        if gear.c_psi == 777.0:
            raise RuntimeError("no convergence")
        return {"curves": [{"kind": "torus", "label": "T1", "V": [10.0, 20.0],
                            "Fz": [3e5, 4e5]}], "regions": {}, "failures": []}

    monkeypatch.setattr(jobs_mod, "nonlinear_curves", quick)
    model, gear = Thota2009(), preset("thota2009")
    ex = Explorer(model, gear)
    key = ex.jobs.start(gear)
    _time.sleep(0.1)
    st = ex.jobs.status(key)
    assert st is not None and st["state"] == "running" and st["done"] == 1
    assert ex.jobs.start(gear) == key  # one job per gear
    gate.set()
    for _ in range(100):
        if ex.jobs.status(key)["state"] == "done":
            break
        _time.sleep(0.05)
    assert ex.jobs.status(key)["state"] == "done"
    fig, note = map_figure(ex, gear, 50, "linear", None)
    torus = [t for t in fig["data"] if t.get("name", "").startswith("torus")]
    assert torus and torus[0]["opacity"] == 1.0 and "stale" not in torus[0]["name"]
    other = gear.replace(c_psi=500.0)
    fig, note = map_figure(ex, other, 50, "linear", None)
    torus = [t for t in fig["data"] if t.get("name", "").startswith("torus")]
    assert torus and torus[0]["opacity"] < 1.0 and "(stale)" in torus[0]["name"]
    assert "stale" in note
    bad = ex.jobs.start(gear.replace(c_psi=777.0))
    for _ in range(100):
        if ex.jobs.status(bad)["state"] != "running":
            break
        _time.sleep(0.05)
    assert ex.jobs.status(bad)["state"] == "failed"
    assert "no convergence" in ex.jobs.status(bad)["error"]
