"""Stress-life fatigue: ASTM rainflow example, Basquin, mean-stress corrections, Miner, rates."""

from __future__ import annotations

import math
from collections import defaultdict

import numpy as np
import pytest

from shimmylab.errors import InputError
from shimmylab.structures.fatigue import (
    count_cycles,
    cycles_to_failure,
    damage,
    damage_rate,
    damage_rate_harmonic,
    damage_rate_periodic,
    equivalent_amplitude,
    time_to_failure_s,
)
from shimmylab.structures.materials import material
from shimmylab.structures.sections import (
    TubeSection,
    plane_angles,
    plane_normal_stress,
    stresses,
)

# A high-strength steel-like material (Pa); the numbers only need to be plausible.
SIGMA_F = 1.5e9
B = -0.09
SIGMA_U = 1.2e9


# -------------------------------------------------------------------------------- rainflow


def test_astm_e1049_rainflow_example():
    # ASTM E1049-85, Sect. 5.4.4, Fig. 6: history in "units", counted ranges and cycles.
    # The standard's table: range 3 -> 0.5, 4 -> 1.5, 6 -> 0.5, 8 -> 1.0, 9 -> 0.5, all
    # other ranges 0; 4 cycles in all from the 8 reversals.
    history = [-2, 1, -3, 5, -1, 3, -4, 4, -2]
    cycles = count_cycles(history)
    table: dict[float, float] = defaultdict(float)
    for amp, cnt in zip(cycles.amplitude, cycles.count, strict=True):
        table[2.0 * float(amp)] += float(cnt)
    assert dict(table) == {3.0: 0.5, 4.0: 1.5, 6.0: 0.5, 8.0: 1.0, 9.0: 0.5}
    assert cycles.count.sum() == 4.0
    # the only full cycle is -1 -> 3 (range 4, mean 1); half cycles are kept as 0.5
    full = cycles.count == 1.0
    assert full.sum() == 1
    assert cycles.amplitude[full][0] == 2.0 and cycles.mean[full][0] == 1.0
    assert set(cycles.count.tolist()) == {0.5, 1.0}
    np.testing.assert_array_equal(cycles.maximum, cycles.mean + cycles.amplitude)


def test_constant_history_has_no_cycles_and_no_damage():
    cycles = count_cycles(np.full(10, 2.0e8))
    assert cycles.count.size == 0
    assert damage(np.full(10, 2.0e8), SIGMA_F, B) == 0.0


def test_a_single_ramp_is_one_half_cycle():
    for history in ([-1.0e8, 3.0e8], [-1.0e8, 3.0e8, 3.0e8]):
        cycles = count_cycles(history)
        assert cycles.count.tolist() == [0.5]
        assert cycles.amplitude.tolist() == [2.0e8]
        assert cycles.mean.tolist() == [1.0e8]
        assert cycles.maximum.tolist() == [3.0e8]


# ------------------------------------------------------------------ Basquin and the corrections


@pytest.mark.parametrize("n", [10.0, 1.0e3, 2.5e5, 1.0e8])
def test_basquin_inverse_returns_the_life(n):
    sigma_ar = SIGMA_F * (2.0 * n) ** B
    assert cycles_to_failure(sigma_ar, SIGMA_F, B)[0] == pytest.approx(n, rel=1e-12)


def test_zero_equivalent_amplitude_is_infinite_life():
    assert cycles_to_failure([0.0, -1.0], SIGMA_F, B).tolist() == [math.inf, math.inf]


def test_swt_with_zero_mean_is_the_amplitude():
    sa = np.array([1.0e7, 3.0e8, 6.0e8])
    np.testing.assert_allclose(equivalent_amplitude(sa, 0.0), sa, rtol=1e-15)


def test_swt_value_and_compressive_cycle():
    # σ_a = 200 MPa, σ_m = 100 MPa: σ_max = 300 MPa, σ_ar = √(300 · 200) MPa = 244.949 MPa
    assert equivalent_amplitude(2.0e8, 1.0e8)[0] == pytest.approx(math.sqrt(6.0e16), rel=1e-14)
    # entirely compressive cycle (σ_max = -50 MPa): no damage
    assert equivalent_amplitude(1.0e8, -1.5e8)[0] == 0.0


