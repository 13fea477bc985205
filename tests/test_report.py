"""``shimmylab report`` as a person would use it: build the quick report of the Table 1 gear,
open it in headless Chromium and look at it.

The browser is Debian's ``chromium`` (installed by :mod:`browser` when missing and
possible), driven by playwright without any browser download of its own.  The screenshot
is kept in ``test-artifacts/report-screenshot.png`` at the repository root.
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path

import pytest

import browser  # tests/browser.py (pytest puts tests/ on the path)
from shimmylab._files import MARKER
from shimmylab.cli import main

ROOT = Path(__file__).resolve().parents[1]
ARTIFACTS = ROOT / "test-artifacts"

STATION_GEAR = """\
preset = "thota2009"
[[station]]
name = "lower strut tube"
D = "180 mm"
t = "16 mm"
material = "AISI 4340"
Kt = 1.5
"""

TABLES = ["gear-parameters", "stations", "materials", "hopf-points", "region-shares",
          "codim2-points", "time-series-table", "worst-points", "point-loads", "damper",
          "sensitivity-1", "scenario-summary", "scenario-takeoff", "scenario-landing"]


@pytest.fixture(scope="session")
def chromium() -> Path:
    return browser.chromium_or_skip()


@pytest.fixture(scope="session")
def report_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The quick report of the Table 1 gear given as a file with one [[station]] (no
    [gear] overrides: the gear is Table 1 itself)."""
    base = tmp_path_factory.mktemp("report")
    gear = base / "table1_station.toml"
    gear.write_text(STATION_GEAR, encoding="utf-8")
    out = base / "rep"
    start = time.perf_counter()
    assert main(["report", str(gear), "--out", str(out), "--quick"]) == 0
    print(f"quick report built in {time.perf_counter() - start:.1f} s")
    return out


def test_report_in_the_browser(report_dir: Path, chromium: Path) -> None:
    failed: list[str] = []
    with browser.page(chromium, 1280, 900) as (page, errors):
        page.on("requestfailed", lambda r: failed.append(f"{r.url}: {r.failure}"))
        page.on("response", lambda r: failed.append(f"{r.url}: HTTP {r.status}")
                if r.status >= 400 else None)
        page.goto((report_dir / "index.html").as_uri(), wait_until="load")
        images = page.evaluate("""() => Array.from(document.images).map(i => ({
            src: i.getAttribute('src'), ok: i.complete && i.naturalWidth > 0}))""")
        tables = page.evaluate("() => Array.from(document.querySelectorAll('table'))"
                               ".map(t => [t.id, t.rows.length])")
        toc = page.evaluate("() => Array.from(document.querySelectorAll('nav a'))"
                            ".map(a => a.getAttribute('href'))")
        header = page.inner_text("header")
        stations = page.inner_text("table#stations")
        stress = page.inner_text("section#stress")
        requests = page.evaluate("() => performance.getEntriesByType('resource')"
                                 ".map(e => e.name)")
        shot = report_dir / "screenshot.png"
        page.screenshot(path=str(shot), full_page=True)
    ARTIFACTS.mkdir(exist_ok=True)
    shutil.copyfile(shot, ARTIFACTS / "report-screenshot.png")

    assert not errors, errors
    assert not failed, failed
    assert len(images) >= 15
    assert all(i["ok"] for i in images), [i["src"] for i in images if not i["ok"]]
    assert all(r.startswith("file://") for r in requests), requests  # offline: no network
    ids = dict(tables)
    for name in TABLES:
        assert ids.get(name, 0) >= 2, f"table {name} missing or empty: {sorted(ids)}"
    assert ids["gear-parameters"] == 17  # header + the 16 parameters
    assert any(i.startswith("special-points-150") for i in ids)
    assert any(i.startswith("special-points-500") for i in ids)
    assert toc == ["#gear", "#stability", "#diagram", "#one-parameter", "#time-series",
                   "#stress", "#design", "#scenarios"]
    assert "thota2009" in header and "shimmylab" in header
    # the gear file's station is shown and used
    assert "lower strut tube" in stations and "180" in stations and "16" in stations
    assert "lower strut tube" in stress
    assert shot.stat().st_size > 100_000


def test_report_folder(report_dir: Path) -> None:
    import json

    files = sorted(p.name for p in (report_dir / "img").iterdir())
    assert all(f.endswith(".png") for f in files) and len(files) >= 15
    html = (report_dir / "index.html").read_text(encoding="utf-8")
    for marker in ("http://", "https://", "<script", "@import", "url("):
        assert marker not in html, marker
    for f in files:
        assert f'src="img/{f}"' in html
    doc = json.loads((report_dir / "report.json").read_text(encoding="utf-8"))
    assert doc["gear"] == "thota2009" and doc["quick"] is True
    assert [s["id"] for s in doc["sections"]][0] == "gear"
    assert not [p for p in report_dir.parent.iterdir() if p.name.startswith(".rep.")]


def test_wrong_unit_is_one_line_and_leaves_nothing(tmp_path: Path,
                                                   capfd: pytest.CaptureFixture[str]) -> None:
    gear = tmp_path / "bad.toml"
    gear.write_text('[gear]\nc_psi = "300 kg"\n', encoding="utf-8")
    out = tmp_path / "rep"
    start = time.perf_counter()
    assert main(["report", str(gear), "--out", str(out), "--quick"]) == 2
    assert time.perf_counter() - start < 5  # validated before any computation
    err = capfd.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert "c_psi" in lines[0] and "kg" in lines[0]
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]


def test_unknown_gear_name(tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    assert main(["report", "no_such_gear", "--out", str(tmp_path / "rep")]) == 2
    err = capfd.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "thota2009" in err[0]
    assert not (tmp_path / "rep").exists()


def test_late_error_leaves_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                   capfd: pytest.CaptureFixture[str]) -> None:
    """A failure after the first sections (here: injected into the stability section)
    removes the half-built folder, and an existing report stays as it was."""
    from shimmylab.errors import InputError
    from shimmylab.report import build

    def fail(ctx: object) -> None:
        raise InputError("stability", "injected", "a failure found late")

    sections = list(build.SECTIONS)
    sections[1] = (sections[1][0], sections[1][1], fail)  # type: ignore[assignment]
    monkeypatch.setattr(build, "SECTIONS", tuple(sections))
    out = tmp_path / "rep"
    assert main(["report", "thota2009", "--out", str(out), "--quick"]) == 2
    assert "injected" in capfd.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == []
    out.mkdir()
    (out / "index.html").write_text("old", encoding="utf-8")
    (out / MARKER).write_text("{}", encoding="utf-8")  # an earlier report of shimmylab
    assert main(["report", "thota2009", "--out", str(out), "--quick"]) == 2
    assert (out / "index.html").read_text(encoding="utf-8") == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]


def test_preset_name_is_the_table1_gear() -> None:
    from shimmylab.model.params import preset
    from shimmylab.report import resolve_gear

    gear, stations, materials, source, from_file = resolve_gear("thota2009")
    assert gear == preset("thota2009") and not from_file and source == "preset thota2009"
    assert stations[0].name.startswith("strut") and materials == {}
