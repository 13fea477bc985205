"""Component laws (tyre, restoring, damper) against direct evaluations of their formulas and
against each other where they must agree (tangency at α = 0, C1 continuity at ψ̇ = 0)."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from shimmylab.analyses.stability import linear_hopf_points
from shimmylab.errors import InputError
from shimmylab.model import get_model
from shimmylab.model.components import LAWS, MAGIC_FORMULA_TABLE_1, law
from shimmylab.model.params import Gear, preset
from shimmylab.model.thota2009 import TABLE_1

FZ = 150e3


def _gear(laws: dict[str, str], **extra: float) -> Gear:
    """Table 1 with the laws swapped: the parameters the laws share keep their values."""
    model = get_model("thota2009", **laws)
    values = {**TABLE_1, **extra}
    return Gear(name="t1", laws=laws, **{k: v for k, v in values.items()
                                         if k in model.param_specs})


def _state(model, **values: float) -> np.ndarray:
    x = np.zeros(model.n_states)
    for k, v in values.items():
        x[model.index(k)] = v
    return x


# ------------------------------------------------------------------------- registry
def test_registry_defaults_are_the_2009_laws() -> None:
    assert [next(iter(LAWS[k])) for k in ("tyre", "restoring", "damper")] == [
        "stretched_string", "linear", "linear"]
    for kind, laws in LAWS.items():
        for name, cls in laws.items():
            assert cls.kind == kind and cls.name == name and cls.description


@pytest.mark.parametrize(("kind", "name", "where"), [
    ("tyre", "brush", "tyre.model = 'brush'"), ("gearbox", "x", "law = 'gearbox'")])
def test_unknown_law_one_line(kind: str, name: str, where: str) -> None:
    with pytest.raises(InputError) as err:
        law(kind, name)
    assert "\n" not in str(err.value) and str(err.value).startswith(where)


def test_model_refuses_unknown_law_and_component() -> None:
    with pytest.raises(InputError, match="tyre.model = 'brush'.*stretched_string"):
        get_model("thota2009", tyre="brush")
    with pytest.raises(InputError, match="no gearbox component"):
        get_model("thota2009", gearbox="linear")


def test_variant_parameters() -> None:
    assert "alpha_m" not in get_model("thota2009", tyre="linear").parameters
    mf = get_model("thota2009", tyre="magic_formula")
    assert {"L", "c_lambda", "mf_B", "mf_Em"} <= set(mf.parameters)
    assert not {"k_alpha", "k_lambda", "alpha_m"} & set(mf.parameters)
    assert get_model("thota2009", damper="quadratic").parameters[-1] == "c2_psi"


# ------------------------------------------------------------------------- linear tyre
def test_linear_tyre_is_smooth_and_tangent() -> None:
    lin = get_model("thota2009", tyre="linear")
    assert lin.compiled().smooth
    assert not get_model("thota2009").compiled().smooth
    # symbolic tangency at α = 0 of the force and the moment
    a, fz = sp.symbols("alpha Fz", real=True)
    p = {n: sp.Symbol(n, positive=True) for n in ("k_lambda", "k_alpha", "alpha_m", "L")}
    ss, ln = law("tyre", "stretched_string"), law("tyre", "linear")
    for f in ("lateral_force", "aligning_moment"):
        e_ss, e_ln = getattr(ss, f)(a, fz, p), getattr(ln, f)(a, fz, p)
        assert e_ss.subs(a, 0) == 0 and e_ln.subs(a, 0) == 0
        d_ss = sp.diff(e_ss, a).subs(a, 0)
        d_ln = sp.diff(e_ln, a).subs(a, 0)
        assert sp.simplify(sp.piecewise_fold(d_ss) - d_ln) == 0


@pytest.mark.parametrize("Fz", [150e3, 500e3])
def test_linear_tyre_has_the_hopf_points_of_the_stretched_string(Fz: float) -> None:
    ref = linear_hopf_points(get_model("thota2009"), preset("thota2009"), Fz)
    lin = linear_hopf_points(get_model("thota2009", tyre="linear"), _gear({"tyre": "linear"}),
                             Fz)
    assert len(ref) == len(lin) == 2
    for a, b in zip(ref, lin, strict=True):
        assert b.mode == a.mode
        assert b.V == pytest.approx(a.V, rel=1e-9)
        assert b.omega == pytest.approx(a.omega, rel=1e-9)


def test_linear_tyre_forces_are_the_tangents() -> None:
    model = get_model("thota2009", tyre="linear")
    gear = _gear({"tyre": "linear"})
    p = model.param_vector(gear, 50.0, FZ)
    alpha = np.radians([-8.0, -1.0, 0.5, 3.0, 12.0])
    x = np.zeros((alpha.size, 5))
    x[:, model.index("lam")] = TABLE_1["L"] * np.tan(alpha)
    out = model.compiled().outputs(x, p)
    np.testing.assert_allclose(out["alpha"], alpha, rtol=1e-14)
    np.testing.assert_allclose(out["F_K_lambda"], 7 * TABLE_1["k_lambda"] * alpha * FZ,
                               rtol=1e-13)
    np.testing.assert_allclose(out["M_K_alpha"], TABLE_1["k_alpha"] * alpha * FZ, rtol=1e-13)


# ------------------------------------------------------------------------- magic formula
def _pacejka(x: np.ndarray, B: float, C: float, D: float, E: float) -> np.ndarray:
    """Pacejka (2012), eq. (4.49): y = D sin(C arctan(B x − E (B x − arctan B x)))."""
    return D * np.sin(C * np.arctan(B * x - E * (B * x - np.arctan(B * x))))


MF = {"mf_B": 8.0, "mf_C": 1.4, "mf_mu": 0.9, "mf_E": -0.5,
      "mf_Bm": 12.0, "mf_Cm": 2.3, "mf_t": 0.03, "mf_Em": 0.4}


def test_magic_formula_values_against_numpy() -> None:
    model = get_model("thota2009", tyre="magic_formula")
    gear = _gear({"tyre": "magic_formula"}, **MF)
    p = model.param_vector(gear, 50.0, FZ)
    alpha = np.radians([-15.0, -4.0, -0.3, 0.0, 1.0, 6.0, 20.0])
    x = np.zeros((alpha.size, 5))
    x[:, model.index("lam")] = TABLE_1["L"] * np.tan(alpha)
    out = model.compiled().outputs(x, p)
    F = _pacejka(alpha, MF["mf_B"], MF["mf_C"], MF["mf_mu"] * FZ, MF["mf_E"])
    M = _pacejka(alpha, MF["mf_Bm"], MF["mf_Cm"], MF["mf_t"] * FZ, MF["mf_Em"])
    np.testing.assert_allclose(out["F_K_lambda"], F, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(out["M_K_alpha"], M, rtol=1e-12, atol=1e-9)
    assert model.compiled().smooth


def test_magic_formula_slope_at_zero() -> None:
    a, fz = sp.symbols("alpha Fz", real=True)
    p = {n: sp.Symbol(n, real=True) for n in MF}
    mf = law("tyre", "magic_formula")
    slope_f = sp.diff(mf.lateral_force(a, fz, p), a).subs(a, 0)
    slope_m = sp.diff(mf.aligning_moment(a, fz, p), a).subs(a, 0)
    assert sp.simplify(slope_f - p["mf_B"] * p["mf_C"] * p["mf_mu"] * fz) == 0
    assert sp.simplify(slope_m - p["mf_Bm"] * p["mf_Cm"] * p["mf_t"] * fz) == 0
    # and numerically through the compiled Jacobian: ∂α̇... via the λ column of ψ̈
    model = get_model("thota2009", tyre="magic_formula")
    gear = _gear({"tyre": "magic_formula"}, **MF)
    p_vec = model.param_vector(gear, 50.0, FZ)
    h = 1e-6
    x = np.zeros((2, 5))
    x[:, model.index("lam")] = TABLE_1["L"] * np.tan([-h, h])
    F = model.compiled().outputs(x, p_vec)["F_K_lambda"]
    assert (F[1] - F[0]) / (2 * h) == pytest.approx(
        MF["mf_B"] * MF["mf_C"] * MF["mf_mu"] * FZ, rel=1e-9)


def _table_1_curves(alpha: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The stretched-string curves per unit Fz (Thota et al. 2009, eqs. 8-9)."""
    a7 = np.arctan(7 * np.tan(alpha))
    F = TABLE_1["k_lambda"] * a7 * np.cos(0.95 * a7)
    am = TABLE_1["alpha_m"]
    M = np.where(np.abs(alpha) <= am, TABLE_1["k_alpha"] * am / np.pi
                 * np.sin(alpha * np.pi / am), 0.0)
    return F, M


