"""Options and input parsers shared by the commands of the ``shimmylab`` CLI.

The option types (``GearOpt``, ``ModelOpt``, ``JsonOpt``, …) keep the flags and help texts
of every command alike; the parsers turn the text of an option into SI values, checked
against the ranges of :data:`shimmylab.model.params.OPERATING_SPECS`.  Errors are
:class:`~shimmylab.errors.InputError` naming the Python parameter of the command (``out``,
``t_end``); :func:`shimmylab.cli.main` prints them with the flag (``--out``, ``--t-end``).
Nothing here imports numpy or the analyses at import time.
"""

from __future__ import annotations

from importlib import import_module
from pathlib import Path
from typing import Annotated, Any

import typer

from shimmylab.errors import InputError

__all__ = [
    "DEFAULT_MODEL",
    "PLOT_SUFFIXES",
    "GearOpt",
    "JsonOpt",
    "LimitAxial",
    "LimitBending",
    "LimitTorsion",
    "ModelOpt",
    "ResumeOpt",
    "SchedulerOpt",
    "SweepWorkersOpt",
    "current_context",
    "envelope",
    "gear_of",
    "given",
    "grid",
    "limit_loads",
    "model_and_gear",
    "model_of",
    "out_file",
    "out_folder",
    "quantity",
    "range_or_value",
    "strut_station",
    "workers_count",
]

DEFAULT_MODEL = "thota2009"
PLOT_SUFFIXES = (".png", ".svg", ".pdf")

GearOpt = Annotated[Path | None, typer.Option(
    "--gear", help="Gear TOML file; its model is used unless --model is given. Default: the "
    "model's first preset.")]
ModelOpt = Annotated[str | None, typer.Option(
    "--model", help="Model: a built-in name (see `shimmylab models`), an installed plugin, "
    "file.py:Class or package.module:Class. Default: the gear file's model, else "
    "thota2009.", show_default=False)]
JsonOpt = Annotated[bool, typer.Option(
    "--json", help="Print the results as standard JSON: SI values, keys with unit "
    "suffixes (V_m_s, Fz_N).")]

LimitAxial = Annotated[str | None, typer.Option(
    "--limit-axial", help="Limit axial load, e.g. 400kN.")]
LimitBending = Annotated[str | None, typer.Option(
    "--limit-bending", help="Limit bending moment, e.g. 80kN*m.")]
LimitTorsion = Annotated[str | None, typer.Option(
    "--limit-torsion", help="Limit torsional moment, e.g. 60kN*m.")]

SchedulerOpt = Annotated[str | None, typer.Option(
    "--scheduler", help="Address of a trusted dask scheduler, tcp://HOST:PORT or "
    "tls://HOST:PORT (default: DASK_SCHEDULER_ADDRESS, else a local cluster on all cores, "
    "listening on 127.0.0.1 only).")]
SweepWorkersOpt = Annotated[int | None, typer.Option(
    "--workers", help="Worker processes of the local cluster (default: one per core).")]
ResumeOpt = Annotated[bool, typer.Option(
    "--resume", help="Continue an interrupted run from its checkpoint folder <out>.parts.")]


# --------------------------------------------------------------------------- the context
def current_context() -> Any:
    """The click context of the running command (None outside one)."""
    try:  # typer >= 0.20 runs on its own copy of click
        module = import_module("typer._click.globals")
    except ImportError:
        module = import_module("click")
    return module.get_current_context(silent=True)


def given(option: str, value: Any) -> bool:
    """Whether the parameter ``option`` was given on the command line (not its default)."""
    if value is None:
        return False
    ctx = current_context()
    if ctx is None or option not in ctx.params:
        return True
    source = ctx.get_parameter_source(option)
    return source is None or source.name not in ("DEFAULT", "DEFAULT_MAP")


def _context_value(option: str) -> Any:
    ctx = current_context()
    return None if ctx is None else ctx.params.get(option)


# --------------------------------------------------------------------------- model and gear
def model_and_gear(name: str | None, path: Path | None) -> tuple[Any, Any]:
    """The model and the gear of ``--model NAME`` and ``--gear FILE``.

    Only ``--gear``: the gear file's model (with the laws it picks).  Only ``--model``:
    the model's first preset.  Both: they must name the same model, else one line.
    Neither: ``thota2009`` and Table 1.  Memoised per command invocation.
    """
    ctx = current_context()
    path = None if path is None else Path(path)
    chosen = given("model", name)
    key = ("shimmylab.model_and_gear", name if chosen else None, path)
    if ctx is not None and key in ctx.meta:
        return ctx.meta[key]
    from shimmylab.model import get_model
    from shimmylab.model.params import default_gear

    if path is None:
        m = get_model(name if chosen and name else DEFAULT_MODEL)
        g = default_gear(m)
    else:
        from shimmylab.io.gearfile import load_gear

        g = load_gear(path)
        m = g.for_model()
        if chosen and name:
            asked = get_model(name)
            if type(asked) is not type(m):
                raise InputError("model", name, f"the gear file {path} is for model "
                                 f"{m.label} (model = {g.model!r}): drop --model, or give "
                                 f"a gear file for {asked.label}")
    if ctx is not None:
        ctx.meta[key] = (m, g)
    return m, g


