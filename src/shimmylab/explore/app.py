"""The explorer's page: a Dash app (layout and callbacks) over :mod:`.compute`.

Dash serves every script and style from the installed packages (``serve_locally``), so the
page works with no internet; its callbacks are plain HTTP requests, which the tests and the
load benchmark drive directly.  Each callback catches what goes wrong and shows it on the
page, so bad input never stops the server.
"""

from __future__ import annotations

import io
import json
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab.errors import InputError
from shimmylab.explore import compute
from shimmylab.explore.jobs import STAGES, Jobs

if TYPE_CHECKING:
    from dash import Dash

    from shimmylab.model.base import Model
    from shimmylab.model.params import Gear

COLOURS = ["#e8f1e4", "#f6c28b", "#9ecae1", "#c994c7", "#fdd0a2", "#bcbddc", "#d9d9d9",
           "#fb9a99"]
"""Fill colours of the map's codes (stable first)."""
MODE_COLOURS = ["#b2182b", "#2166ac", "#1b7837", "#762a83"]
CURVE_COLOURS = {"sl": "#000000", "torus": "#e66101", "grazing": "#5e3c99"}
CURVE_NAMES = {"sl": "SL", "torus": "torus", "grazing": "grazing"}
DEFAULT_GRID = 200


def _message(err: BaseException) -> str:
    """One line for the page."""
    if isinstance(err, InputError):
        return str(err)
    return f"failed: {type(err).__name__}: {err}"


def _gear_data(gear: Gear) -> dict[str, Any]:
    return {"name": gear.name, "model": gear.model, "laws": [list(x) for x in gear.laws],
            **gear.as_dict()}


def _from_data(data: dict[str, Any]) -> Gear:
    from shimmylab.model.params import Gear

    values = dict(data)
    values["laws"] = tuple(tuple(x) for x in values.get("laws", ()))
    return Gear(**values)


class Explorer:
    """Model, starting gear, caches and jobs of one server."""

    def __init__(self, model: Model, gear: Gear) -> None:
        self.model = model
        self.gear = gear
        self.maps = compute.Cache()
        self.lines = compute.Cache()
        self.points = compute.Cache(256)
        self.jobs = Jobs(model)
        self.pool: Any = None
        """A process pool for the maps and Hopf curves (set by the server: requests of
        several pages then use every core); None: computed in the request's thread."""

    def _run(self, func: Callable[..., Any], *args: Any, here: bool = False) -> Any:
        if here or self.pool is None:
            return func(self.model, *args)
        return self.pool.submit(func, self.model, *args).result()

    def linear(self, gear: Gear, size: int, here: bool = False) -> compute.LinearMap:
        """The linear map (by the pool unless ``here``: in this thread)."""
        return self.maps.get((compute.gear_key(gear), int(size)),  # type: ignore[no-any-return]
                             lambda: self._run(compute.linear_map, gear, size, here=here))

    def hopf(self, gear: Gear, here: bool = False) -> list[dict[str, Any]]:
        """The Hopf curves' pieces (by the pool unless ``here``)."""
        return self.lines.get(compute.gear_key(gear),  # type: ignore[no-any-return]
                              lambda: self._run(compute.hopf_lines, gear, here=here))

    def at(self, what: str, gear: Gear, *args: Any) -> Any:
        funcs: dict[str, Callable[..., Any]] = {
            "modes": compute.point_modes, "orbits": compute.point_orbits,
            "stress": compute.point_stress, "series": compute.time_series}
        key = (what, compute.gear_key(gear), *args)
        return self.points.get(key, lambda: funcs[what](self.model, gear, *args))