def test_magic_formula_fit_to_table_1() -> None:
    """The documented fit is a least-squares optimum over |α| ≤ 10° (within the parameter
    ranges, the slopes at α = 0 held at the paper's) with the stated residuals: RMS 1.2e-6
    of the peak for the force, 3.1 % for the moment (its shape factor at the bound 3)."""
    from scipy.optimize import least_squares

    from shimmylab.model.params import PARAM_SPECS

    alpha = np.linspace(0.0, np.radians(10.0), 401)  # both curves are odd in α
    F, M = _table_1_curves(alpha)
    fit = MAGIC_FORMULA_TABLE_1
    for keys, y, slope, rms_max in (
            (("mf_B", "mf_C", "mf_mu", "mf_E"), F, 7 * TABLE_1["k_lambda"], 1.2e-6),
            (("mf_Bm", "mf_Cm", "mf_t", "mf_Em"), M, TABLE_1["k_alpha"], 0.0311)):
        q0 = np.array([fit[k] for k in keys])
        assert q0[0] * q0[1] * q0[2] == pytest.approx(slope, rel=1e-15)
        res = _pacejka(alpha, *q0) - y
        assert np.sqrt(np.mean(res ** 2)) / np.abs(y).max() < rms_max

        def residual(q: np.ndarray, y: np.ndarray = y, slope: float = slope) -> np.ndarray:
            return _pacejka(alpha, slope / (q[0] * q[1]), *q) - y

        lb = [PARAM_SPECS[k].lower for k in keys[1:]]
        ub = [PARAM_SPECS[k].upper for k in keys[1:]]
        again = least_squares(residual, q0[1:], bounds=(lb, ub), xtol=1e-15, ftol=1e-15,
                              gtol=1e-15)
        np.testing.assert_allclose(again.x, q0[1:], rtol=2e-6)  # the optimum, to its digits