def test_walker_with_half_is_swt_and_with_one_ignores_the_mean():
    sa = np.array([5.0e7, 2.0e8, 4.0e8])
    sm = np.array([-3.0e7, 1.0e8, 2.5e8])
    swt = equivalent_amplitude(sa, sm, "swt")
    np.testing.assert_allclose(equivalent_amplitude(sa, sm, "walker", gamma=0.5), swt, rtol=1e-14)
    np.testing.assert_allclose(equivalent_amplitude(sa, sm, "walker", gamma=1.0), sa, rtol=1e-14)
    # γ = 0.7 between the two for a tensile mean
    w = equivalent_amplitude(sa, sm, "walker", gamma=0.7)
    assert np.all((w[1:] > sa[1:]) & (w[1:] < swt[1:]))


def test_goodman_zero_mean_is_amplitude_tensile_mean_exceeds_it():
    assert equivalent_amplitude(3.0e8, 0.0, "goodman", sigma_u=SIGMA_U)[0] == 3.0e8
    # σ_m = σ_u / 4: σ_ar = σ_a / 0.75
    g = equivalent_amplitude(3.0e8, 0.3e9, "goodman", sigma_u=SIGMA_U)[0]
    assert g > 3.0e8
    assert g == pytest.approx(4.0e8, rel=1e-14)


# ------------------------------------------------------------------------------ Miner, rates


def test_rainflow_miner_of_a_sinusoid_equals_f_t_over_n():
    f, periods, per_period = 12.0, 400, 256
    sa, sm = 3.5e8, 1.5e8
    t_end = periods / f
    t = np.linspace(0.0, t_end, periods * per_period + 1)
    stress = sm + sa * np.sin(2.0 * np.pi * f * t)
    counted = damage(stress, SIGMA_F, B)
    sar = math.sqrt((sm + sa) * sa)
    n = 0.5 * (sar / SIGMA_F) ** (1.0 / B)
    assert counted == pytest.approx(f * t_end / n, rel=1e-2)
    # the periodic route without counting gives exactly f/N
    rate = damage_rate_harmonic(sa, sm, f, SIGMA_F, B)
    assert rate == pytest.approx(f / n, rel=1e-12)
    assert counted == pytest.approx(rate * t_end, rel=1e-2)
    assert damage_rate(stress, t_end, SIGMA_F, B) == pytest.approx(rate, rel=1e-2)


def _two_harmonic_period(per_period):
    tau = np.arange(per_period) / per_period  # one period, end point excluded
    return 1.0e8 + 3.0e8 * np.sin(2 * np.pi * tau) + 1.2e8 * np.sin(6 * np.pi * tau + 0.4)


def test_damage_is_linear_in_time_for_a_steady_periodic_history():
    f = 8.0
    period = _two_harmonic_period(300)
    k = int(np.argmax(period))
    start_at_max = np.roll(period, -k)

    def history(n_periods):  # whole periods, starting and ending at the maximum
        return np.append(np.tile(start_at_max, n_periods), start_at_max[0])

    d1 = damage(history(50), SIGMA_F, B)
    d2 = damage(history(100), SIGMA_F, B)
    assert d1 > 0.0
    assert d2 == pytest.approx(2.0 * d1, rel=1e-6)
    # and both agree with the rate of the closed period
    rate = damage_rate_periodic(period, f, SIGMA_F, B)
    assert d1 == pytest.approx(rate * 50 / f, rel=1e-6)


def test_periodic_rate_of_one_sinusoidal_period_is_f_over_n():
    f, sa, sm = 5.0, 2.5e8, -0.5e8
    tau = np.arange(1000) / 1000
    period = sm + sa * np.sin(2 * np.pi * tau)  # does not start at its maximum
    exact = damage_rate_harmonic(sa, sm, f, SIGMA_F, B)
    assert damage_rate_periodic(period, f, SIGMA_F, B) == pytest.approx(exact, rel=1e-4)
    # the closed count is one full cycle whether or not the end point is included
    with_end = np.append(period, period[0])
    assert damage_rate_periodic(with_end, f, SIGMA_F, B) == pytest.approx(exact, rel=1e-4)


