"""One-parameter continuation of the Thota model against the paper (Figs. 2 and 4)."""

from __future__ import annotations

import numpy as np
import pytest

from shimmylab.analyses.one_param import equilibrium_branch
from shimmylab.analyses.stability import linear_hopf_points
from shimmylab.errors import InputError


@pytest.fixture(scope="module")
def eq150():
    return equilibrium_branch(start=0.5, stop=180.0, Fz=150e3)


@pytest.fixture(scope="module")
def eq500():
    return equilibrium_branch(start=0.5, stop=180.0, Fz=500e3)


def test_hopf_points_at_150kN_are_supercritical_torsional(eq150, thota, gear):
    hopf = eq150.of_kind("H")
    assert [h.label for h in hopf] == ["Ht1", "Ht2"]
    assert hopf[0].values["V"] == pytest.approx(5.61, abs=0.05)
    assert hopf[1].values["V"] == pytest.approx(93.3, abs=0.5)
    assert all(h.data["criticality"] == "supercritical" and h.data["l1"] < 0 for h in hopf)
    assert hopf[0].stability == "stable→unstable" and hopf[1].stability == "unstable→stable"
    # the continuation and the linear root finder are independent: they agree to 1e-8
    linear = linear_hopf_points(thota, gear, 150e3)
    for h, ref in zip(hopf, linear, strict=True):
        assert h.values["V"] == pytest.approx(ref.V, abs=1e-8)
        assert h.frequency_Hz == pytest.approx(ref.frequency_Hz, rel=1e-8)
    assert eq150.stop == "boundary" and eq150["V"][-1] == pytest.approx(180.0)


def test_hopf_points_at_500kN_are_subcritical(eq500):
    """Paper: subcritical Ht at V ≈ 4.1 m/s; straight rolling already unstable (lateral)."""
    hopf = eq500.of_kind("H")
    assert hopf[0].values["V"] == pytest.approx(4.1, abs=0.3)
    assert all(h.data["criticality"] == "subcritical" for h in hopf)
    assert not eq500["stable"].any()
    assert all(h.stability == "" for h in hopf)


def test_continuation_in_another_parameter(thota, gear):
    """In Fz at V = 40 m/s: the lower boundary of the Ht isola (≈ 65 kN at 40 m/s)."""
    b = equilibrium_branch(parameter="Fz", start=10e3, stop=700e3, V=40.0)
    hopf = b.of_kind("H")
    assert hopf and hopf[0].data["mode"] == "torsional"
    p = thota.param_vector(gear, 40.0, hopf[0].values["Fz"])
    from shimmylab.analyses.stability import mode_eigenvalue

    assert abs(mode_eigenvalue(thota, p, "torsional").real) < 1e-8
    # continuation in the rake angle
    b = equilibrium_branch(parameter="phi", start=0.0, stop=0.3, V=40.0, Fz=150e3)
    assert b["phi"][0] == 0.0 and b["phi"][-1] == pytest.approx(0.3)


@pytest.mark.parametrize(("kwargs", "name"), [
    ({"parameter": "k_oleo"}, "param"),
    ({"start": 0.0}, "V"),
    ({"start": 5.0, "stop": 5.0}, "V"),
    ({"parameter": "Fz", "start": -1.0, "stop": 1e5}, "Fz"),
])
def test_bad_input(kwargs, name):
    with pytest.raises(InputError) as err:
        equilibrium_branch(**kwargs)
    assert str(err.value).startswith(name)


def test_branch_roundtrip(tmp_path, eq150):
    from shimmylab.results import Branch

    path = eq150.to_netcdf(tmp_path / "eq.nc")
    back = Branch.load(path)
    assert back.parameter == "V" and len(back) == len(eq150)
    np.testing.assert_array_equal(back["eigenvalues"], eq150["eigenvalues"])
    assert [s.label for s in back.special_points] == ["Ht1", "Ht2"]
    assert back.special("Ht2").data["l1"] == pytest.approx(eq150.special("Ht2").data["l1"])


def test_duplicate_orbit_branches_are_recognised_between_their_points():
    """A branch sampled at other speeds than a known one is still recognised as the same
    (period and size interpolated along the known branch); another family is not."""
    from shimmylab.analyses.one_param import duplicate
    from shimmylab.results import Branch

    def branch(v, period, size):
        cols = {"V": np.asarray(v, float), "period_s": np.asarray(period, float),
                "max_abs": np.asarray(size, float)[:, None] * np.ones((1, 5)),
                "Fz": np.full(len(v), 690e3)}
        return Branch("periodic", "thota2009", "thota2009", "V", cols, [], "boundary", "", {})

    v = np.linspace(5.0, 100.0, 20)
    known = branch(v, 0.08 + 1e-4 * v, 0.1 + 1e-3 * v)
    w = np.linspace(7.3, 93.1, 13)
    assert duplicate(branch(w, 0.08 + 1e-4 * w, 0.1 + 1e-3 * w), [known])
    assert not duplicate(branch(w, 0.062 + 1e-4 * w, 0.1 + 1e-3 * w), [known])  # other period
    assert not duplicate(branch(w, 0.08 + 1e-4 * w, 0.3 + 1e-3 * w), [known])  # other size


def _points(mus, events=()):
    from shimmylab.numerics.continuation.core import Point

    return [Point(np.zeros(1), np.zeros(1), 0.1, 1,
                  {"mu": mu, **({"event": "fold"} if k in events else {})})
            for k, mu in enumerate(mus)]


def test_a_located_fold_must_turn_the_branch_back():
    """A fold of cycles is kept only where the parameter reverses about it.  Next to a Hopf
    point dμ/ds ~ 0 may change sign by round-off while μ grows monotonically (the orbit
    branch of the guide's user model from its Hopf point near DH2 was labelled SL there,
    which started the fold-of-cycles curve on the Hopf point itself); a fold located a
    little off the extremum (as on the freeplay gear's branch) is still a fold."""
    from shimmylab.analyses.one_param import turns_back

    # V of the first points of that branch (m/s - 173.9), the located event third
    spurious = _points([8.9157194e-3, 8.9157206e-3, 8.9157287e-3, 8.9157287e-3,
                        8.9157677e-3, 8.9158732e-3, 8.9161210e-3], events=(3,))
    assert not turns_back(spurious, 3)
    # the freeplay branch from Ht1: μ falls by 3e-7 m/s, turns, and the fold is located
    # one step after the turn
    shifted = _points([1.06659221, 1.0665919101, 1.0665918538, 1.0665918537,
                       1.0665935178, 1.0665935177, 1.0665935227, 1.066593529], events=(5,))
    assert turns_back(shifted, 5)
    plain = _points([1.0, 1.5, 1.8, 1.9, 1.8, 1.5], events=(3,))
    assert turns_back(plain, 3)