@pytest.mark.parametrize("Fz", [150e3, 500e3])
def test_magic_formula_fit_keeps_the_hopf_points(Fz: float) -> None:
    ref = linear_hopf_points(get_model("thota2009"), preset("thota2009"), Fz)
    mf = linear_hopf_points(get_model("thota2009", tyre="magic_formula"),
                            _gear({"tyre": "magic_formula"}, **MAGIC_FORMULA_TABLE_1), Fz)
    assert [h.mode for h in mf] == [h.mode for h in ref]
    for a, b in zip(ref, mf, strict=True):
        assert b.V == pytest.approx(a.V, rel=1e-9)


# ------------------------------------------------------------------------- dampers
def test_quadratic_damper_moment_and_c1_continuity() -> None:
    model = get_model("thota2009", damper="quadratic")
    c2 = 50.0
    gear = _gear({"damper": "quadratic"}, c2_psi=c2)
    c = model.compiled()
    p = model.param_vector(gear, 50.0, FZ)
    rate = np.array([-3.0, -0.2, -1e-9, 0.0, 1e-9, 0.5, 4.0])
    psi = np.linspace(-0.01, 0.01, rate.size)
    x = np.zeros((rate.size, 5))
    x[:, 0], x[:, 1] = psi, rate
    out = c.outputs(x, p)["M_torsion"]
    np.testing.assert_allclose(out, TABLE_1["k_psi"] * psi + TABLE_1["c_psi"] * rate
                               + c2 * rate * np.abs(rate), rtol=1e-14, atol=1e-12)
    # C1 at ψ̇ = 0: the ψ̈ row's ψ̇ entry is continuous (it is −(cψ + cλ cosφ/V + 2 c₂|ψ̇|)/Iz)
    J = c.jac(x, p)[:, 1, 1]
    j0 = J[rate == 0.0][0]
    np.testing.assert_allclose(J[np.abs(rate) == 1e-9], j0, rtol=1e-9)
    ref = get_model("thota2009").compiled().jac(x[3], get_model("thota2009").param_vector(
        preset("thota2009"), 50.0, FZ))[1, 1]
    assert j0 == pytest.approx(ref, rel=1e-15)
    # the second derivative jumps: ±2 c₂/Iz on either side
    d2 = c.d2(x, p)[:, 1, 1, 1]
    np.testing.assert_allclose(d2[[0, -1]], [2 * c2 / TABLE_1["Iz"], -2 * c2 / TABLE_1["Iz"]],
                               rtol=1e-12)
    # its switching function is ψ̇ (next to the tyre's αm − |α|)
    g = c.switching(x, p)
    assert g.shape == (rate.size, 2)
    assert any(np.array_equal(g[:, k], rate) for k in range(2))


def test_linear_damper_and_quadratic_with_zero_c2_agree() -> None:
    lin, quad = get_model("thota2009"), get_model("thota2009", damper="quadratic")
    rng = np.random.default_rng(3)
    x = rng.normal(size=(50, 5)) * [0.05, 2.0, 0.01, 2.0, 0.02]
    p0 = lin.param_vector(preset("thota2009"), 60.0, FZ)
    p1 = quad.param_vector(_gear({"damper": "quadratic"}, c2_psi=0.0), 60.0, FZ)
    np.testing.assert_allclose(quad.compiled().rhs(x, p1), lin.compiled().rhs(x, p0),
                               rtol=1e-14, atol=1e-12)


# ------------------------------------------------------------------------- freeplay law
def test_freeplay_moment_values() -> None:
    model = get_model("thota2009_freeplay")
    gear = preset("thota2009_freeplay")
    fp, k = gear.psi_fp, gear.k_psi
    psi = np.array([-3 * fp, -fp, -0.5 * fp, 0.0, 0.999 * fp, fp, 1.5 * fp, 0.1])
    x = np.zeros((psi.size, 5))
    x[:, 0] = psi
    out = model.compiled().outputs(x, model.param_vector(gear, 50.0, FZ))["M_torsion"]
    expect = np.where(np.abs(psi) < fp, 0.0, k * (psi - np.sign(psi) * fp))
    np.testing.assert_allclose(out, expect, rtol=1e-14, atol=1e-9)
    # continuous at the edges of the band (the value there is 0 from both sides)
    assert out[1] == 0.0 and out[5] == 0.0
