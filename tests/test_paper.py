"""``shimmylab paper``: every figure written, every claim of the paper passing or a
documented deviation, the Fig. 5(c) transient, and the folder written all at once."""

from __future__ import annotations

import json

import pytest

from shimmylab._files import MARKER
from shimmylab.cli import main
from shimmylab.paper import STAGES, run_paper
from shimmylab.paper.validation import CLAIMS, DEVIATION, PASS, REPORTED

FIGURES = ("fig2a", "fig2b", "fig3", "fig4", "fig5a", "fig5b", "fig5c", "fig6a", "fig6b")


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory, fig3_set):
    """The whole command on the defaults, taking the curves and region map stored in this
    run (conftest.fig3_set)."""
    out = tmp_path_factory.mktemp("paper") / "out"
    code = main(["paper", "--out", str(out), "--reuse", "--json"])
    return code, out, json.loads((out / "validation.json").read_text())


def test_every_claim_passes_or_is_a_documented_deviation(paper_run):
    code, _, data = paper_run
    assert code == 0
    rows = {r["key"]: r for r in data["rows"]}
    assert set(rows) == {c.key for c in CLAIMS}
    bad = {k: (r["ours"], r["status"]) for k, r in rows.items()
           if r["status"] not in (PASS, DEVIATION, REPORTED)}
    assert not bad
    documented = {k for k, r in rows.items() if r["status"] == DEVIATION}
    # the lower Ht at 150 kN (Table 1 as printed), the DH on the high-speed flank (with
    # its consequence for "supercritical below 450 kN") and the rounded "~140 m/s"
    assert documented == {"ht150_lower", "ht_super450", "dh_right", "bistable_vmax"}
    assert all(rows[k]["note"] for k in documented)
    assert data["status"] == "pass except documented discrepancies"
    assert rows["ht150_lower"]["ours_value"] == pytest.approx(5.612, abs=0.01)
    assert not data["errors"]


def test_every_figure_is_written_with_its_data(paper_run):
    _, out, _ = paper_run
    for name in FIGURES:
        for suffix in (".png", ".svg", ".nc"):
            f = out / f"{name}{suffix}"
            assert f.is_file() and f.stat().st_size > 1000, f
    assert (out / "fig3_regions.nc").stat().st_size > 1000
    text = (out / "validation.md").read_text()
    assert "documented deviation" in text and "Table 1" in text
    assert not [p for p in out.parent.iterdir() if p.name.startswith(".")]


def test_fig5c_transient_has_both_frequencies_and_ends_lateral(paper_run):
    _, _, data = paper_run
    d = data["results"]["fig5c"]
    assert not d["orbit_stable"] and d["orbit_largest_multiplier"] > 1.0
    assert 12.0 < d["torsional_Hz"] < 14.0  # the torsional orbit at 155 m/s
    assert d["lateral_Hz"] == pytest.approx(16.1, abs=0.3)
    assert d["peak_first_Hz"] == pytest.approx(d["torsional_Hz"], abs=0.3)
    assert d["peak_last_Hz"] == pytest.approx(d["lateral_Hz"], abs=0.3)
    lo, hi = d["both_s"]
    assert hi - lo >= 20.0 and lo < d["switch_s"] <= hi + 5.0
    assert 100.0 < d["switch_s"] < d["t_end_s"] - 30.0
    assert d["end_motion"] == "lateral shimmy"


def test_the_folder_is_replaced_only_when_complete(tmp_path, monkeypatch):
    out = tmp_path / "p"
    out.mkdir()
    (out / "old.txt").write_text("earlier run")
    (out / MARKER).write_text("{}")  # as an earlier run of shimmylab left it

    def interrupted(ctx):
        (ctx.out / "half.png").write_text("")
        raise KeyboardInterrupt

    monkeypatch.setitem(STAGES, "fig5b", (STAGES["fig5b"][0], interrupted))
    with pytest.raises(KeyboardInterrupt):
        run_paper(out, workers=1, stages=["fig5b"])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p"]  # no partial folder
    assert (out / "old.txt").exists()
    monkeypatch.undo()
    summary = run_paper(out, workers=1, stages=["fig5a"])
    assert not (out / "old.txt").exists() and (out / "fig5a.png").exists()
    assert summary["status"] == "fail"  # the other stages' claims are not measured
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p"]


def test_stage_workers_build_a_file_model_from_its_spec(tmp_path):
    """A stage process loads the user's model again from its file (the spec, not the
    object): the example model's Fig. 5(a) stage runs in a spawned worker, and the summary
    names the model and the gear."""
    import shutil
    from pathlib import Path

    from shimmylab.model import get_model, model_spec
    from shimmylab.model.params import default_gear

    folder = tmp_path / "models"
    folder.mkdir(mode=0o700)
    example = Path(__file__).resolve().parents[1] / "examples" / "my_gear_model.py"
    target = folder / example.name
    shutil.copyfile(example, target)
    target.chmod(0o600)
    model = get_model(f"{target}:LaggedDamperGear")
    assert model_spec(model) == (f"{target}:LaggedDamperGear", ())
    summary = run_paper(tmp_path / "p", model=model, workers=2, stages=["fig5a"])
    assert summary["errors"] == {}, summary["errors"]
    assert summary["model"] == "lagged_damper_gear"
    assert summary["model_import"] == f"{target}:LaggedDamperGear"
    assert summary["gear"] == default_gear(model).name == "lagged_damper_gear"
    assert (tmp_path / "p" / "fig5a.png").exists()
    assert "lagged_damper_gear" in (tmp_path / "p" / "validation.md").read_text()


def test_another_gear_is_compared_not_validated():
    """For another model or gear every row is a comparison (agrees, differs or not
    measured, with the missing quantity named) and the run's status is 'comparison'."""
    from shimmylab.paper.validation import CLAIMS, COMPARISON, overall, validation_rows

    rows = validation_rows({}, paper_gear=False)
    assert len(rows) == len(CLAIMS)
    assert {r["status"] for r in rows} <= {"not measured", "reported"}
    assert all(r["ours"].startswith("not measured (") and "missing" in r["ours"]
               for r in rows if r["status"] == "not measured")
    assert overall(rows) == COMPARISON
    assert overall(validation_rows({})) == "fail"  # the paper's gear with nothing measured