# --------------------------------------------------------------------------- figures
def map_figure(ex: Explorer, gear: Gear, size: int, layer: str,
               point: dict[str, float] | None) -> tuple[dict[str, Any], str]:
    """The map as a plotly figure (a plain dict) and a note on the nonlinear curves."""
    lin = ex.linear(gear, size)
    key = compute.gear_key(gear)
    nonlinear = ex.jobs.result(key)
    latest = ex.jobs.latest()
    data: list[dict[str, Any]] = []
    if layer == "regions" and nonlinear is not None:
        reg = nonlinear["regions"]
        codes = sorted(reg["labels"])
        index = {c: i for i, c in enumerate(codes)}
        z = np.vectorize(lambda c: index.get(int(c), 0))(np.asarray(reg["code"]))
        data.append(_heatmap(reg["V"], np.asarray(reg["Fz"]) / 1e3, z,
                             [reg["labels"][c] for c in codes], "regions"))
    else:
        data.append(_heatmap(lin.V, lin.Fz / 1e3, lin.code, lin.labels, "linear"))
    for k, piece in enumerate(ex.hopf(gear)):
        if "points" in piece:
            pts = piece["points"]
            data.append({"type": "scatter", "mode": "markers+text", "name": "HH, DH",
                         "x": [p["V"] for p in pts], "y": [p["Fz"] / 1e3 for p in pts],
                         "text": [p["label"] for p in pts], "textposition": "top right",
                         "marker": {"symbol": "diamond", "size": 8, "color": "#000"},
                         "showlegend": False, "hoverinfo": "skip"})
            continue
        modes = ex.model.oscillatory_groups
        colour = MODE_COLOURS[modes.index(piece["mode"]) % 4] if piece["mode"] in modes \
            else MODE_COLOURS[0]
        sub = piece["critical"] == "subcritical"
        data.append({"type": "scatter", "mode": "lines", "x": piece["V"],
                     "y": (np.asarray(piece["Fz"]) / 1e3).tolist(),
                     "name": f"Hopf {piece['mode']} ({piece['critical']})",
                     "legendgroup": f"{piece['mode']}{sub}",
                     "line": {"color": colour, "width": 2, "dash": "dash" if sub else "solid"},
                     "hoverinfo": "skip", "showlegend": k < 8})
    note = ""
    shown = nonlinear
    if nonlinear is None and latest is not None:
        shown, note = latest[1], ("stale: the SL and torus curves drawn faint were "
                                  "computed for another gear; recompute for this one")
    elif nonlinear is None:
        note = ("SL and torus curves: not computed for this gear"
                + (" (stored ones exist: load them below)" if ex.jobs.stored(gear) else ""))
    if shown is not None:
        stale = shown is not nonlinear
        for c in shown["curves"]:
            data.append({"type": "scatter", "mode": "lines", "x": c["V"],
                         "y": (np.asarray(c["Fz"]) / 1e3).tolist(),
                         "name": f"{CURVE_NAMES.get(c['kind'], c['kind'])} {c['label']}"
                                 .strip() + (" (stale)" if stale else ""),
                         "line": {"color": CURVE_COLOURS.get(c["kind"], "#333"), "width": 1.5,
                                  "dash": "dot" if stale else "solid"},
                         "opacity": 0.35 if stale else 1.0, "hoverinfo": "skip"})
        if not stale and shown["failures"]:
            note = "incomplete: " + "; ".join(shown["failures"])
    if point is not None:
        data.append({"type": "scatter", "mode": "markers", "x": [point["V"]],
                     "y": [point["Fz"] / 1e3], "name": "selected point",
                     "marker": {"symbol": "x", "size": 12, "color": "#000"},
                     "hoverinfo": "skip"})
    layout = {"xaxis": {"title": {"text": "V (m/s)"}, "range": list(compute.WINDOW["V"])},
              "yaxis": {"title": {"text": "Fz (kN)"},
                        "range": [x / 1e3 for x in compute.WINDOW["Fz"]]},
              "margin": {"l": 60, "r": 10, "t": 30, "b": 50}, "height": 560,
              "legend": {"orientation": "h", "y": -0.15}, "uirevision": "map",
              "title": {"text": f"{ex.model.label}: {gear.name}", "x": 0.01}}
    return {"data": data, "layout": layout}, note


def _heatmap(V: Any, Fz_kN: Any, z: Any, labels: list[str], name: str) -> dict[str, Any]:
    n = len(labels)
    scale = []
    for i in range(n):
        c = COLOURS[i % len(COLOURS)]
        scale += [[i / n, c], [(i + 1) / n, c]]
    return {"type": "heatmap", "x": np.asarray(V).tolist(), "y": np.asarray(Fz_kN).tolist(),
            "z": np.asarray(z).tolist(), "zmin": -0.5, "zmax": n - 0.5, "colorscale": scale,
            "showscale": True, "name": name, "hoverinfo": "x+y",
            "colorbar": {"tickvals": list(range(n)), "ticktext": labels, "len": 0.9}}