def gear_of(path: Path | None) -> Any:
    """The gear of ``--gear`` (see :func:`model_and_gear`; ``--model`` is read from the
    running command)."""
    return model_and_gear(_context_value("model"), path)[1]


def model_of(name: str | None) -> Any:
    """The model of ``--model`` (see :func:`model_and_gear`; ``--gear`` is read from the
    running command)."""
    gear = _context_value("gear")  # click keeps the text, typer passes a Path
    return model_and_gear(name, Path(gear) if isinstance(gear, str | Path) else None)[0]


# --------------------------------------------------------------------------- quantities
def quantity(value: str, unit: str, name: str) -> float:
    """The SI value of a quantity option (``"150 kN"``), checked against the operating
    range of ``name`` when it is V or Fz."""
    from shimmylab.model.params import OPERATING_SPECS
    from shimmylab.units import parse_quantity

    number = parse_quantity(value, unit, name)
    spec = OPERATING_SPECS.get(name)
    return spec.check(number) if spec is not None else number


def grid(text: str, unit: str, name: str, default_num: int) -> Any:
    """The points of a range option ``start:stop[:num]`` (numpy array, SI)."""
    import numpy as np

    from shimmylab.model.params import OPERATING_SPECS
    from shimmylab.units import parse_range

    start, stop, num = parse_range(text, unit, name, default_num=default_num)
    spec = OPERATING_SPECS.get(name)
    if spec is not None:
        spec.check(start)
        spec.check(stop)
    return np.linspace(start, stop, num or default_num)


def range_or_value(text: str, unit: str, name: str) -> tuple[float, float] | float:
    """``start:stop`` as a pair, or one value (both checked as :func:`quantity`)."""
    from shimmylab.units import parse_range

    if ":" in text:
        lo, hi, _ = parse_range(text, unit, name)
        return quantity(str(lo), unit, name), quantity(str(hi), unit, name)
    return quantity(text, unit, name)


def envelope(text: str, unit: str, name: str, check: bool = True) -> tuple[float, float]:
    """An envelope ``start:stop`` (no number of points), checked against the operating
    range of V or Fz when ``check``."""
    from shimmylab.model.params import OPERATING_SPECS
    from shimmylab.units import parse_range

    lo, hi, num = parse_range(text, unit, name)
    if num is not None:
        raise InputError(name, text, "an envelope start:stop (no number of points)")
    spec = OPERATING_SPECS.get(name.rpartition("_")[2]) if check else None
    if spec is not None:
        for value in (lo, hi):
            spec.check(value)
    return lo, hi


def workers_count(value: int | None, name: str = "workers") -> int | None:
    """A worker count option: None (the default) or an integer in [1, MAX_WORKERS]."""
    if value is None:
        return None
    from shimmylab.limits import MAX_WORKERS, check_count

    return check_count(name, value, 1, MAX_WORKERS, "processes")


# --------------------------------------------------------------------------- outputs
def out_file(path: Path | None, name: str, suffixes: tuple[str, ...] | None = None
             ) -> Path | None:
    """Check a result file option before computing (writable, allowed suffix)."""
    if path is None:
        return None
    from shimmylab._files import check_file_target

    return check_file_target(path, name, suffixes)


def out_folder(path: Path | None, name: str = "out") -> Path | None:
    """Check an output folder option before computing (see shimmylab._files)."""
    if path is None:
        return None
    from shimmylab._files import check_folder_target

    check_folder_target(path, name)
    return path


# --------------------------------------------------------------------------- structures
def strut_station(gear: Path | None, name: str | None) -> Any:
    """The strut station: ``name`` (or the first) of the gear file's ``[[station]]``
    tables, or the derived strut tube when there is no gear file."""
    from shimmylab.structures import default_section

    if gear is None:
        if name is not None:
            raise InputError("station", name, "a station of the gear file given by --gear")
        return default_section()
    from shimmylab.io.gearfile import load_structure

    stations, _ = load_structure(gear)
    named = [s for s in stations if name is None or s.name == name]
    if not named:
        raise InputError("station", name, "one of " + ", ".join(s.name for s in stations))
    return named[0]


def limit_loads(axial: str | None, bending: str | None, torsion: str | None
                ) -> dict[str, float] | None:
    """The three limit loads (SI) of the --limit-* options, or None when none is given."""
    limits = {name: text for name, text in (("N_axial", axial), ("M_x", bending),
                                            ("M_t", torsion)) if text is not None}
    if not limits:
        return None
    if len(limits) != 3:
        raise InputError("--limit-axial/--limit-bending/--limit-torsion", sorted(limits),
                         "all three limit loads, or none")
    units = {"N_axial": "N", "M_x": "N*m", "M_t": "N*m"}
    flags = {"N_axial": "limit_axial", "M_x": "limit_bending", "M_t": "limit_torsion"}
    return {k: quantity(t, units[k], flags[k]) for k, t in limits.items()}
