"""The plot functions leave the session alone and draw where they are told.

Every public plot function of :mod:`shimmylab.plot`, run in a session whose backend is not
Agg, leaves ``matplotlib.get_backend()`` and pyplot's figure list as they were (it builds a
``Figure`` of its own, never through pyplot), and with ``ax=`` draws into the given axes
and returns their figure.  The inputs are small: real results where they take well under a
second, synthetic ones of the same shape elsewhere.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from shimmylab.errors import InputError
from shimmylab.results import Branch, SpecialPoint

SRC = Path(__file__).resolve().parents[1] / "src" / "shimmylab"
BACKEND = "svg"  # a backend other than Agg that needs no display


def _curve(kind: str, V: np.ndarray, Fz: np.ndarray, **columns: np.ndarray) -> Branch:
    return Branch(kind, "thota2009", "thota2009", "V", {"V": V, "Fz": Fz, **columns}, [],
                  attrs={"params": ["V", "Fz"], "mode": "torsional"})


class Inputs:
    """The inputs of the plot calls, each made once per test session on first use."""

    def __init__(self, thota: Any, gear: Any) -> None:
        self.model, self.gear = thota, gear

    @cached_property
    def traj(self) -> Any:
        from shimmylab.analyses.simulation import simulate

        return simulate(40.0, 150e3, model=self.model, gear=self.gear, t_end=2.0,
                        x0={"psi": 0.01})

    @cached_property
    def stability(self) -> Any:
        from shimmylab.analyses.stability import stability_map

        return stability_map(self.model, self.gear, np.linspace(5.0, 120.0, 6),
                             np.linspace(50e3, 300e3, 5))

    @cached_property
    def branches(self) -> list[Branch]:
        from shimmylab.analyses.one_param import equilibrium_branch, orbit_branch

        eq = equilibrium_branch(self.model, self.gear, "V", 0.5, 180.0, Fz=150e3)
        orbit = orbit_branch(self.model, self.gear, eq.of_kind("H")[0], "V", lower=0.5,
                             upper=180.0, Fz=150e3, ntst=20)
        return [eq, orbit]

    @cached_property
    def curves(self) -> list[Branch]:
        s = np.linspace(0.0, np.pi, 30)
        hopf = _curve("hopf", 60.0 + 50.0 * np.cos(s), 200e3 + 150e3 * np.sin(s),
                      l1=np.linspace(-1.0, 1.0, s.size))
        torus = _curve("torus", np.linspace(20.0, 100.0, 10), np.full(10, 300e3))
        torus.attrs["ends_at"] = [{"label": "HH1", "V": 15.0, "Fz": 290e3}]
        sl = _curve("sl", np.linspace(30.0, 90.0, 10), np.full(10, 330e3))
        return [hopf, torus, sl]

    @cached_property
    def points(self) -> list[SpecialPoint]:
        return [SpecialPoint("HH", "HH1", 0, {"V": 15.0, "Fz": 290e3}),
                SpecialPoint("DH", "DH1", 0, {"V": 60.0, "Fz": 350e3})]

    @cached_property
    def rake(self) -> dict[str, dict[str, Any]]:
        phi = np.radians(np.linspace(0.0, 10.0, 6))
        return {name: {"phi_rad": phi, "V_m_s": v0 + 2.0 * np.degrees(phi),
                       "slope_m_s_per_deg": 2.0, "intercept_m_s": v0}
                for name, v0 in (("Hmin_t", 10.0), ("Hmax_t", 120.0))}

    def _grid(self) -> tuple[np.ndarray, np.ndarray]:
        return np.linspace(5.0, 200.0, 8), np.linspace(10e3, 700e3, 6)

    @cached_property
    def regions(self) -> Any:
        import xarray as xr

        V, Fz = self._grid()
        region = (np.arange(Fz.size)[:, None] + np.arange(V.size)[None, :]) % 4
        conflict = np.zeros(region.shape, bool)
        conflict[0, 0] = True
        return xr.Dataset({"region": (("Fz", "V"), region),
                           "conflict": (("Fz", "V"), conflict)}, coords={"V": V, "Fz": Fz})

    @cached_property
    def stress_map(self) -> Any:
        import xarray as xr

        V, Fz = self._grid()
        shape = (2, Fz.size, V.size)
        life = 10.0 ** np.linspace(-2.0, 12.0, np.prod(shape)).reshape(shape)
        motion = np.stack([np.full(shape[1:], 1), np.full(shape[1:], 2)])
        bistable = np.zeros(shape[1:])
        bistable[2:4, 3:5] = 1.0
        return xr.Dataset({"seconds_to_failure": (("family", "Fz", "V"), life),
                           "motion": (("family", "Fz", "V"), motion),
                           "bistable": (("Fz", "V"), bistable)},
                          coords={"family": ["torsional", "lateral"], "V": V, "Fz": Fz})

    @cached_property
    def stress(self) -> Any:
        t = np.linspace(0.0, 0.09, 50)
        s = np.sin(2 * np.pi * t / 0.09)
        return SimpleNamespace(history={"t_s": t, "sigma_Pa": 1e8 * s, "tau_Pa": 5e7 * s,
                                        "von_mises_Pa": 1.2e8 * np.abs(s)},
                               motion="torsional shimmy", V=40.0, Fz=150e3,
                               station="strut", critical_angle_rad=0.3)

    @cached_property
    def damper(self) -> Any:
        c = np.linspace(0.0, 6000.0, 13)
        V, Fz = np.linspace(5.0, 150.0, 5), np.linspace(30e3, 180e3, 4)
        scan = {"coefficient": c, "torsional": 1.0 - c / 1000.0, "lateral": c / 3000.0 - 1.0,
                "map_V": V, "map_Fz": Fz, "map_coefficient": np.float64(1000.0),
                "map_max_real": np.subtract.outer(Fz / 1e5, V / 50.0)}
        scan["all"] = np.maximum(scan["torsional"], scan["lateral"])
        point = SimpleNamespace(mode="torsional", V=20.0, Fz=180e3)
        return SimpleNamespace(scan=scan, intervals=[SimpleNamespace(lower=1000.0,
                                                                     upper=3000.0)],
                               c_min=1000.0, c_max=3000.0, min_point=point, max_point=None,
                               c_range=(0.0, 6000.0), V_range=(5.0, 150.0),
                               Fz_range=(30e3, 180e3))

    @cached_property
    def sensitivity(self) -> Any:
        from shimmylab.analyses.sensitivity import hopf_sensitivity

        return hopf_sensitivity(self.model, self.gear, 150e3)

    @cached_property
    def basin(self) -> Any:
        import xarray as xr

        amp, theta = np.array([1.0, 5.0, 10.0]), np.radians(np.arange(0.0, 360.0, 90.0))
        outcome = np.array([["none", "torsional", "lateral", "unsettled"]] * 3, dtype=object)
        code = np.array([[0, 1, 2, -1]] * 3)
        return xr.Dataset({"outcome": (("amplitude", "direction"), outcome),
                           "outcome_code": (("amplitude", "direction"), code)},
                          coords={"amplitude": amp, "direction": theta},
                          attrs={"options_SI": json.dumps({"states": ["psi", "delta"],
                                                           "scales": [0.01, 0.001]}),
                                 "fixed_SI": json.dumps({"V": 100.0, "Fz": 420e3})})

    @cached_property
    def scenario(self) -> Any:
        from shimmylab.analyses import scenario as sc

        return sc.run_scenario(sc.taxi(40.0, 150e3, 2.0), model=self.model, gear=self.gear,
                               x0={"psi": 0.01})

    @cached_property
    def spectrum(self) -> dict[str, Any]:
        from shimmylab.paper.figures import short_time_spectrum

        return short_time_spectrum(self.traj, 11.0, 16.0, window_s=0.5)


@dataclass(frozen=True)
class Case:
    """A plot call: the function (module, name), its inputs and the axes it draws into."""

    module: str
    name: str
    args: Any  # Inputs -> (args, kwargs)
    panels: int = 1  # the number of Axes it takes
    polar: bool = False

    def function(self) -> Any:
        import importlib

        return getattr(importlib.import_module(self.module), self.name)


P, SC, PA = "shimmylab.plot", "shimmylab.plot.scenario", "shimmylab.plot.paper"
CASES = [
    Case(P, "time_series", lambda i: ((i.traj,), {}), panels=3),
    Case(P, "stability_map", lambda i: ((i.stability,), {})),
    Case(P, "bifurcation_diagram", lambda i: ((i.branches,), {}), panels=2),
    Case(P, "two_parameter_diagram", lambda i: ((i.curves, i.points), {"title": "t"})),
    Case(P, "rake_study", lambda i: ((i.rake,), {})),
    Case(P, "region_map", lambda i: ((i.regions, i.curves), {"points": i.points})),
    Case(P, "stress_history", lambda i: ((i.stress,), {})),
    Case(P, "stress_map", lambda i: ((i.stress_map, i.curves, i.points), {}), panels=2),
    Case("shimmylab.plot.damper", "damper_study", lambda i: ((i.damper,), {}), panels=2),
    Case("shimmylab.plot.sensitivity", "tornado", lambda i: ((i.sensitivity,), {"top": 4}),
         panels=2),
    Case("shimmylab.plot.sweep", "basin_map", lambda i: ((i.basin,), {}), polar=True),
    Case(SC, "history", lambda i: ((i.scenario,), {}), panels=4),
    Case(SC, "path", lambda i: ((i.scenario, i.curves, i.points), {})),
    Case(SC, "path", lambda i: ((i.scenario,), {"regions": i.regions, "curves": i.curves})),
    Case(SC, "path", lambda i: ((i.scenario,), {})),
    Case(PA, "transient_spectrogram", lambda i: ((i.traj, i.spectrum), {"zoom_s": 0.5}),
         panels=4),
    Case(PA, "rake_lines", lambda i: ((i.rake,), {})),
]
IDS = [f"{c.name}-{k}" for k, c in enumerate(CASES)]


@pytest.fixture(scope="module")
def inputs(thota, gear):
    return Inputs(thota, gear)


@pytest.fixture
def other_backend(monkeypatch):
    """A session that uses another backend than Agg, with pyplot imported and no figure
    open; the backend may not be changed while the test runs."""
    import matplotlib
    import matplotlib.pyplot as plt

    before = matplotlib.get_backend()
    plt.close("all")
    matplotlib.use(BACKEND)

    def refuse(*args: Any, **kwargs: Any) -> None:
        raise AssertionError(f"the backend was changed: {args}")

    monkeypatch.setattr(matplotlib, "use", refuse)
    monkeypatch.setattr(plt, "switch_backend", refuse)
    yield plt
    monkeypatch.undo()
    plt.close("all")
    matplotlib.use(before)


def _call(case: Case, inputs: Inputs, **extra: Any) -> Any:
    args, kwargs = case.args(inputs)
    return case.function()(*args, **kwargs, **extra)


def test_the_cases_are_every_public_plot_function():
    import importlib
    import inspect

    listed = {(c.module, c.name) for c in CASES}
    for module in (P, SC, PA, "shimmylab.plot.damper", "shimmylab.plot.sensitivity",
                   "shimmylab.plot.sweep"):
        mod = importlib.import_module(module)
        for name, fn in vars(mod).items():
            if (inspect.isfunction(fn) and fn.__module__ == module and
                    not name.startswith("_") and
                    inspect.signature(fn).return_annotation == "Figure"):
                assert (module, name) in listed, f"{module}.{name} has no case"
                assert "ax" in inspect.signature(fn).parameters, f"{module}.{name}"


def test_no_module_of_the_library_chooses_a_backend():
    for path in SRC.rglob("*.py"):
        text = path.read_text(encoding="utf-8")
        assert "matplotlib.use(" not in text, path
        assert "switch_backend" not in text, path


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_plot_leaves_backend_and_pyplot_alone(case, inputs, other_backend):
    import matplotlib
    from matplotlib.figure import Figure

    fig = _call(case, inputs)
    assert type(fig) is Figure
    assert matplotlib.get_backend() == BACKEND
    assert other_backend.get_fignums() == []
    assert fig.axes and all(ax.has_data() for ax in fig.axes[:1])


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_plot_draws_into_the_given_axes(case, inputs, other_backend):
    from matplotlib.figure import Figure

    n = case.panels
    fig = Figure()
    kw = {"subplot_kw": {"projection": "polar"}} if case.polar else {}
    grid = fig.subplots(n, 1, squeeze=False, **kw)[:, 0]
    given = grid[0] if n == 1 else list(grid)
    before = [len(ax.get_children()) for ax in grid]
    out = _call(case, inputs, ax=given)
    assert out is fig
    assert all(len(ax.get_children()) > k for ax, k in zip(grid, before, strict=True))
    assert other_backend.get_fignums() == []


def test_axes_in_a_subfigure_and_from_pyplot(inputs, other_backend):
    from matplotlib.figure import Figure

    from shimmylab import plot

    fig = Figure()
    left, right = fig.subfigures(1, 2)
    out = plot.two_parameter_diagram(inputs.curves, inputs.points, ax=left.subplots())
    assert out is fig  # the top-level figure, which can be saved
    out = plot.bifurcation_diagram(inputs.branches, ax=right.subplots(2, 1))
    assert out is fig
    pfig, axes = other_backend.subplots(1, 2)  # the user's pyplot figure
    assert plot.stress_history(inputs.stress, ax=axes[1]) is pfig
    assert axes[1].has_data() and not axes[0].has_data()
    assert other_backend.get_fignums() == [pfig.number]


def test_wrong_axes_are_refused_in_one_line(inputs):
    from matplotlib.figure import Figure

    from shimmylab import plot
    from shimmylab.plot.sweep import basin_map

    fig = Figure()
    one, two, three = fig.subplots(3, 1)
    with pytest.raises(InputError, match=r"^ax = .*: 2 matplotlib Axes, one per panel "
                                         r"\(max_psi_deg, max_delta_star_mm\)$"):
        plot.bifurcation_diagram(inputs.branches, ax=[one, two, three])
    with pytest.raises(InputError, match=r"\(ψ, δ, the other states\)$"):
        plot.time_series(inputs.traj, ax=one)
    with pytest.raises(InputError, match="^ax = 'left': a matplotlib Axes$"):
        plot.stress_history(inputs.stress, ax="left")
    with pytest.raises(InputError, match="all in one figure"):
        plot.bifurcation_diagram(inputs.branches, ax=[one, Figure().subplots()])
    with pytest.raises(InputError, match="a polar matplotlib Axes"):
        basin_map(inputs.basin, ax=one)


def test_plot_and_save_never_import_pyplot(tmp_path):
    """Drawing and saving (PNG, SVG, PDF) in a fresh process: pyplot is never imported, so
    no backend is ever chosen."""
    script = textwrap.dedent(f"""
        import sys
        import numpy as np
        from shimmylab import plot
        from shimmylab.plot.paper import rake_lines, save_png_svg

        phi = np.radians(np.linspace(0.0, 10.0, 5))
        curves = {{"Hmin_t": {{"phi_rad": phi, "V_m_s": 10 + phi, "slope_m_s_per_deg": 0.0,
                              "intercept_m_s": 10.0}}}}
        for ext in ("png", "svg", "pdf"):
            plot.save(plot.rake_study(curves), {str(tmp_path)!r} + "/rake." + ext)
        save_png_svg(rake_lines(curves), {str(tmp_path)!r} + "/lines")
        assert "matplotlib.pyplot" not in sys.modules, "pyplot was imported"
    """)
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=120, env={**os.environ, "MPLBACKEND": BACKEND})
    assert run.returncode == 0, run.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "lines.png", "lines.svg", "rake.pdf", "rake.png", "rake.svg"]
    assert all(p.stat().st_size > 1000 for p in tmp_path.iterdir())
