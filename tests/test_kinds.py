"""The closed vocabularies of results and the one label format."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from shimmylab.kinds import BranchKind, PointKind, point_label
from shimmylab.results import Branch, SpecialPoint

RESULTS_PAGE = Path(__file__).resolve().parents[1] / "docs" / "results.md"


@pytest.mark.parametrize("kind", [*BranchKind, *PointKind], ids=str)
def test_every_kind_is_documented_with_its_test_function(kind: str) -> None:
    rows = [line for line in RESULTS_PAGE.read_text(encoding="utf-8").splitlines()
            if line.startswith("|")]
    cells = [[c.strip() for c in row.strip("|").split("|")] for row in rows]
    resonances = ("R1", "R2", "R3", "R4")
    named = [c for c in cells if c[0] == f"`{kind}`"
             or (kind in resonances and c[0] == "`R1` … `R4`")]
    assert named, f"docs/results.md has no row for {kind}"
    assert all(len(c) == 3 and len(c[2]) > 10 for c in named)


def test_a_kind_outside_the_vocabulary_cannot_be_built() -> None:
    with pytest.raises(ValueError):
        SpecialPoint("XX", "XX1", 0, {"V": 1.0})
    with pytest.raises(ValueError):
        Branch("bogus", "m", "g", "V", {"V": np.zeros(2)}, [])
    sp = SpecialPoint("SL", "SL1", 0, {"V": 1.0, "Fz": 2e3})
    assert sp.kind is PointKind.SL and sp.kind == "SL"


def test_labels_have_one_format() -> None:
    counts: dict[str, int] = {}
    assert [point_label(b, counts) for b in ("SL", "SL", "Ht", "R1", "R1", "LPNS")] == [
        "SL1", "SL2", "Ht1", "R1-1", "R1-2", "LPNS1"]


def test_results_show_concisely_and_as_a_table() -> None:
    sp = SpecialPoint("H", "Ht1", 3, {"V": 40.123456, "Fz": 150e3}, 0.1,
                      status="located", precision=2e-10)
    br = Branch("equilibrium", "thota2009", "table1", "V",
                {"V": np.array([0.5, 40.0, 180.0])}, [sp], "boundary", "done")
    assert repr(sp) == "<Ht1 (H) at V=40.1235, Fz=150 kN>"
    assert repr(br) == ("<Branch equilibrium in V: 3 points, V 0.5 to 180; Ht1; "
                        "stop: boundary>")
    html = br._repr_html_()
    assert html.startswith("<table>") and "Ht1" in html and "150 kN" in html
    assert "2.0e-10" in sp._repr_html_()
    assert sp.as_dict()["status"] == "located"
    assert sp.as_dict()["precision_arclength"] == 2e-10
