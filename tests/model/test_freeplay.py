"""The 5-state gear with torsional freeplay: ψ_fp = 0 is the 2009 model to the last bit; with
ψ_fp > 0 the edges of the dead band are switching surfaces that the integrator crosses
accurately and that the collocation meshes hold on mesh points, and a periodic orbit found by
continuation is one a long simulation keeps."""

from __future__ import annotations

import numpy as np
import pytest

from shimmylab.analyses.one_param import equilibrium_branch, orbit_branch
from shimmylab.analyses.simulation import simulate
from shimmylab.analyses.stability import linear_hopf_points
from shimmylab.model import get_model
from shimmylab.model.params import preset

FZ = 150e3


@pytest.fixture(scope="module")
def smooth():
    return get_model("thota2009"), preset("thota2009")


@pytest.fixture(scope="module")
def freeplay():
    return get_model("thota2009_freeplay"), preset("thota2009_freeplay")


def _states(k: int, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.normal(size=(k, 5)) * [0.05, 2.0, 0.01, 2.0, 0.02]


# ------------------------------------------------------------------ ψ_fp = 0 is thota2009
def test_preset_and_parameters(freeplay) -> None:
    model, gear = freeplay
    assert model.parameters[-1] == "psi_fp"
    assert gear.psi_fp == pytest.approx(np.radians(0.5), rel=1e-15)
    assert model.laws["restoring"] == "freeplay" and model.variant == ()


def test_zero_freeplay_is_thota2009_bitwise(smooth, freeplay) -> None:
    (m0, g0), (m1, g1) = smooth, freeplay
    c0, c1 = m0.compiled(), m1.compiled()
    x = _states(300)
    rng = np.random.default_rng(2)
    V, Fz = rng.uniform(0.5, 180.0, 300), rng.uniform(1e3, 1e6, 300)
    p0 = m0.param_vector(g0, V, Fz)
    p1 = m1.param_vector(g1.replace(psi_fp=0.0), V, Fz)
    x[:10, 0] = 0.0  # on the (collapsed) edges of the band
    for f in ("rhs", "jac", "d2", "d3", "jac_xp"):
        a, b = getattr(c0, f)(x, p0), getattr(c1, f)(x, p1)
        if f == "jac_xp":
            b = b[..., [m1.param_index(n) for n in m0.parameters]]
        assert np.array_equal(a, b), f
    shared = [m1.param_index(n) for n in m0.parameters]
    assert np.array_equal(c0.jac_p(x, p0), c1.jac_p(x, p1)[..., shared])
    o0, o1 = c0.outputs(x, p0), c1.outputs(x, p1)
    assert o0.keys() == o1.keys()
    for k in o0:
        assert np.array_equal(o0[k], o1[k]), k
    # the compiled kernels too: the same simulation, sample for sample
    a = simulate(60.0, FZ, gear=g0, model=m0, t_end=2.0)
    b = simulate(60.0, FZ, gear=g1.replace(psi_fp=0.0), model=m1, t_end=2.0)
    assert np.array_equal(a.x, b.x)


@pytest.mark.parametrize("Fz", [150e3, 300e3, 500e3])
def test_zero_freeplay_hopf_points(smooth, freeplay, Fz: float) -> None:
    (m0, g0), (m1, g1) = smooth, freeplay
    ref = linear_hopf_points(m0, g0, Fz)
    got = linear_hopf_points(m1, g1.replace(psi_fp=0.0), Fz)
    assert len(ref) >= 2  # torsional at 150 kN; lateral ones too at 300 kN
    assert [(h.V, h.omega, h.mode, h.crossing) for h in got] == [
        (h.V, h.omega, h.mode, h.crossing) for h in ref]


def test_dead_band_changes_the_linear_stability(smooth, freeplay) -> None:
    """Straight rolling lies inside the band: no torsional stiffness, a free castor.  Its
    Jacobian is the 2009 model's without the kψ/Iz entry, and its Hopf points are where
    that matrix has a pair on the imaginary axis."""
    (m0, g0), (m1, g1) = smooth, freeplay
    band = linear_hopf_points(m1, g1, FZ)
    assert [h.mode for h in band] == ["torsional", "torsional"]
    # measured (reported): 1.0666 and 101.19 m/s, against 5.61 and 93.40 m/s without play
    assert band[0].V == pytest.approx(1.0666, abs=1e-3)
    assert band[1].V == pytest.approx(101.19, abs=1e-2)
    x0 = np.zeros(5)
    for h in band:
        J = m0.compiled().jac(x0, m0.param_vector(g0, h.V, FZ))
        J[1, 0] += g0.k_psi / g0.Iz  # ψ̈ = −(kψ ψ + ...)/Iz: take the stiffness out
        # (to the rounding of adding kψ/Iz = 3800 1/s²)
        np.testing.assert_allclose(m1.compiled().jac(x0, m1.param_vector(g1, h.V, FZ)), J,
                                   rtol=0, atol=4e-16 * g0.k_psi / g0.Iz)
        lam = np.linalg.eigvals(J)
        k = np.argmin(np.abs(lam - 1j * h.omega))
        assert abs(lam[k].real) < 1e-9 * abs(lam[k])
        assert lam[k].imag == pytest.approx(h.omega, rel=1e-9)


# ------------------------------------------------------------------ switching functions
def test_switching_functions(freeplay) -> None:
    model, gear = freeplay
    c = model.compiled()
    assert not c.smooth
    x = _states(50)
    p = model.param_vector(gear, 50.0, FZ)
    g = c.switching(x, p)
    assert g.shape == (50, 3)
    psi, fp = x[:, 0], gear.psi_fp
    alpha = np.arctan(x[:, 4] / gear.L)
    # in some order: the tyre's kink αm − |α| and the edges of the band ψ ∓ ψ_fp
    expected = [gear.alpha_m - np.abs(alpha), psi - fp, psi + fp]
    order = [int(np.argmin([np.abs(g[:, k] - e).max() for k in range(3)])) for e in expected]
    assert sorted(order) == [0, 1, 2]
    np.testing.assert_allclose(g[:, order[0]], expected[0], rtol=1e-14)
    np.testing.assert_array_equal(g[:, order[1]], expected[1])
    np.testing.assert_array_equal(g[:, order[2]], expected[2])


def _reference(model, p: np.ndarray, x0: np.ndarray, t_eval: np.ndarray) -> np.ndarray:
    """scipy's DOP853 restarted at every crossing of a switching surface (located as a
    terminal event), so no step holds a kink."""
    from scipy.integrate import solve_ivp

    c = model.compiled()
    r = c.switching(x0, p).size

    def events():
        out = []
        for k in range(r):
            def ev(t, x, k=k):
                return c.switching(x, p)[k]
            ev.terminal = True
            out.append(ev)
        return out

    t, x, crossings = t_eval[0], x0, 0
    ys = np.empty((t_eval.size, x0.size))
    ys[0] = x0
    while t < t_eval[-1]:
        sol = solve_ivp(lambda _t, y: c.rhs(y, p), (t, t_eval[-1]), x, method="DOP853",
                        rtol=1e-13, atol=1e-15, events=events(), dense_output=True)
        t_end = sol.t[-1]
        inside = (t_eval > t) & (t_eval <= t_end)
        ys[inside] = sol.sol(t_eval[inside]).T
        if sol.status == 1:
            crossings += 1
            # an Euler step of 1e-12 s just past the surface, so that the event does not
            # fire again at once (its error, ~1e-24 |x''|, is far below the tolerance)
            x = sol.y[:, -1] + 1e-12 * c.rhs(sol.y[:, -1], p)
            t = t_end + 1e-12
        else:
            t = t_end
    return ys, crossings


def test_dop853_across_the_dead_band_against_solve_ivp_with_events(freeplay) -> None:
    """From ψ = 2 ψ_fp at rest, at 50 m/s: the strut swings through the band several times.
    The compiled DOP853 (rtol 1e-11) steps over the kinks; scipy's, restarted at each
    located crossing, never steps over one.  They agree to 1e-8 of the amplitude (measured
    4e-10 over 18 crossings)."""
    model, gear = freeplay
    p = model.param_vector(gear, 50.0, FZ)
    x0 = np.array([2 * gear.psi_fp, 0.0, 0.0, 0.0, 0.0])
    traj = simulate(50.0, FZ, gear=gear, model=model, x0=x0, t_end=0.5, dt_out=1e-3,
                    rtol=1e-11, atol=1e-14)
    ref, crossings = _reference(model, p, x0, traj.t)
    assert crossings >= 8  # the band's edges are crossed many times
    scale = np.abs(ref).max(axis=0)
    err = np.abs(traj.x - ref).max(axis=0) / scale
    assert err.max() < 1e-8, err


# ------------------------------------------------------------------ periodic orbits
@pytest.fixture(scope="module")
def small_orbits(freeplay):
    """The orbit branch born at the upper Hopf point of straight rolling (in the band,
    101.19 m/s at 150 kN), followed down to 100 m/s: past the speed where the orbit grazes
    the edges of the band (100.876 m/s, by the grazing curve)."""
    model, gear = freeplay
    eq = equilibrium_branch(model, gear, "V", 98.0, 110.0, Fz=FZ)
    (h,) = eq.of_kind("H")
    return orbit_branch(model, gear, h, "V", lower=100.0, upper=110.0, Fz=FZ, ntst=40)


def test_orbit_branch_grows_out_of_the_band(small_orbits, freeplay) -> None:
    model, gear = freeplay
    ob = small_orbits
    assert ob.stop == "boundary" and ob["V"][-1] == pytest.approx(100.0, abs=1e-3)
    assert ob["stable"][1:].all()
    amp = np.radians(ob["max_psi_deg"])
    assert amp[0] < 0.01 * gear.psi_fp and amp[-1] > 1.2 * gear.psi_fp


def _last_orbit(small_orbits, freeplay):
    """A collocation problem on a uniform mesh (band crossings not held) at the last orbit
    of ``small_orbits``, and that orbit as its unknown vector."""
    from shimmylab.numerics.periodic.collocation import PeriodicProblem

    model, gear = freeplay
    c = model.compiled()
    ob = small_orbits
    i = len(ob) - 1
    p = model.param_vector(gear, float(ob["V"][i]), FZ)
    prob = PeriodicProblem(c.rhs, c.jac, c.jac_p, p, model.param_index("V"), 5, ntst=40,
                           switching=c.switching)
    T = float(ob["period_s"][i])
    return prob, prob.from_orbit(ob["profile_tau"][i] * T, ob["profile_x"][i], T,
                                 float(ob["V"][i]))


def test_collocation_mesh_holds_the_band_crossings(small_orbits, freeplay) -> None:
    gear = freeplay[1]
    prob, u = _last_orbit(small_orbits, freeplay)
    for _ in range(3):
        u = prob.solve_fixed_parameter(prob.adapt_mesh(u)[0])
    cross = prob.crossings(u)
    assert cross.size == 4  # each edge of the band, in and out
    assert prob.drift(u) < 1e-6
    psi = prob.evaluate(u, cross)[:, 0]
    np.testing.assert_allclose(np.abs(psi), gear.psi_fp, rtol=1e-9)


def test_orbit_against_long_simulation(small_orbits, freeplay) -> None:
    """Started on the continued orbit, 20 s (≈ 90 periods; the slowest multiplier 0.992
    lets an error of the orbit decay by half) of simulation keep its amplitude and its
    period (measured: to 6e-8 and 2e-8; the issue asks for 1 % and 0.1 %)."""
    model, gear = freeplay
    ob = small_orbits
    i = len(ob) - 1
    x0 = ob["profile_x"][i][0]
    T = float(ob["period_s"][i])
    tr = simulate(float(ob["V"][i]), FZ, gear=gear, model=model, x0=x0, t_end=20.0,
                  dt_out=2e-4, rtol=1e-10)
    late = tr.t > 20.0 - 10 * T
    amp_sim = np.abs(tr.x[late]).max(axis=0)
    amp_orbit = ob["max_abs"][i]
    np.testing.assert_allclose(amp_sim, amp_orbit, rtol=1e-5)
    y = tr.x[:, 0]
    up = np.nonzero((y[:-1] < 0) & (y[1:] >= 0) & late[1:])[0]
    tc = tr.t[up] - y[up] * (tr.t[up + 1] - tr.t[up]) / (y[up + 1] - y[up])
    assert np.diff(tc).mean() == pytest.approx(T, rel=1e-6)


@pytest.mark.parametrize("tyre", ["stretched_string", "linear"])
def test_small_orbits_scale_with_the_freeplay(freeplay, tyre: str) -> None:
    """With a linear tyre the gear is piecewise linear up to its geometric sines and
    cosines, and the dead band's moment kψ (ψ − clip(ψ, ±ψ_fp)) is homogeneous of degree 1
    in (ψ, ψ_fp): orbits scale with ψ_fp.  At 1.3 m/s (150 kN) the stretched-string tyre is
    nearly linear over these slip angles too: max ψ / ψ_fp is the same (1.129) for
    ψ_fp = 0.25° and 1° to 2e-4 (simulated; the orbit is reached from ψ = 2 ψ_fp)."""
    from shimmylab.model.params import Gear

    model, gear = freeplay
    if tyre != "stretched_string":
        model = get_model("thota2009_freeplay", tyre=tyre)
        gear = Gear(name="t1", model="thota2009_freeplay", laws={"tyre": tyre},
                    **{k: v for k, v in gear.as_dict().items() if k in model.param_specs})
    ratios = []
    for fp in np.radians([0.25, 1.0]):
        tr = simulate(1.3, FZ, gear=gear.replace(psi_fp=fp), model=model,
                      x0={"psi": 2 * fp}, t_end=30.0, dt_out=1e-3, rtol=1e-9)
        ratios.append(np.abs(tr.x[tr.t > 25.0, 0]).max() / fp)
    assert ratios[0] == pytest.approx(1.129, abs=1e-3)
    assert ratios[1] == pytest.approx(ratios[0], rel=2e-4)


def test_the_freeplay_law_in_thota2009_is_the_freeplay_model(freeplay) -> None:
    model, gear = freeplay
    variant = get_model("thota2009", restoring="freeplay")
    assert variant.parameters == model.parameters
    x = _states(100)
    p = model.param_vector(gear, 80.0, FZ)
    for f in ("rhs", "jac", "switching"):
        assert np.array_equal(getattr(variant.compiled(), f)(x, p),
                              getattr(model.compiled(), f)(x, p)), f


def test_polish_that_fails_returns_the_orbit_it_was_given(small_orbits, freeplay,
                                                          monkeypatch) -> None:
    """If the correction on the adapted mesh fails, the orbit comes back unchanged, on the
    problem's own mesh (not re-expressed on the abandoned one)."""
    from shimmylab.numerics.continuation import core

    prob, u = _last_orbit(small_orbits, freeplay)
    u = prob.solve_fixed_parameter(u)
    assert prob.drift(u) > 1e-9  # the crossings are off the (uniform) mesh points

    def fail(*args, **kwargs):
        raise core.NewtonFailure("forced")

    monkeypatch.setattr(core, "correct", fail)
    fit, back = prob.polished(u, np.ones_like(u))
    assert fit is prob and back is u


# ------------------------------------------------------------------ grazing curves
def _peak_psi_by_collocation(model, gear, branch, i: int, V: float, Fz: float) -> float:
    """max |ψ| of the collocation orbit at (V, Fz), corrected from the orbit ``i`` of
    ``branch`` on meshes that hold its band crossings."""
    from shimmylab.numerics.periodic.collocation import PeriodicProblem

    c = model.compiled()
    p = model.param_vector(gear, V, Fz)
    prob = PeriodicProblem(c.rhs, c.jac, c.jac_p, p, model.param_index("V"), 5, ntst=60,
                           switching=c.switching)
    T = float(branch["period_s"][i])
    u = prob.from_orbit(branch["profile_tau"][i] * T, branch["profile_x"][i], T, V)
    for _ in range(3):
        u = prob.solve_fixed_parameter(prob.adapt_mesh(u)[0])
    peak = float(np.abs(prob.evaluate(u, np.linspace(0.0, 1.0, 40001))[:, 0]).max())
    return peak


def test_grazing_curve_against_the_collocation_orbits(small_orbits, freeplay) -> None:
    """The curve of orbits that touch the band's edge (shooting on the flow, two
    tangency conditions) passes 150 kN at a speed where the collocation orbits, solved
    independently, reach ψ_fp (their amplitude just inside the band extrapolated there,
    measured: to 5e-9), between the two orbits of the branch that bracket ψ_fp."""
    from shimmylab.analyses.two_param import cycle_curve

    model, gear = freeplay
    ob = small_orbits
    amp = np.radians(ob["max_psi_deg"])
    i = int(np.argmin(np.abs(amp - gear.psi_fp)))
    curve = cycle_curve(model, gear, ob, i, condition="grazing",
                        bounds={"V": (90.0, 110.0), "Fz": (140e3, 160e3)})
    assert curve.kind == "grazing" and curve.attrs["switch"] in (1, 2)
    np.testing.assert_allclose(np.radians(curve["max_psi_deg"]), gear.psi_fp, rtol=1e-8)
    k = int(np.argmin(np.abs(curve["Fz"] - FZ)))
    V, Fz = float(curve["V"][k]), float(curve["Fz"][k])
    assert abs(Fz - FZ) < 2e3
    # the collocation orbits just inside the band (V above the grazing speed), where their
    # squared amplitude is a smooth function of V, extrapolated to the grazing speed by
    # the parabola through three of them
    dV = 0.01
    peaks = [_peak_psi_by_collocation(model, gear, ob, i, V + k * dV, Fz) for k in (1, 2, 3)]
    assert max(peaks) < gear.psi_fp
    extrapolated = np.sqrt(3 * peaks[0] ** 2 - 3 * peaks[1] ** 2 + peaks[2] ** 2)
    assert extrapolated / gear.psi_fp == pytest.approx(1.0, abs=1e-7)
    below = np.nonzero(amp < gear.psi_fp)[0][-1]  # the last orbit inside the band
    V_at = float(np.interp(FZ, curve["Fz"][np.argsort(curve["Fz"])],
                           curve["V"][np.argsort(curve["Fz"])]))
    assert ob["V"][below + 1] < V_at < ob["V"][below]


def test_the_freeplay_dh_point_gives_a_grazing_curve(freeplay) -> None:
    """Near DH1 (1.066 m/s, 148 kN) the subcritical orbit branch turns where its orbit
    grazes the band's edge, with no Floquet multiplier 1: no fold of cycles but a grazing,
    so the curve from DH1 is the grazing curve, and it passes through the turning point of
    the collocation branch (measured: 3e-7 m/s and 0.01 kN from it)."""
    from shimmylab.analyses import two_param

    model, gear = freeplay
    window = {"V": (0.5, 5.0), "Fz": (100e3, 300e3)}
    (curve,) = [c for c in two_param.hopf_curves(model, gear, ("V", "Fz"), bounds=window)
                if c.of_kind("DH")]
    dh = curve.of_kind("DH")[0]
    seed = two_param.hopf_seed(curve, dh.index, 20.0)
    branch = two_param.local_orbit_branch(model, gear, curve, seed,
                                          two_param.curve_window(("V", "Fz"), window),
                                          stop_at_fold=True)
    (turn,) = branch.of_kind("SL")
    graze = two_param.fold_curve_from_dh(model, gear, curve, dh.label, bounds=window)
    assert graze.kind == "grazing" and graze.attrs["from"] == dh.label
    assert np.all(np.abs(np.radians(graze["max_psi_deg"]) / gear.psi_fp - 1.0) < 1e-8)
    assert two_param.curve_distance(graze, turn.values) < 1e-3


@pytest.mark.slow  # about a minute: the whole branch, through the band's grazing speeds
def test_the_branch_from_the_lower_hopf_point_ends_at_the_upper(freeplay) -> None:
    """ψ_fp = 0.5° at 150 kN: one family of orbits joins the two Hopf points of straight
    rolling (1.0666 and 101.189 m/s), with its hysteresis loop (SL at 1.987 and 1.557 m/s,
    torus points at 1.892 and 1.558 m/s) and no branch point.  Near 99.5 m/s, where the
    small orbits leave the band, a step once landed on the trivial solution x ≡ const and
    the branch ended there as if at a Hopf point."""
    model, gear = freeplay
    eq = equilibrium_branch(model, gear, "V", 0.5, 150.0, Fz=FZ)
    low, high = eq.of_kind("H")
    ob = orbit_branch(model, gear, low, "V", lower=0.5, upper=150.0, Fz=FZ)
    assert ob["V"][-1] == pytest.approx(high.values["V"], abs=1e-6)
    assert np.radians(ob["max_psi_deg"][-1]) < 1e-3 * gear.psi_fp
    kinds = [s.kind for s in ob.special_points]
    assert "BP" not in kinds
    folds = sorted(s.values["V"] for s in ob.of_kind("SL") if s.values["V"] > 1.1)
    assert folds == pytest.approx([1.557, 1.987], abs=2e-3)
    assert sorted(s.values["V"] for s in ob.of_kind("TR")) == pytest.approx([1.558, 1.892],
                                                                           abs=2e-3)