def series_figure(series: dict[str, Any]) -> dict[str, Any]:
    names = list(series["series"])
    data, layout = [], {"height": 120 + 140 * len(names), "margin": {"l": 60, "r": 10,
                                                                      "t": 20, "b": 40},
                        "showlegend": False}
    for k, name in enumerate(names):
        axis = "" if k == 0 else str(k + 1)
        data.append({"type": "scattergl", "mode": "lines", "x": series["t_s"],
                     "y": series["series"][name], "name": name,
                     "xaxis": f"x{axis}", "yaxis": f"y{axis}", "line": {"width": 1}})
        top = 1 - k / len(names)
        layout[f"yaxis{axis}"] = {"title": {"text": f"{name} ({series['units'][name]})"},
                                  "domain": [top - 1 / len(names) + 0.06, top]}
        layout[f"xaxis{axis}"] = {"anchor": f"y{axis}",
                                  "title": {"text": "t (s)"} if k == len(names) - 1 else {}}
    return {"data": data, "layout": layout}


# --------------------------------------------------------------------------- the app
def make_app(model: Model, gear: Gear) -> Dash:
    """The Dash app of the explorer for ``model``, starting from ``gear``."""
    import dash
    from dash import ALL, Dash, Input, Output, State, dcc, html

    ex = Explorer(model, gear)
    fields = compute.parameter_fields(model)
    shown = compute.shown_values(model, gear)
    names = [f["name"] for f in fields]
    app = Dash(__name__, title="shimmylab explore", serve_locally=True,
               update_title=None, suppress_callback_exceptions=False)
    app.explorer = ex  # type: ignore[attr-defined]
    from shimmylab.analyses.simulation import leading_state

    groups = model.oscillatory_groups
    disturbed = model.states[leading_state(model, groups[-1] if groups else None)].name

    def param_row(f: dict[str, str]) -> Any:
        return html.Div([
            html.Label(f"{f['label']} [{f['name']}] ({f['unit']})", className="label"),
            dcc.Input(id={"type": "param", "name": f["name"]}, value=shown[f["name"]],
                      type="text", debounce=True, className=f"param param-{f['name']}"),
            html.Div(id={"type": "error", "name": f["name"]},
                     className=f"error error-{f['name']}"),
        ], className="field")

    style = {"fontFamily": "sans-serif", "fontSize": "13px"}
    app.layout = html.Div([
        dcc.Store(id="gear", data=_gear_data(gear)),
        dcc.Store(id="point"),
        dcc.Store(id="job-key"),
        dcc.Store(id="nonlinear-version", data=0),
        dcc.Interval(id="poll", interval=1000, disabled=True),
        html.H3(f"shimmylab explore — {model.label}"),
        html.Div([
            html.Div([
                html.H4("Gear parameters"),
                html.Button("Reset to the starting gear", id="reset"),
                html.Div(id="gear-message", className="gear-message"),
                *[param_row(f) for f in fields],
                html.H4("Export"),
                html.Button("Gear file (TOML)", id="dl-gear-button"),
                html.Button("Point data (netCDF)", id="dl-nc-button"),
                html.Button("Point data (CSV)", id="dl-csv-button"),
                html.Div(id="export-message", className="export-message"),
                dcc.Download(id="dl-gear"), dcc.Download(id="dl-nc"), dcc.Download(id="dl-csv"),
            ], style={"width": "300px", "overflowY": "auto", "maxHeight": "95vh",
                      "paddingRight": "10px"}),
            html.Div([
                html.Div([
                    html.Span("Map: "),
                    dcc.RadioItems(id="layer", value="linear", inline=True, options=[
                        {"label": "linear stability", "value": "linear"},
                        {"label": "regions (nonlinear)", "value": "regions"}]),
                    html.Span("  grid "),
                    dcc.Dropdown(id="grid", value=DEFAULT_GRID, clearable=False,
                                 options=[{"label": f"{n} × {n}", "value": n}
                                          for n in compute.GRID_SIZES],
                                 style={"width": "110px", "display": "inline-block"}),
                    html.Span("  image "),
                    dcc.RadioItems(id="image-format", value="png", inline=True,
                                   options=["png", "svg"]),
                ], style={"display": "flex", "alignItems": "center", "gap": "6px"}),
                dcc.Loading(dcc.Graph(id="map", config={
                    "displaylogo": False,
                    "toImageButtonOptions": {"format": "png", "filename": "shimmy-map"}})),
                html.Div(id="map-message", className="map-message"),
                html.Pre(id="readout", className="readout", children="hover over the map"),
                html.Div([
                    html.Button("Compute the SL and torus curves and the regions",
                                id="nonlinear-compute"),
                    html.Progress(id="nonlinear-progress", value="0", max=str(STAGES)),
                    html.Span(id="nonlinear-status", className="nonlinear-status"),
                ]),
                html.P("Map: eigenvalues of straight rolling on the grid (linear); Hopf curves "
                       "by continuation of the extended Hopf system, dashed where "
                       "subcritical (first Lyapunov coefficient > 0); SL and torus curves by "
                       "continuation of folds and tori of the orbits.", className="how"),
            ], style={"flex": "1", "minWidth": "500px"}),
            html.Div([
                html.H4("Point"),
                html.Div(id="point-label", children="click the map to choose a point"),
                html.H4("Eigenmodes of straight rolling"),
                html.Div(id="modes-panel"),
                html.P("Eigenvalues of the Jacobian of straight rolling at this point.",
                       className="how"),
                html.H4("Time series"),
                html.Div([
                    html.Label("disturb "),
                    dcc.Dropdown(id="dist-state", value=disturbed,
                                 options=model.state_names, clearable=False,
                                 style={"width": "120px", "display": "inline-block"}),
                    html.Label(" by (SI) "),
                    dcc.Input(id="dist-amp", value="0.001", type="text", debounce=True,
                              style={"width": "70px"}),
                    html.Label(" for (s) "),
                    dcc.Input(id="t-end", value="10", type="text", debounce=True,
                              style={"width": "50px"}),
                ]),
                html.Div(id="motion", className="motion"),
                dcc.Loading(dcc.Graph(id="series", config={"displaylogo": False},
                                      figure={"data": [], "layout": {"height": 200}})),
                html.P("Simulation from straight rolling with the disturbance (DOP853); the "
                       "settled motion is named from the last 20 s of a run of up to 180 s.",
                       className="how"),
                html.H4("Periodic orbits"),
                dcc.Loading(html.Div(id="orbits-panel")),
                html.P("Orbit branches of the one-parameter diagram in V at this Fz "
                       "(collocation, NTST 40): the point of each branch nearest this V, with "
                       "its Floquet multipliers.", className="how"),
                html.H4("Strut loads, stresses and fatigue"),
                dcc.Loading(html.Div(id="stress-panel")),
                html.P(id="stress-how", className="how"),
            ], style={"width": "420px", "overflowY": "auto", "maxHeight": "95vh"}),
        ], style={"display": "flex", "gap": "12px"}),
    ], style=style)

    # ----------------------------------------------------------------- gear fields
    @app.callback(
        Output("gear", "data"), Output({"type": "error", "name": ALL}, "children"),
        Output({"type": "param", "name": ALL}, "value"), Output("gear-message", "children"),
        Input({"type": "param", "name": ALL}, "value"), Input("reset", "n_clicks"),
        State("gear", "data"), prevent_initial_call=True)
    def set_gear(values: list[str], _reset: Any, current: dict[str, Any]) -> Any:
        if dash.ctx.triggered_id == "reset":
            return (_gear_data(ex.gear), [""] * len(names), [shown[n] for n in names],
                    "the starting gear")
        try:
            base = _from_data(current)
            before = compute.shown_values(model, base)  # (unchanged text: not re-parsed)
            typed = {item["id"]["name"]: item.get("value") for item in dash.ctx.inputs_list[0]}
            edited = {n: typed[n] for n in names if n in typed and typed[n] != before[n]}
            new, errors = compute.gear_from_fields(base, edited)
        except Exception as err:  # (the page says why and keeps the last gear)
            return dash.no_update, [""] * len(names), [dash.no_update] * len(names), \
                _message(err)
        changed = [n for n in names if getattr(new, n) != getattr(ex.gear, n)]
        note = ("changed from the starting gear: " + ", ".join(changed)) if changed \
            else "the starting gear"
        return (_gear_data(new), [errors.get(n, "") for n in names],
                [dash.no_update] * len(names),
                note + (" (fields with a message were not applied)" if errors else ""))

    # ----------------------------------------------------------------- the map
    @app.callback(
        Output("map", "figure"), Output("map-message", "children"),
        Input("gear", "data"), Input("grid", "value"), Input("layer", "value"),
        Input("nonlinear-version", "data"), Input("point", "data"))
    def draw_map(data: dict[str, Any], size: int, layer: str, _v: Any,
                 point: dict[str, float] | None) -> Any:
        try:
            gear_now = _from_data(data)
            fig, note = map_figure(ex, gear_now, int(size), layer, point)
        except Exception as err:
            return dash.no_update, _message(err)
        if layer == "regions" and ex.jobs.result(compute.gear_key(gear_now)) is None:
            note = "regions not computed for this gear: showing linear stability. " + note
        return fig, note

    @app.callback(Output("map", "config"), Input("image-format", "value"),
                  State("map", "config"))
    def image_format(fmt: str, config: dict[str, Any]) -> Any:
        config = dict(config or {})
        config["toImageButtonOptions"] = {"format": fmt, "filename": "shimmy-map"}
        return config

    @app.callback(Output("readout", "children"), Input("map", "hoverData"),
                  State("gear", "data"), State("grid", "value"), prevent_initial_call=True)
    def readout(hover: dict[str, Any] | None, data: dict[str, Any], size: int) -> Any:
        if not hover or not hover.get("points"):
            return dash.no_update
        try:
            V, Fz = float(hover["points"][0]["x"]), 1e3 * float(hover["points"][0]["y"])
            gear_now = _from_data(data)
            lin = ex.linear(gear_now, int(size))
            i = int(np.argmin(np.abs(lin.Fz - Fz)))
            j = int(np.argmin(np.abs(lin.V - V)))
            lines = [f"V = {V:.4g} m/s   Fz = {Fz / 1e3:.4g} kN",
                     f"region: {lin.labels[int(lin.code[i, j])]}"]
            for m in compute.oscillation_rows(ex.at("modes", gear_now, V, Fz)):
                lines.append(f"{m['mode']:>10s}: damping ratio {m['damping_ratio']:+.4f}, "
                             f"{m['frequency_Hz']:.4g} Hz, growth {m['real_1_s']:+.4g} 1/s")
            return "\n".join(lines)
        except Exception as err:
            return _message(err)

    @app.callback(Output("point", "data"), Input("map", "clickData"),
                  prevent_initial_call=True)
    def choose(click: dict[str, Any] | None) -> Any:
        if not click or not click.get("points"):
            return dash.no_update
        p = click["points"][0]
        return {"V": float(p["x"]), "Fz": 1e3 * float(p["y"])}

    # ----------------------------------------------------------------- the point
    @app.callback(Output("point-label", "children"), Output("modes-panel", "children"),
                  Input("point", "data"), Input("gear", "data"), prevent_initial_call=True)
    def modes_panel(point: dict[str, float] | None, data: dict[str, Any]) -> Any:
        if not point:
            return dash.no_update, dash.no_update
        label = f"V = {point['V']:.4g} m/s, Fz = {point['Fz'] / 1e3:.4g} kN"
        try:
            rows = compute.oscillation_rows(ex.at("modes", _from_data(data), point["V"],
                                                  point["Fz"]))
        except Exception as err:
            return label, html.Div(_message(err), className="error")
        head = html.Tr([html.Th(x) for x in ("mode", "Re λ (1/s)", "Im λ (rad/s)",
                                             "f (Hz)", "damping ratio", "")])
        body = [html.Tr([html.Td(m["mode"]), html.Td(f"{m['real_1_s']:+.4g}"),
                         html.Td(f"{m['imag_rad_s']:.4g}"), html.Td(f"{m['frequency_Hz']:.4g}"),
                         html.Td(f"{m['damping_ratio']:+.4f}"),
                         html.Td("grows" if m["growing"] else "decays")]) for m in rows]
        return label, html.Table([head, *body], className="modes")

    def series_at(point: dict[str, float], gear_now: Gear, state: str, amp: str,
                  t_end: str) -> dict[str, Any]:
        """The time series of the page's disturbance fields at ``point`` (cached), with
        the disturbance it was made with under ``"amplitude"``."""
        from shimmylab.units import parse_quantity

        a = parse_quantity(str(amp), "", "amplitude")
        t = parse_quantity(str(t_end), "s", "t_end")
        return {**ex.at("series", gear_now, point["V"], point["Fz"], state, a, t),
                "amplitude": a}

    @app.callback(Output("series", "figure"), Output("motion", "children"),
                  Input("point", "data"), Input("gear", "data"), Input("dist-state", "value"),
                  Input("dist-amp", "value"), Input("t-end", "value"),
                  prevent_initial_call=True)
    def series(point: dict[str, float] | None, data: dict[str, Any], state: str,
               amp: str, t_end: str) -> Any:
        if not point:
            return dash.no_update, dash.no_update
        try:
            ts = series_at(point, _from_data(data), state, amp, t_end)
        except Exception as err:
            return dash.no_update, html.Span(_message(err), className="error")
        text = ts["motion"] + (f" at {ts['frequency_Hz']:.4g} Hz"
                               if ts["frequency_Hz"] > 0 else "")
        return series_figure(ts), f"settles to: {text} (after {ts['settled_after_s']:.3g} s)"

    @app.callback(Output("orbits-panel", "children"), Input("point", "data"),
                  Input("gear", "data"), prevent_initial_call=True)
    def orbits_panel(point: dict[str, float] | None, data: dict[str, Any]) -> Any:
        if not point:
            return dash.no_update
        try:
            orbits = ex.at("orbits", _from_data(data), point["V"], point["Fz"])
        except Exception as err:
            return html.Div(_message(err), className="error")
        if not orbits:
            return "no orbit branch passes this V at this Fz"
        items = []
        for o in orbits:
            amp = ", ".join(f"{k} {v:.3g}" for k, v in o["amplitude_SI"].items())
            mult = ", ".join(f"{a:.4g}∠{np.degrees(b):.3g}°" for a, b in
                             zip(o["multipliers_abs"], o["multipliers_arg_rad"], strict=True))
            items.append(html.Li(
                f"{o['branch']} at V = {o['V_m_s']:.4g} m/s: "
                f"{'stable' if o['stable'] else 'unstable'}, T = {o['period_s']:.5g} s "
                f"({o['frequency_Hz']:.4g} Hz), amplitude {amp} (SI); multipliers |μ|∠arg: "
                f"{mult}"))
        return html.Ul(items)

    @app.callback(Output("stress-panel", "children"), Output("stress-how", "children"),
                  Input("point", "data"), Input("gear", "data"), prevent_initial_call=True)
    def stress_panel(point: dict[str, float] | None, data: dict[str, Any]) -> Any:
        if not point:
            return dash.no_update, dash.no_update
        try:
            rep = ex.at("stress", _from_data(data), point["V"], point["Fz"])
        except Exception as err:
            return html.Div(_message(err), className="error"), ""
        life = ("no fatigue damage" if rep["seconds_to_failure"] is None
                else f"damage {rep['damage_per_s']:.3g} per s, safe life "
                     f"{rep['seconds_to_failure']:.4g} s of this motion")
        loads = [html.Li(f"{name}: " + ", ".join(f"{k} {v:.4g}" for k, v in d.items()))
                 for name, d in rep["loads"].items()]
        body = html.Div([
            html.Div(f"{rep['motion']} at {rep['frequency_Hz']:.4g} Hz; von Mises max "
                     f"{rep['von_mises_max_Pa'] / 1e6:.4g} MPa, τ max "
                     f"{rep['tau_max_Pa'] / 1e6:.4g} MPa at {rep['station']} "
                     f"({rep['material']}); {life}"),
            html.Ul(loads),
            *[html.Div(w, className="warning") for w in rep["warnings"]]])
        return body, (f"Loads from the model's outputs over the settled motion, stresses of "
                      f"the default tube section, fatigue by critical plane and rainflow: "
                      f"{rep['route']}.")

    # ----------------------------------------------------------------- nonlinear curves
    @app.callback(Output("job-key", "data"), Output("poll", "disabled"),
                  Input("nonlinear-compute", "n_clicks"), State("gear", "data"))
    def start_job(clicks: Any, data: dict[str, Any]) -> Any:
        if not clicks:
            return dash.no_update, True
        return ex.jobs.start(_from_data(data)), False

    @app.callback(Output("nonlinear-compute", "children"), Input("gear", "data"))
    def job_label(data: dict[str, Any]) -> Any:
        try:
            stored = ex.jobs.stored(_from_data(data))
        except Exception:
            stored = False
        return ("Load the stored SL and torus curves and regions (computing what is missing)"
                if stored else "Compute the SL and torus curves and the regions "
                "(about a minute)")

    @app.callback(Output("nonlinear-progress", "value"), Output("nonlinear-status", "children"),
                  Output("poll", "disabled", allow_duplicate=True),
                  Output("nonlinear-version", "data"),
                  Input("poll", "n_intervals"), State("job-key", "data"),
                  State("nonlinear-version", "data"), prevent_initial_call=True)
    def poll(_n: Any, key: str | None, version: int) -> Any:
        st = ex.jobs.status(key) if key else None
        if st is None:
            return "0", "", True, dash.no_update
        if st["state"] == "running":
            return str(st["done"]), f"computing: {st['what']} ({st['done']}/{STAGES})", \
                False, dash.no_update
        if st["state"] == "failed":
            return "0", st["error"], True, dash.no_update
        return str(STAGES), "SL and torus curves and regions: done", True, (version or 0) + 1

    # ----------------------------------------------------------------- exports
    @app.callback(Output("dl-gear", "data"), Input("dl-gear-button", "n_clicks"),
                  State("gear", "data"), prevent_initial_call=True)
    def download_gear(_n: Any, data: dict[str, Any]) -> Any:
        from shimmylab.io.gearfile import dump_gear

        with tempfile.TemporaryDirectory(prefix="shimmylab-explore-") as tmp:
            path = Path(tmp) / "gear.toml"
            dump_gear(_from_data(data), path)
            return dcc.send_string(path.read_text(), "gear.toml")

    def point_dataset(point: dict[str, float], data: dict[str, Any], state: str, amp: str,
                      t_end: str) -> Any:
        import xarray as xr

        gear_now = _from_data(data)
        ts = series_at(point, gear_now, state, amp, t_end)
        rows = ex.at("modes", gear_now, point["V"], point["Fz"])
        ds = xr.Dataset({f"{k}": ("t_s", np.asarray(v), {"units": ts["units"][k]})
                         for k, v in ts["series"].items()},
                        coords={"t_s": ("t_s", np.asarray(ts["t_s"]), {"units": "s"})})
        ds.attrs.update({"V_m_s": point["V"], "Fz_N": point["Fz"], "motion": ts["motion"],
                         "frequency_Hz": ts["frequency_Hz"],
                         "disturbance": f"{state} + {ts['amplitude']:g} (SI)",
                         "modes": json.dumps(rows), "gear": json.dumps(data)})
        return ds

    @app.callback(Output("dl-nc", "data"), Output("dl-csv", "data"),
                  Output("export-message", "children"),
                  Input("dl-nc-button", "n_clicks"), Input("dl-csv-button", "n_clicks"),
                  State("point", "data"), State("gear", "data"), State("dist-state", "value"),
                  State("dist-amp", "value"), State("t-end", "value"),
                  prevent_initial_call=True)
    def download_point(_nc: Any, _csv: Any, point: Any, data: Any, state: Any, amp: Any,
                       t_end: Any) -> Any:
        from shimmylab._netcdf import write_netcdf

        if not point:
            return dash.no_update, dash.no_update, "choose a point on the map first"
        try:
            ds = point_dataset(point, data, state, amp, t_end)
            if dash.ctx.triggered_id == "dl-nc-button":
                with tempfile.TemporaryDirectory(prefix="shimmylab-explore-") as tmp:
                    path = Path(tmp) / "point.nc"
                    write_netcdf(ds, path)
                    return (dcc.send_bytes(path.read_bytes(), "shimmy-point.nc"),
                            dash.no_update, "")
        except Exception as err:
            return dash.no_update, dash.no_update, _message(err)
        buf = io.StringIO()
        buf.write("# " + f"V_m_s={point['V']:.9g}, Fz_N={point['Fz']:.9g}, "
                  f"motion={ds.attrs['motion']}\n")
        table = ds.to_dataframe()  # (columns with their units, as the --json keys)
        table.columns = [f"{n}_{ds[n].attrs['units']}" for n in table.columns]
        table.to_csv(buf, float_format="%.12g")
        return dash.no_update, dcc.send_string(buf.getvalue(), "shimmy-point.csv"), ""

    return app
