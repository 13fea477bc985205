"""The special points of the Ht isola and of Hl (from their Hopf points at 500 and 300 kN,
window V 0.5–200 m/s, Fz 10–700 kN, as benchmarks/like_for_like.py) at the values the
numpy route of the Hopf-curve system gave, to 1e-9 relative."""

from __future__ import annotations

import numpy as np
import pytest

from shimmylab.analyses.one_param import equilibrium_branch
from shimmylab.analyses.two_param import hopf_curve

WINDOW = {"V": (0.5, 200.0), "Fz": (10e3, 700e3)}

EXPECTED = {
    "torsional": (500e3, 129, [
        ("Fzmax1", 6.581086132847899, 546501.8072881277),
        ("DH1", 162.00143013065525, 398544.7049598522),
        ("Vmax1", 169.49182631079447, 352410.8842044505),
        ("HH1", 154.95015054715955, 274967.5942523642),
        ("Fzmin1", 20.66458785990084, 59956.014788708206),
        ("HH2", 3.869120212779051, 299482.43022782874),
        ("Vmin1", 3.6942686406958756, 386496.53207322146),
        ("DH2", 3.9569489688387183, 478693.7047797297),
    ]),
    "lateral": (300e3, 85, [
        ("Fzmax1", 2.854443677757745, 302579.85983206396),
        ("HH1", 3.8691202127847606, 299482.4302278191),
        ("Fzmin1", 35.96853267421981, 219528.87922494553),
        ("HH2", 154.95015054755453, 274967.59425352607),
    ]),
}


@pytest.mark.parametrize("mode", sorted(EXPECTED))
def test_special_points_of_ht_and_hl_in_the_benchmark_window(thota, gear, mode):
    fz, size, points = EXPECTED[mode]
    eq = equilibrium_branch(thota, gear, "V", 0.5, 200.0, Fz=fz)
    seed = next(h for h in eq.of_kind("H") if h.data.get("mode") == mode)
    curve = hopf_curve(thota, gear, seed, ("V", "Fz"), bounds=WINDOW)
    assert curve.attrs["mode"] == mode and len(curve) == size
    got = [(sp.label, sp.values["V"], sp.values["Fz"]) for sp in curve.special_points]
    assert [g[0] for g in got] == [e[0] for e in points]
    for (_, v, f), (_, v0, f0) in zip(got, points, strict=True):
        assert v == pytest.approx(v0, rel=1e-9) and f == pytest.approx(f0, rel=1e-9)
    for sp in curve.special_points:
        if sp.kind == "DH":  # l1 changes sign there: zero to rounding
            assert abs(sp.data["l1"]) < 1e-12 * np.max(np.abs(curve["l1"]))