def test_safe_life_with_scatter_three_is_a_third_of_the_mean_life():
    rate = 2.0e-7
    mean_life = time_to_failure_s(rate, scatter=1.0)
    assert mean_life == pytest.approx(5.0e6, rel=1e-15)
    assert time_to_failure_s(rate) == pytest.approx(mean_life / 3.0, rel=1e-15)
    assert time_to_failure_s(0.0) == math.inf


# ------------------------------------------------------------------------------- bad inputs


def _one_line(err):
    msg = str(err.value)
    assert "\n" not in msg
    return msg


@pytest.mark.parametrize(
    ("sigma_f", "b", "parameter", "words"),
    [
        (None, B, "sigma_f", "supply it in the gear file"),
        (0.0, B, "sigma_f", "σ'_f > 0 Pa"),
        (-1.0e9, B, "sigma_f", "σ'_f > 0 Pa"),
        (math.nan, B, "sigma_f", "σ'_f > 0 Pa"),
        (SIGMA_F, None, "b", "supply it in the gear file"),
        (SIGMA_F, 0.0, "b", "b < 0"),
        (SIGMA_F, 0.1, "b", "b < 0"),
        (SIGMA_F, math.nan, "b", "b < 0"),
    ],
)
def test_missing_or_invalid_material_constants(sigma_f, b, parameter, words):
    stress = [0.0, 2.0e8, -1.0e8, 1.0e8]
    with pytest.raises(InputError) as err:
        damage(stress, sigma_f, b)
    assert err.value.parameter == parameter
    msg = _one_line(err)
    assert msg.startswith(f"{parameter} = ") and words in msg


def test_none_sigma_f_message():
    with pytest.raises(InputError) as err:
        cycles_to_failure(1.0e8, None, B)  # type: ignore[arg-type]
    assert _one_line(err) == (
        "sigma_f = None: a fatigue strength coefficient σ'_f > 0 Pa "
        "(this material has none: supply it in the gear file)"
    )


def test_nan_in_the_stress_history():
    with pytest.raises(InputError) as err:
        damage([0.0, 1.0e8, math.nan, 2.0e8], SIGMA_F, B)
    assert err.value.parameter == "stress[2]"
    assert "finite" in _one_line(err)


@pytest.mark.parametrize("stress", [[1.0e8], [[0.0, 1.0], [2.0, 3.0]], "abc"])
def test_malformed_stress_history(stress):
    with pytest.raises(InputError) as err:
        count_cycles(stress)
    assert err.value.parameter == "stress"
    _one_line(err)


@pytest.mark.parametrize(
    ("kwargs", "parameter"),
    [
        ({"method": "gerber"}, "method"),
        ({"method": "walker"}, "gamma"),
        ({"method": "walker", "gamma": 0.0}, "gamma"),
        ({"method": "walker", "gamma": 1.5}, "gamma"),
        ({"method": "goodman"}, "sigma_u"),
        ({"method": "goodman", "sigma_u": -1.0}, "sigma_u"),
        ({"method": "goodman", "sigma_u": 1.0e8}, "mean"),  # σ_m = 1.5e8 ≥ σ_u
    ],
)
def test_bad_correction_settings(kwargs, parameter):
    with pytest.raises(InputError) as err:
        equivalent_amplitude(1.0e8, 1.5e8, **kwargs)
    assert err.value.parameter == parameter
    _one_line(err)


