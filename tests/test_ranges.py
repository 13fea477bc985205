"""Physical ranges of every input, rules between gear parameters, and work limits.

Each refusal is checked the way a user meets it: exit code 2, exactly one line on standard
error naming the parameter and the range or limit, and no computation started (the refusal
comes well within a second, and nothing is written).
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from shimmylab.cli import main
from shimmylab.errors import InputError
from shimmylab.model.params import (
    CONSISTENCY,
    OPERATING_SPECS,
    PARAM_SPECS,
    PRESETS,
    check_window,
    preset,
)


def refused(capsys, *args: str, limit_s: float = 1.0) -> str:
    """Run the CLI in process; assert a prompt one-line refusal and return that line."""
    start = time.perf_counter()
    code = main(list(args))
    elapsed = time.perf_counter() - start
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert code == 2, (code, out, err)
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert "Traceback" not in err and out == ""
    assert elapsed < limit_s, f"refused after {elapsed:.2f} s: {lines[0]}"
    return lines[0]


@pytest.fixture(scope="module", autouse=True)
def _loaded(thota, torsion):
    """Import the analyses and load the compiled models once, so that the timing measures
    the checks, not the first import of a library."""
    import importlib

    for name in ("xarray", "scipy.optimize", "scipy.sparse.linalg", "rich.progress",
                 "rich.table", "shimmylab.analyses.one_param", "shimmylab.analyses.stress",
                 "shimmylab.analyses.stress_map", "shimmylab.analyses.scenario",
                 "shimmylab.analyses.damper", "shimmylab.analyses.bifurcation_set",
                 "shimmylab.analyses.sensitivity", "shimmylab.io.gearfile"):
        importlib.import_module(name)
    thota.compiled()
    torsion.compiled()


# ------------------------------------------------------------------ gear parameters
def test_table_1_sits_well_inside_every_range():
    gear = preset("thota2009")
    for key, spec in gear.for_model().param_specs.items():
        value = getattr(gear, key)
        assert spec.lower <= value < spec.upper, key
        if spec.lower > 0:  # a factor of three from a positive lower bound at least
            assert value >= 3 * spec.lower, key
        assert value <= spec.upper / 3, key
        assert spec.reason, key


@pytest.mark.parametrize("key", list(PARAM_SPECS))
def test_every_gear_parameter_has_both_bounds(key):
    spec = PARAM_SPECS[key]
    assert math.isfinite(spec.lower) and math.isfinite(spec.upper) and spec.reason
    gear = next((g for g in PRESETS.values() if key in g.as_dict()), None)
    if gear is None:  # a law's parameter without a preset: checked on the spec itself
        for bad in (spec.lower - max(abs(spec.lower), 1.0), spec.upper * 2 + 1.0):
            with pytest.raises(InputError):
                spec.check(bad)
        return
    for bad in (spec.lower - max(abs(spec.lower), 1.0), spec.upper * 2 + 1.0):
        with pytest.raises(InputError) as info:
            gear.replace(**{key: bad})
        text = str(info.value)
        assert text.startswith(f"{key} = ") and "\n" not in text
        assert spec.format(spec.upper) in text and spec.reason in text


@pytest.mark.parametrize(("key", "value"), [
    ("Iz", 1e300), ("Iz", 1e-300), ("Ix", 1e300), ("k_psi", 5e-324), ("e", 1000.0),
    ("lg", 1.7e308), ("L", 1e-300), ("h", 10.0), ("R", 1e300), ("alpha_m", 1e-300),
])
def test_the_reported_impossible_gears_are_refused(key, value):
    with pytest.raises(InputError) as info:
        preset("thota2009").replace(**{key: value})
    assert info.value.parameter == key


BREAKS = {  # changes of Table 1 that break exactly one rule
    ("h", "R"): {"h": 1.0},
    ("L", "R"): {"L": 3.0},
    ("R", "lg"): {"lg": 0.3},
    ("e", "lg"): {"lg": 0.11, "R": 0.05, "h": 0.1, "L": 0.3, "e": 0.12},
}


@pytest.mark.parametrize("rule", CONSISTENCY, ids=lambda r: f"{r.first}-{r.second}")
def test_consistency_rules_name_both_parameters(rule):
    changes = BREAKS[(rule.first, rule.second)]
    gear = preset("thota2009")
    with pytest.raises(InputError) as info:
        gear.replace(**changes)
    text = str(info.value)
    assert info.value.parameter == rule.first and f"{rule.relation} = " in text
    assert rule.second in text and rule.reason in text and "\n" not in text
    # the boundary itself is allowed
    edge = {**changes, rule.first: rule.factor * changes.get(rule.second,
                                                             getattr(gear, rule.second))}
    assert getattr(gear.replace(**edge), rule.first) == edge[rule.first]


def test_consistency_rules_cover_the_brief():
    assert {(r.first, r.second) for r in CONSISTENCY} == set(BREAKS)


def test_contact_patch_against_wheel_radius_wording():
    with pytest.raises(InputError) as info:
        preset("thota2009").replace(h=1.0)
    assert str(info.value) == ("h = 1 m: must be <= 2 R = 0.724 m with R = 0.362 m (half the "
                               "contact patch, h/2, is a chord of the deflected wheel and "
                               "cannot exceed its radius)")


def test_gear_file_out_of_range_and_inconsistent(capsys, tmp_path):
    big = tmp_path / "big.toml"
    big.write_text('[gear]\nIz = 1e300\n')
    line = refused(capsys, "stability", "--V", "40", "--Fz", "150kN", "--gear", str(big))
    assert "[gear] Iz" in line and "1e5 kg m²" in line
    patch = tmp_path / "patch.toml"
    patch.write_text('[gear]\nh = "1 m"\n')
    line = refused(capsys, "stability", "--V", "40", "--Fz", "150kN", "--gear", str(patch))
    assert "[gear] h" in line and "R = 0.362 m" in line


# ------------------------------------------------------------------ operating point
@pytest.mark.parametrize(("args", "needle"), [
    (("simulate", "--V", "1e300", "--Fz", "150kN"), "1e4 m/s"),
    (("stability", "--V", "0.05", "--Fz", "150kN"), "proportional to 1/V"),
    (("stability", "--V", "40", "--Fz", "1e9"), "1e4 kN"),
    (("hopf", "--Fz", "150kN", "--V", "0.5:1e300"), "1e4 m/s"),
    (("damper", "--V", "1:1e300"), "1e4 m/s"),
    (("stress-map", "--Fz", "0kN:20MN:5"), "1e4 kN"),
])
def test_operating_ranges_on_every_command(capsys, args, needle):
    line = refused(capsys, *args)
    assert needle in line and ("V" in line or "Fz" in line)


def test_speed_and_force_ranges():
    V, Fz = OPERATING_SPECS["V"], OPERATING_SPECS["Fz"]
    assert (V.lower, V.upper, Fz.lower, Fz.upper) == (0.1, 1e4, 0.0, 1e7)
    # the windows the commands and tests use stay valid
    for window in ((0.5, 300.0), (1.0, 250.0), (0.5, 1e4), (5.0, 200.0)):
        assert check_window("V", window) == window
    assert check_window("Fz", (0.0, 1.2e6)) == (0.0, 1.2e6)


def test_zero_force_is_accepted_by_diagram_as_by_every_command(capsys):
    # the window is read and accepted; the run stops at the next option checked
    line = refused(capsys, "diagram", "--Fz", "0:250kN", "--workers", "0")
    assert "--workers" in line
    assert main(["stability", "--V", "40", "--Fz", "0", "--json"]) == 0
    capsys.readouterr()


# ------------------------------------------------------------------ structures
def _station_file(tmp_path, **values):
    entry = {"name": '"root"', "D": '"177.3 mm"', "t": '"15 mm"', "material": '"AISI 4340"'}
    entry.update(values)
    path = tmp_path / "station.toml"
    path.write_text("[[station]]\n" + "".join(f"{k} = {v}\n" for k, v in entry.items()))
    return path


@pytest.mark.parametrize(("values", "key", "needle"), [
    ({"D": "1e300"}, "D", "2000 mm"),
    ({"D": '"1 mm"'}, "D", "10 mm"),
    ({"t": '"0.1 mm"'}, "t", "0.5 mm"),
    ({"Kt": "50"}, "Kt", "[1, 10]"),
    ({"Kt": "1.5", "Kf": "1.8"}, "Kf", "Kt = 1.5"),
])
def test_station_ranges(tmp_path, values, key, needle):
    from shimmylab.io.gearfile import load_structure

    with pytest.raises(InputError) as info:
        load_structure(_station_file(tmp_path, **values))
    assert info.value.parameter.endswith(f"'root' {key}") and needle in str(info.value)


def test_station_range_on_the_command_line(capsys, tmp_path):
    line = refused(capsys, "stress", "--gear", str(_station_file(tmp_path, D="1e300")))
    assert "[[station]] 'root' D = 1e300 m" in line and "2000 mm" in line


@pytest.mark.parametrize(("key", "value", "needle"), [
    ("E", '"1e300 Pa"', "500 GPa"), ("sigma_y", '"1 MPa"', "50 MPa"),
    ("sigma_f", '"1e12 Pa"', "6000 MPa"), ("b", "-0.9", "[-0.3, -0.02]"),
])
def test_material_ranges(tmp_path, key, value, needle):
    from shimmylab.io.gearfile import load_structure

    table = {"E": '"205 GPa"', "sigma_y": '"1400 MPa"', "sigma_u": '"1600 MPa"',
             "sigma_f": '"2200 MPa"', "b": "-0.09", "source": '"test"'}
    table[key] = value
    path = _station_file(tmp_path, material='"mine"')
    path.write_text(path.read_text() + "[material.mine]\n"
                    + "".join(f"{k} = {v}\n" for k, v in table.items()))
    with pytest.raises(InputError) as info:
        load_structure(path)
    assert info.value.parameter.endswith(f"[material.mine] {key}")
    assert needle in str(info.value) and "\n" not in str(info.value)


LIMITS = ("--limit-axial", "400kN", "--limit-bending", "80kN*m", "--limit-torsion", "40kN*m")


@pytest.mark.parametrize(("option", "value", "needle"), [
    ("--limit-axial", "0", "N_axial"), ("--limit-bending", "-80kN*m", "M_x"),
    ("--limit-torsion", "1e300", "M_t"),
])
def test_limit_loads_must_be_positive_magnitudes(capsys, option, value, needle):
    args = list(LIMITS)
    args[args.index(option) + 1] = value
    command = "stress-map" if needle == "M_x" else "stress"
    line = refused(capsys, command, *args)
    assert f"limit load {needle}" in line and "(0, " in line


@pytest.mark.parametrize(("command", "value"), [("stress-map", "0"), ("stress-map", "-1"),
                                              ("stress-map", "nan"), ("stress", "100")])
def test_scatter_factor(capsys, tmp_path, command, value):
    out = tmp_path / "map.nc"
    extra = ("--out", str(out)) if command == "stress-map" else ()
    line = refused(capsys, command, "--scatter", value, *extra)
    assert "scatter" in line and "[1, 20]" in line
    assert not out.exists()


def test_gamma_is_checked_whatever_the_method(capsys):
    from shimmylab.structures.fatigue import check_mean_stress

    for method in ("swt", "walker", "goodman"):
        with pytest.raises(InputError, match=r"gamma = nan: a Walker exponent in \(0, 1\]"):
            check_mean_stress(method, float("nan"))
    line = refused(capsys, "stress", "--method", "goodman", "--gamma", "nan")
    assert "gamma = nan" in line and "(0, 1]" in line
    assert "gamma" in refused(capsys, "stress", "--method", "walker", "--gamma", "1.5")
    # a valid gamma without effect: one warning line, before the computation starts
    assert main(["stress", "--gamma", "0.5", "--scatter", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0] == "warning: gamma = 0.5 has no effect with method 'swt' (only 'walker' " \
                     "uses it)"
    assert err[1].startswith("error: --scatter")


def test_torque_link_arm(capsys):
    line = refused(capsys, "stress", "--r-link", "5 m")
    assert "r_link_m" in line and "2 m" in line


# ------------------------------------------------------------------ work limits
@pytest.mark.parametrize("args", [
    ("stability-map", "--V", "1:250:999999999"),
    ("stability-map", "--Fz", "1kN:2kN:12345678901234567890"),
    ("stress-map", "--V", "1:250:999999999"),
    ("sensitivity", "--Fz", "150kN", "--V", "1:2:99999999999999999999"),
])
def test_range_counts(capsys, args):
    line = refused(capsys, *args)
    assert "at most 1000000 points: work limit" in line


@pytest.mark.parametrize(("args", "limit"), [
    (("stability-map", "--V", "1:250:2000", "--Fz", "1kN:2kN:1000"), "1000000 points"),
    (("stress-map", "--V", "1:250:300", "--Fz", "1kN:2kN:300"), "40000 points"),
])
def test_grid_totals(capsys, args, limit):
    line = refused(capsys, *args)
    assert f"at most {limit}" in line and "work limit" in line and "V × Fz" in line


@pytest.mark.parametrize(("args", "needle"), [
    (("--t-end", "1e300"), "(0, 3600] s"),
    (("--t-end", "3000"), "at most 2000000 samples"),
    (("--dt-out", "1e-300"), "[1e-06 s, 20 s]"),
    (("--x0", "psi=1e10"), "|psi| must be <= 1.571 rad"),
    (("--x0", "lam=2"), "|lam| must be <= 0.5 m"),
])
def test_simulation_time_samples_and_initial_state(capsys, args, needle):
    line = refused(capsys, "simulate", "--V", "40", "--Fz", "150kN", *args)
    assert needle in line


def test_stiff_corner_is_refused_before_the_run(capsys, tmp_path):
    gear = tmp_path / "stiff.toml"
    gear.write_text("[gear]\nL = 0.02\n")
    line = refused(capsys, "simulate", "--V", "1e4", "--Fz", "1MN", "--t-end", "3600",
                   "--dt-out", "0.01", "--gear", str(gear))
    assert "integrator steps" in line and "work limit" in line


@pytest.mark.parametrize(("args", "needle"), [
    (("taxi", "--set", "duration=1e9"), "(0, 3600] s"),
    (("taxi", "--set", "duration=900"), "at most 500000 samples"),
    (("taxi", "--t-end", "1e300"), "(0, 3600] s"),
    (("takeoff", "--set", "accel=1e-3"), "[0.1, 50] m/s²"),
    (("landing", "--set", "t_taxi=1e6"), "(0, 3600] s"),
    (("taxi", "--set", "V=1e5"), "1e4 m/s"),
    (("taxi", "--x0", "psi=1e10"), "|psi|"),
    (("taxi", "--kick", "t=1s,torsion_impulse=1e9"), "|psi_dot| must be <= 1000 rad/s"),
])
def test_scenario_settings(capsys, args, needle):
    line = refused(capsys, "scenario", *args, "--no-regions")
    assert needle in line


@pytest.mark.parametrize(("args", "needle"), [
    (("continue", "--ntst", "12345678901234567890"), "at most 1000 mesh intervals"),
    (("continue", "--ntst", "1"), "ntst = 1: an integer in [2, 1000]"),
    (("diagram", "--workers", "99999999999"), "at most 256 processes"),
])
def test_continuation_and_worker_counts(capsys, args, needle):
    line = refused(capsys, *args)
    assert needle in line


def test_library_limits_match_the_command_line():
    from shimmylab.analyses.one_param import orbit_branch
    from shimmylab.analyses.simulation import simulate
    from shimmylab.analyses.stability import stability_map
    from shimmylab.analyses.stress_map import stress_map

    with pytest.raises(InputError, match="1000000 points"):
        stability_map(None, preset("thota2009"), np.linspace(1, 2, 2000),  # type: ignore
                      np.linspace(1, 2, 1000))
    with pytest.raises(InputError, match="scatter"):
        stress_map(scatter=-1.0)
    with pytest.raises(InputError, match="work limit"):
        simulate(40.0, 150e3, t_end=1e300)
    with pytest.raises(InputError, match="mesh intervals"):
        orbit_branch(ntst=10**20)


# ------------------------------------------------------------------ messages
def test_failed_integration_names_its_cause():
    from shimmylab.analyses.simulation import simulate, summarize

    # 500 steps pass the stiffness check (about 435 needed at the stability limit) but not
    # the accuracy the run needs: the integrator stops early, with 1 or 2 of 11 samples
    traj = simulate(40.0, 150e3, max_steps=500, dt_out=2.0)
    assert traj.status == "max_steps" and traj.t.size < 16
    with pytest.raises(InputError) as info:
        summarize(traj)
    text = str(info.value)
    assert text.startswith("simulation = V = 40 m/s") and "max_steps" in text
    assert "t_end = 0" not in text


def test_dimensionless_quantity_message(capsys):
    line = refused(capsys, "basin", "--amplitude", "1:x:3")
    assert "expected a pure number, e.g. '0.5'" in line and "quantity in ," not in line


def test_byte_order_mark_is_accepted(capsys, tmp_path):
    from shimmylab.analyses.scenario import read_table
    from shimmylab.io.gearfile import load_gear

    bom = "\ufeff"
    gear = tmp_path / "bom.toml"
    gear.write_text(bom + 'name = "bom"\n[gear]\nc_psi = 350\n', encoding="utf-8")
    assert load_gear(gear).c_psi == 350.0
    csv = tmp_path / "bom.csv"
    csv.write_text(bom + "t [s],V [m/s],Fz [kN]\n0,10,150\n2,12,150\n", encoding="utf-8")
    assert read_table(csv)[0].Fz.tolist() == [150e3, 150e3]
    toml = tmp_path / "bom_table.toml"
    toml.write_text(bom + "[scenario]\nt = [0, 2]\nV = [10, 12]\nFz = [1e5, 1e5]\n",
                    encoding="utf-8")
    assert read_table(toml)[0].V.tolist() == [10.0, 12.0]
