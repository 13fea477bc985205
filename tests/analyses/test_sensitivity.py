"""Sensitivities dV_c/dp of the Hopf boundaries: implicit differentiation of the extended
Hopf system against finite differences, the eigenvalue root finder, first-order eigenvalue
perturbation and physics; and the ``shimmylab sensitivity`` command."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from shimmylab.analyses import sensitivity as sens
from shimmylab.analyses.sensitivity import hopf_sensitivity, solve_hopf_point
from shimmylab.analyses.stability import linear_hopf_points
from shimmylab.cli import main

H = 1e-4  # relative step of the central differences
REL_TOL = 1e-4  # on dV_c/dp where |elasticity| >= TINY
TINY = 1e-6  # below this |elasticity| the criterion is absolute:
ABS_TOL = 1e-8  # |elasticity_FD - elasticity| <= ABS_TOL


@pytest.fixture(scope="module")
def at150(thota, gear):
    return hopf_sensitivity(thota, gear, 150e3)


@pytest.fixture(scope="module")
def at250(thota, gear):
    # 250 kN: lateral Hopf points at about 0.71, 12.1 and 103.8 m/s besides the torsional ones
    return hopf_sensitivity(thota, gear, 250e3)


def _fd(model, gear, Fz, b, name, value):
    """Central difference of V_c in parameter ``name`` (relative step H), by Newton."""
    vs = []
    for sign in (1.0, -1.0):
        pv = value * (1.0 + sign * H)
        if name == "Fz":
            sol = solve_hopf_point(model, gear, pv, b.V, b.omega)
        else:
            sol = solve_hopf_point(model, gear, Fz, b.V, b.omega, **{name: pv})
        assert sol.converged
        vs.append(sol.V)
    return (vs[0] - vs[1]) / (2.0 * H * value)


def test_boundaries_at_150kN(at150):
    b = at150.boundaries
    assert [x.mode for x in b] == ["torsional", "torsional"]
    assert [x.crossing for x in b] == [1, -1]
    assert b[1].V == pytest.approx(93.3, abs=0.5)
    for x in b:
        assert x.residual < 1e-12 and not x.notes
        assert np.sign(x.growth_slope) == x.crossing


@pytest.mark.parametrize("which", ["at150", "at250"])
def test_derivatives_match_central_differences(request, thota, gear, which):
    result = request.getfixturevalue(which)
    assert any(b.mode == "lateral" for b in result.boundaries) == (which == "at250")
    worst = 0.0
    for b in result.boundaries:
        for s in b.parameters:
            fd = _fd(thota, gear, result.Fz, b, s.name, s.value)
            if abs(s.elasticity) >= TINY:
                rel = abs(fd - s.dV_dp) / abs(s.dV_dp)
                worst = max(worst, rel)
                assert rel < REL_TOL, (b.V, s.name, fd, s.dV_dp)
            else:
                assert abs(fd * s.value / b.V - s.elasticity) <= ABS_TOL, (b.V, s.name)
    assert worst < REL_TOL  # measured: about 3e-7


@pytest.mark.parametrize(("which", "index", "name"), [("at150", 1, "c_psi"),
                                                      ("at250", 2, "k_delta")])
def test_against_eigenvalue_root_finder(request, thota, gear, which, index, name):
    """Independent route: Brent's method on Re λ(V) at perturbed parameters."""
    result = request.getfixturevalue(which)
    b = result.boundaries[index]
    s = b[name]
    h = 1e-3
    vs = []
    for sign in (1.0, -1.0):
        g = gear.replace(**{name: s.value * (1 + sign * h)})
        pts = linear_hopf_points(thota, g, result.Fz, b.V - 2.0, b.V + 2.0)
        (pt,) = [p for p in pts if p.mode == b.mode]
        vs.append(pt.V)
    fd = (vs[0] - vs[1]) / (2 * h * s.value)
    assert fd == pytest.approx(s.dV_dp, rel=1e-3)


def test_against_eigenvalue_perturbation(thota, gear, at250):
    """dV_c/dp = −Re(wᵀ J_p q)/Re(wᵀ J_V q) with left and right eigenvectors of J(0)."""
    c = thota.compiled()
    x = np.zeros(thota.n_states)
    for b in at250.boundaries:
        p = thota.param_vector(gear, b.V, b.Fz)
        w, right = np.linalg.eig(c.jac(x, p))
        wl, left = np.linalg.eig(c.jac(x, p).T)
        q = right[:, np.argmin(np.abs(w - 1j * b.omega))]
        lv = left[:, np.argmin(np.abs(wl - 1j * b.omega))]
        fxp = c.jac_xp(x, p)

        def dlam(k, q=q, lv=lv, fxp=fxp):
            return complex(lv @ fxp[:, :, k] @ q / (lv @ q))

        slope = dlam(thota.param_index("V")).real
        assert slope == pytest.approx(b.growth_slope, rel=1e-8)
        for s in b.parameters:
            expected = -dlam(thota.param_index(s.name)).real / slope
            assert s.dV_dp == pytest.approx(expected, rel=1e-7, abs=1e-12 * abs(b.V / s.value))


def test_more_strut_damping_shrinks_the_torsional_interval(at150):
    low, high = at150.boundaries
    assert low["c_psi"].dV_dp > 0 > high["c_psi"].dV_dp  # onset later, recovery earlier
    assert high["c_psi"].elasticity == pytest.approx(-1.12, abs=0.01)