@pytest.mark.parametrize(
    ("call", "parameter"),
    [
        (lambda: damage_rate([0.0, 1.0e8, 0.0], 0.0, SIGMA_F, B), "duration_s"),
        (lambda: damage_rate_periodic([0.0, 1.0e8], -2.0, SIGMA_F, B), "f_Hz"),
        (lambda: damage_rate_harmonic(1.0e8, math.nan, 5.0, SIGMA_F, B), "mean"),
        (lambda: damage_rate_harmonic(-1.0e8, 0.0, 5.0, SIGMA_F, B), "amplitude"),
        (lambda: time_to_failure_s(-1.0), "rate"),
        (lambda: time_to_failure_s(math.nan), "rate"),
        (lambda: time_to_failure_s(1.0e-6, scatter=0.5), "scatter"),
    ],
)
def test_bad_rates_and_durations(call, parameter):
    with pytest.raises(InputError) as err:
        call()
    assert err.value.parameter == parameter
    _one_line(err)


# ---------------------------------------------------------------------------- critical plane


def _critical_plane_rates(result, f, method="swt", **kw):
    """f · Σ n/N of σ_n on every (fibre angle, plane), shape (n_angles, n_planes)."""
    sn = plane_normal_stress(result, plane_angles())
    return np.array([[damage_rate_periodic(sn[:, k, j], f, SIGMA_F, B, method, **kw)
                      for j in range(sn.shape[2])] for k in range(sn.shape[1])])


def _tube():
    return TubeSection("test", 0.1, 0.01, material("AISI 4340"))


def test_critical_plane_of_pure_alternating_torsion_is_45_degrees():
    # τ = τ_a sin ωt alone: σ_n = τ_a sin ωt sin 2β, largest amplitude τ_a on β = 45° (and
    # on 135°, −τ_a sin ωt) with mean 0, so the SWT rate is f/N(τ_a) by Basquin directly
    f, tau_a = 10.0, 2.0e8
    tube = _tube()
    m_t = tau_a * tube.J / (tube.D_m / 2)
    w = np.sin(2 * np.pi * np.arange(400) / 400)
    res = stresses(tube, 0.0, 0.0, m_t * w, kind="fatigue")
    assert np.max(np.abs(res.tau)) == pytest.approx(tau_a, rel=1e-12)
    rates = _critical_plane_rates(res, f)
    k, j = np.unravel_index(int(np.argmax(rates)), rates.shape)
    assert math.degrees(plane_angles()[j]) == pytest.approx(45.0)
    assert rates[k, 27] == pytest.approx(rates[k, j], rel=1e-12)  # 135°: the same
    exact = f / (0.5 * (tau_a / SIGMA_F) ** (1.0 / B))
    assert rates.max() == pytest.approx(exact, rel=1e-10)
    assert rates[:, 0].max() == 0.0  # the cross-section carries no normal stress


