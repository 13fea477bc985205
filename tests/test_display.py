"""Results show as one line in a terminal and as a table in a notebook."""

from __future__ import annotations

import numpy as np

from shimmylab.analyses.bifurcation_set import BifurcationSet
from shimmylab.analyses.simulation import simulate
from shimmylab.analyses.stability import LinearHopf
from shimmylab.analyses.stress import shimmy_stress


def test_a_trajectory_and_a_hopf_point_show_their_operating_point(thota, gear) -> None:
    tr = simulate(40.0, 150e3, model=thota, gear=gear, t_end=0.2)
    assert repr(tr) == ("<Trajectory of thota2009: V 40 m/s, Fz 150 kN, "
                        "t 0 to 0.2 s (201 samples), status success>")
    assert "<caption>Trajectory of thota2009</caption>" in tr._repr_html_()
    hopf = LinearHopf(V=5.0, Fz=150e3, omega=2 * np.pi * 10.0, mode="torsional", crossing=1)
    assert repr(hopf) == ("<Hopf point (torsional): V 5 m/s, Fz 150 kN, f 10 Hz, "
                          "becomes unstable>")


def test_a_stress_report_shows_its_stresses_and_exports_its_history(thota, gear) -> None:
    report = shimmy_stress(40.0, 150e3, model=thota, gear=gear)
    line = repr(report)
    assert line.startswith("<Stress at ") and "motion torsional shimmy" in line
    assert f"von Mises max {report.von_mises_max_Pa / 1e6:.4g} MPa" in line
    ds = report.to_dataset()
    assert ds["von_mises_Pa"].max() == report.von_mises_max_Pa
    assert "<table>" in report._repr_html_()


def test_a_bifurcation_set_counts_its_curves() -> None:
    empty = BifurcationSet(("V", "Fz"), {"V": (0.5, 200.0), "Fz": (10e3, 700e3)}, [])
    assert repr(empty) == ("<Bifurcation set in (V, Fz): curves none, points none, "
                           "V 0.5 to 200, Fz 10000 to 700000>")