def test_zero_derivatives_and_ranks(at150, at250):
    for b in at150.boundaries + at250.boundaries:
        assert b["alpha_m"].dV_dp == 0.0 and b["alpha_m"].elasticity == 0.0
        ranked = [s for s in b.ranked() if s.rank is not None]
        assert [s.rank for s in ranked] == list(range(1, 17))
        mags = [abs(s.elasticity) for s in ranked]
        assert mags == sorted(mags, reverse=True)
        assert b["Fz"].rank is None and b.ranked()[-1].name == "Fz"
    top = at150.boundaries[1].ranked()[0]
    assert top.name == "L" and top.elasticity == pytest.approx(1.568, abs=1e-3)


def test_near_double_hopf_is_noted(at250):
    tors = [b for b in at250.boundaries if b.mode == "torsional"]
    assert any("double-Hopf" in n for b in tors for n in b.notes)
    assert all(np.isfinite(b["k_psi"].dV_dp) for b in tors)


def test_singular_system_gives_a_note_not_a_crash(thota, gear, monkeypatch):
    monkeypatch.setattr(sens, "SINGULAR_CONDITION", 1.0)
    result = hopf_sensitivity(thota, gear, 150e3, 50.0, 300.0)
    (b,) = result.boundaries
    assert any("singular" in n for n in b.notes)
    assert all(np.isnan(s.dV_dp) and s.rank is None for s in b.parameters)
    data = json.loads(json.dumps(result.as_dict()))
    assert data["boundaries"][0]["parameters"][0]["dV_dp_SI"] is None


def test_torsion_only_model(torsion, gear):
    result = hopf_sensitivity(torsion, gear, 150e3)
    assert result.boundaries
    b = result.boundaries[-1]
    names = {s.name for s in b.parameters}
    assert names == set(torsion.parameters) - {"V"}
    fd = _fd(torsion, gear, 150e3, b, "c_psi", b["c_psi"].value)
    assert fd == pytest.approx(b["c_psi"].dV_dp, rel=REL_TOL)


# --------------------------------------------------------------------------- CLI
def run(capsys, *args):
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_json_and_files(capsys, tmp_path):
    code, out, _ = run(capsys, "sensitivity", "--Fz", "150kN", "--V", "0.5:300", "--json",
                       "--out", str(tmp_path / "s.csv"), "--plot", str(tmp_path / "s.png"))
    assert code == 0
    data = json.loads(out)
    assert data["Fz_N"] == 150e3 and data["V_window_m_s"] == [0.5, 300.0]
    b = data["boundaries"][1]
    assert b["V_m_s"] == pytest.approx(93.4, abs=0.1) and b["mode"] == "torsional"
    assert set(b) >= {"V_m_s", "Fz_N", "frequency_Hz", "omega_rad_s", "mode", "crossing",
                      "growth_slope_1_s_per_m_s", "notes", "parameters"}
    first = b["parameters"][0]
    assert first["parameter"] == "L" and first["rank"] == 1
    assert set(first) == {"parameter", "symbol", "unit", "value_SI", "dV_dp_SI",
                          "dV_dp_unit", "elasticity", "rank"}
    c_psi = next(p for p in b["parameters"] if p["parameter"] == "c_psi")
    assert c_psi["unit"] == "N*m*s/rad" and c_psi["dV_dp_unit"] == "m/s per N m s/rad"
    with open(tmp_path / "s.csv", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 2 * 17 and rows[0]["parameter"] == "Iz"
    assert (tmp_path / "s.png").stat().st_size > 0


def test_cli_table_and_netcdf(capsys, tmp_path):
    import xarray as xr

    code, out, _ = run(capsys, "sensitivity", "--Fz", "150 kN", "--V", "50:300",
                       "--out", str(tmp_path / "s.nc"))
    assert code == 0
    assert "boundary 1" in out and "93.40" in out and "c_psi" in out and "stabilising" in out
    with xr.open_dataset(tmp_path / "s.nc") as ds:
        assert ds.sizes == {"boundary": 1, "parameter": 17}
        assert float(ds["elasticity"].sel(parameter="L")[0]) == pytest.approx(1.568, abs=1e-3)


@pytest.mark.parametrize(("args", "word"), [
    (["--Fz", "-5kN"], "Fz"),
    (["--Fz", "150kN", "--V", "0:300"], "V"),
    (["--Fz", "150kN", "--V", "300:10"], "V"),
    (["--Fz", "150kN", "--out", "s.txt"], "--out"),
    (["--Fz", "150 kg"], "Fz"),
])
def test_cli_bad_input(capsys, args, word):
    code, _, err = run(capsys, "sensitivity", *args)
    assert code == 2
    flag = word if word.startswith("--") else f"--{word}"  # printed as the option
    assert err.startswith(f"error: {flag}") and err.count("\n") == 1


def test_the_boundaries_of_the_isola_top_carry_the_name_of_their_curve(thota, gear, at150):
    """At 540 kN both boundaries lie on Ht (energy shares alone called the second lateral),
    and a window up to 1e4 m/s (the largest V allowed) finds the same boundaries at 150 kN."""
    top = hopf_sensitivity(thota, gear, 540e3)
    assert [(b.mode, b.crossing) for b in top.boundaries] == [("torsional", 1),
                                                               ("torsional", -1)]
    assert [b.V for b in top.boundaries] == pytest.approx([5.2309810, 9.6086703], abs=1e-6)
    wide = hopf_sensitivity(thota, gear, 150e3, 0.1, 1e4)
    assert [b.mode for b in wide.boundaries] == [b.mode for b in at150.boundaries]
    assert [b.V for b in wide.boundaries] == pytest.approx([b.V for b in at150.boundaries],
                                                           abs=1e-8)