def test_critical_plane_of_torsion_on_compression_by_hand():
    # σ_0 = −N/A constant, τ = τ_a sin ωt: the plane β has amplitude τ_a |sin 2β| on the mean
    # σ_0 cos²β.  At 45° that is τ_a on σ_0/2; the SWT worst plane maximises
    # (σ_0 cos²β + τ_a |sin 2β|) τ_a |sin 2β| and lies beyond 45° (a smaller compressive
    # mean).  The counted rates equal f/N of those cycles on every plane.
    f, tau_a = 10.0, 2.0e8
    tube = _tube()
    N = 1.0e5
    sigma_0 = -N / tube.A
    m_t = tau_a * tube.J / (tube.D_m / 2)
    w = np.sin(2 * np.pi * np.arange(400) / 400)
    res = stresses(tube, N, 0.0, m_t * w, kind="fatigue")
    rates = _critical_plane_rates(res, f)
    beta = plane_angles()
    sa, sm = tau_a * np.abs(np.sin(2 * beta)), sigma_0 * np.cos(beta) ** 2
    by_hand = np.array([damage_rate_harmonic(a, m, f, SIGMA_F, B) for a, m in zip(sa, sm,
                                                                                strict=True)])
    np.testing.assert_allclose(rates[0], by_hand, rtol=1e-10, atol=1e-300)
    assert rates[0, 9] == pytest.approx(damage_rate_harmonic(tau_a, sigma_0 / 2, f, SIGMA_F, B),
                                        rel=1e-10)
    # β and 180° − β carry the same cycles here: on the 5° grid 45° and 135° are the worst
    assert rates[0, 27] == pytest.approx(rates[0, 9], rel=1e-12)
    assert rates[0].max() == pytest.approx(rates[0, 9], rel=1e-12)
    # on a 0.1° grid the counted optimum is the analytic one, just beyond 45°
    fine = np.radians(np.arange(400, 601) / 10)
    sn = plane_normal_stress(res, fine)[:, 0, :]
    counted = [damage_rate_periodic(sn[:, j], f, SIGMA_F, B) for j in range(fine.size)]
    swt = (sigma_0 * np.cos(fine) ** 2 + tau_a * np.sin(2 * fine)) * tau_a * np.sin(2 * fine)
    assert int(np.argmax(counted)) == int(np.argmax(swt))
    assert 45.0 < math.degrees(fine[int(np.argmax(swt))]) < 50.0
    assert np.allclose(rates, rates[:1])  # no bending: every fibre angle alike
    # walker and goodman act on the same amplitude and mean
    for method, kw in (("walker", {"gamma": 0.6}), ("goodman", {"sigma_u": SIGMA_U})):
        got = _critical_plane_rates(res, f, method, **kw)[0]
        exp = [damage_rate_harmonic(a, m, f, SIGMA_F, B, method, **kw)
               for a, m in zip(sa, sm, strict=True)]
        np.testing.assert_allclose(got, exp, rtol=1e-10, atol=1e-300)


@pytest.mark.parametrize(("method", "kw"), [("swt", {}), ("walker", {"gamma": 0.7}),
                                            ("goodman", {"sigma_u": SIGMA_U})])
def test_critical_plane_of_pure_axial_loading_is_the_uniaxial_result(method, kw):
    # no torsion: σ_n = σ cos²β, the cross-section β = 0 is σ itself and critical, and its
    # damage is that of counting σ directly (rainflow and the periodic route)
    tube = _tube()
    t = np.arange(2001) / 400
    axial = -3.0e5 * np.sin(2 * np.pi * t) - 1.0e5 * np.sin(6 * np.pi * t + 0.3)
    res = stresses(tube, axial, 2.0e3 * np.cos(2 * np.pi * t), 0.0, kind="fatigue")
    sn = plane_normal_stress(res)
    for k in (0, 4, 8):
        np.testing.assert_array_equal(sn[:, k, 0], res.sigma[:, k])
    damages = np.array([[damage(sn[:, k, j], SIGMA_F, B, method, **kw)
                         for j in range(sn.shape[2])] for k in range(sn.shape[1])])
    k, j = np.unravel_index(int(np.argmax(damages)), damages.shape)
    assert j == 0
    assert damages[k, 0] == damage(res.sigma[:, k], SIGMA_F, B, method, **kw)
    assert damages[k, 0] > 0.0
    one = slice(0, 400)
    assert damage_rate_periodic(sn[one, k, 0], 1.0, SIGMA_F, B, method, **kw) == \
        damage_rate_periodic(res.sigma[one, k], 1.0, SIGMA_F, B, method, **kw)


def test_counting_on_the_reversals_equals_the_package_on_the_full_history():
    # count_cycles hands rainflow only the turning points (vectorised); the cycles must be
    # those of rainflow.extract_cycles on the whole history, plateaus and ends included
    import rainflow

    rng = np.random.default_rng(7)
    for trial in range(400):
        n = int(rng.integers(2, 80))
        s = (rng.integers(-3, 4, size=n).astype(float) if trial % 2
             else rng.normal(size=n))
        full = np.append(s, s[-1]) if s.size == 2 else s
        ref = np.array([(r, m, c) for r, m, c, _i, _j in rainflow.extract_cycles(full)
                        if r > 0.0]).reshape(-1, 3)
        cycles = count_cycles(s)
        got = np.column_stack([2.0 * cycles.amplitude, cycles.mean, cycles.count])
        np.testing.assert_array_equal(got, ref)
