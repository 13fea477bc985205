"""The sweep definition: a TOML file read into a validated :class:`SweepSpec`.

Example
-------
.. code-block:: toml

    [sweep]
    analysis = "summary"        # stability | summary | continuation | stress | basin
    model = "thota2009"         # optional: default the gear file's model (and its laws)
    gear = "my_gear.toml"       # optional, relative to this file; default the model's preset
    chunk = 10                  # points per task (optional)
    seed = 0                    # of the random samples (optional)

    [fixed]                     # held at every point
    Fz = "150 kN"

    [grid]                      # axes of a full grid, in this order
    V = "5:150:30"              # start:stop:num, bounds with units
    Fz = ["100 kN", "200 kN"]   # or a list of values

    [sample]                    # Monte Carlo, one more axis "sample"
    n = 200
    c_psi = { dist = "uniform", rel = 0.2 }              # nominal x (1 ± 0.2)
    L = { dist = "normal", std = "0.01 m" }              # mean: the nominal value
    k_psi = { dist = "lognormal", sigma = 0.1 }          # median: the nominal value
    e = { dist = "triangular", low = "0.1 m", high = "0.14 m" }

    [options]                   # of the analysis; see its description
    t_end = "20 s"

The nominal value of a sampled parameter is its ``[fixed]`` value or the gear's.  Every name
is a gear parameter, ``V``, ``Fz`` or an input of the analysis, and is given in one table
only.  Values are numbers in SI or strings with units.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from shimmylab._json import dumps, jsonable
from shimmylab.errors import InputError
from shimmylab.model.params import OPERATING_SPECS, Gear, ParamSpec
from shimmylab.units import DisplayValue, parse_quantity, parse_range

__all__ = ["DISTRIBUTIONS", "SweepSpec", "load_spec", "parse_spec"]

TABLES = ("sweep", "fixed", "grid", "sample", "options")
SWEEP_KEYS = ("analysis", "model", "gear", "chunk", "seed")
DISTRIBUTIONS = ("uniform", "normal", "lognormal", "triangular")
MAX_POINTS = 10_000_000
MAX_CHUNKS = 1_000_000
DEFAULT_CHUNK = 10


@dataclass(frozen=True, eq=False)
class SweepSpec:
    """A validated sweep.

    Attributes
    ----------
    analysis
        Name of the per-point analysis (a key of :data:`shimmylab.sweep.ANALYSES`).
    model
        Model name (as the sweep file gives it).
    gear
        The base gear; fixed, grid and sampled gear parameters are applied per point.
    fixed
        Name → value (SI) held at every point.
    grid
        Axis name → values (SI), in axis order.
    samples
        Sampled name → values (SI), each of length ``n_samples``.
    distributions
        Sampled name → its distribution as written (SI numbers), for the record.
    n_samples
        Number of random samples (0: no sample axis).
    options
        Analysis options (SI), defaults filled in.
    seed, chunk
        Seed of the samples; points per task.
    source
        The TOML text the sweep was read from.
    """

    analysis: str
    model: str
    gear: Gear
    fixed: dict[str, float]
    grid: dict[str, np.ndarray]
    samples: dict[str, np.ndarray]
    distributions: dict[str, dict[str, Any]]
    n_samples: int
    options: dict[str, Any]
    seed: int = 0
    chunk: int = DEFAULT_CHUNK
    source: str = ""
    units: dict[str, str] = field(default_factory=dict)
    model_spec: tuple[str, tuple[tuple[str, str], ...]] = ("", ())
    """How worker processes build the model (:func:`shimmylab.model.model_spec`); empty:
    from :attr:`model`."""

    @property
    def dims(self) -> tuple[str, ...]:
        """Dimension names of the result: the grid axes, then ``"sample"`` if sampled."""
        return tuple(self.grid) + (("sample",) if self.n_samples else ())

    @property
    def shape(self) -> tuple[int, ...]:
        """Number of points along each dimension."""
        return tuple(v.size for v in self.grid.values()) + (
            (self.n_samples,) if self.n_samples else ())

    @property
    def n_points(self) -> int:
        """Total number of points."""
        return int(np.prod(self.shape, dtype=np.int64)) if self.shape else 1

    def point(self, index: int) -> dict[str, float]:
        """Name → value (SI) of every swept or fixed quantity at flat ``index`` (C order)."""
        values = dict(self.fixed)
        if not self.shape:
            return values
        where = np.unravel_index(index, self.shape)
        for axis, (name, grid) in enumerate(self.grid.items()):
            values[name] = float(grid[where[axis]])
        if self.n_samples:
            k = int(where[-1])
            values.update({name: float(v[k]) for name, v in self.samples.items()})
        return values

    def chunks(self) -> list[np.ndarray]:
        """Flat point indices of each task, in order."""
        return [np.arange(i, min(i + self.chunk, self.n_points))
                for i in range(0, self.n_points, self.chunk)]

    def canonical(self) -> dict[str, Any]:
        """Everything that determines the results, as JSON-able values (exact floats)."""
        return {"analysis": self.analysis, "model": self.model,
                "gear": {"name": self.gear.name, **self.gear.as_dict()},
                "fixed": self.fixed,
                "grid": {k: v.tolist() for k, v in self.grid.items()},
                "samples": {k: v.tolist() for k, v in self.samples.items()},
                "options": jsonable(self.options, annotate=False), "chunk": self.chunk}

    @property
    def fingerprint(self) -> str:
        """SHA-256 of :meth:`canonical`: equal for sweeps with equal results."""
        text = dumps(self.canonical(), indent=None, sort_keys=True, annotate=False)
        return hashlib.sha256(text.encode()).hexdigest()


def load_spec(path: str | Path) -> SweepSpec:
    """Read and validate a sweep file; any problem is one :class:`InputError` line."""
    from shimmylab._inputs import read_text

    path = Path(path)
    text = read_text(path, "SPEC", "a sweep definition (TOML file)")
    return parse_spec(text, base=path.parent, name=str(path))


def parse_spec(text: str, *, base: Path | None = None, name: str = "SPEC") -> SweepSpec:
    """Validate the TOML text of a sweep (see the module docstring for the format).

    Parameters
    ----------
    text
        TOML source.
    base
        Folder that a relative ``gear`` path is taken from (default: the working folder).
    name
        How the file is called in error messages.
    """
    from shimmylab._inputs import parse_toml
    from shimmylab.model import get_model
    from shimmylab.sweep.analyses import ANALYSES

    data = parse_toml(text, "SPEC", name, "a sweep definition")
    unknown = sorted(set(data) - set(TABLES))
    if unknown:
        names = ", ".join(f"[{t}]" for t in TABLES)
        raise InputError(f"[{unknown[0]}]", "table", f"one of {names}")
    for table in TABLES:
        if table in data and not isinstance(data[table], dict):
            raise InputError(table, data[table], f"a TOML table [{table}]")
    head = data.get("sweep", {})
    for key in head:
        if key not in SWEEP_KEYS:
            raise InputError(f"sweep.{key}", head[key], f"one of the keys {', '.join(SWEEP_KEYS)}")
    if "analysis" not in head:
        raise InputError("sweep.analysis", None, f"required: one of {', '.join(ANALYSES)}")
    analysis = ANALYSES.get(head["analysis"]) if isinstance(head["analysis"], str) else None
    if analysis is None:
        raise InputError("sweep.analysis", head["analysis"], f"one of {', '.join(ANALYSES)}")
    model_name = head.get("model", "thota2009")
    try:
        model = get_model(model_name)
    except InputError as err:
        raise InputError("sweep.model", model_name, err.allowed) from None
    gear = _gear(head.get("gear"), base, model)
    if head.get("gear") is not None:  # the gear file's model, with the laws it picks
        named = model
        model = gear.for_model()
        if "model" in head and type(named) is not type(model):
            raise InputError("sweep.model", model_name, f"the model of the gear file, "
                             f"{model.label} (model = {gear.model!r}), or no sweep.model")
    chunk = _integer(head.get("chunk", DEFAULT_CHUNK), "sweep.chunk", 1, 100_000)
    seed = _integer(head.get("seed", 0), "sweep.seed", 0, 2**63 - 1)

    specs: dict[str, ParamSpec] = {**model.param_specs, **OPERATING_SPECS,
                                   **analysis.inputs}
    seen: dict[str, str] = {}

    def spec_of(key: str, table: str) -> ParamSpec:
        if key not in specs:
            raise InputError(f"{table}.{key}", "name", "a gear parameter, V, Fz or an input of "
                             f"the {analysis.name} analysis: {', '.join(specs)}")
        if key in seen:
            raise InputError(f"{table}.{key}", "name", f"given once only (also in [{seen[key]}])")
        seen[key] = table
        return specs[key]

    fixed = {k: spec_of(k, "fixed").check(v) if not isinstance(v, dict | list) else
             _not_scalar(f"fixed.{k}", v) for k, v in data.get("fixed", {}).items()}
    # the size of the sweep is checked from the counts alone, before any axis is built
    axes = {k: _axis_count(spec_of(k, "grid"), v, f"grid.{k}")
            for k, v in data.get("grid", {}).items()}
    sample = dict(data.get("sample", {}))
    n_samples = _integer(sample.pop("n", 0), "sample.n", 1, MAX_POINTS) if sample or \
        "n" in data.get("sample", {}) else 0
    if n_samples and not sample:
        raise InputError("[sample]", f"n = {n_samples}", "at least one sampled parameter")
    counts = {k: a[0] for k, a in axes.items()} | ({"sample": n_samples} if n_samples else {})
    total = math.prod(counts.values())
    if total > MAX_POINTS:
        product = " × ".join(f"{k} {n}" for k, n in counts.items())
        raise InputError("SPEC", DisplayValue(f"{total} points ({product})"),
                         f"at most {MAX_POINTS} points in a sweep")
    if -(-total // chunk) > MAX_CHUNKS:
        raise InputError("sweep.chunk", chunk, f"at least {-(-total // MAX_CHUNKS)} points per "
                         f"chunk for {total} points (at most {MAX_CHUNKS} chunks, one "
                         "checkpoint file each)")
    grid = {k: _axis(specs[k], a, f"grid.{k}") for k, a in axes.items()}
    nominal = {**gear.as_dict(), **fixed}
    rng = np.random.default_rng(seed)
    samples: dict[str, np.ndarray] = {}
    dists: dict[str, dict[str, Any]] = {}
    for key, dist in sample.items():
        ps = spec_of(key, "sample")
        dists[key], draw = _distribution(ps, dist, nominal.get(key), f"sample.{key}")
        with np.errstate(over="ignore", invalid="ignore"):
            samples[key] = draw(rng, n_samples)
        if not np.all(np.isfinite(samples[key])):
            raise InputError(f"sample.{key}", dist, "a distribution whose samples are finite "
                             "numbers (its spread is too large)")
    missing = [k for k in analysis.needs if k not in seen]
    if missing:
        raise InputError(missing[0], None, f"required by the {analysis.name} analysis: give it "
                         "in [fixed], [grid] or [sample]")
    options = analysis.check_options(data.get("options", {}), model)
    from shimmylab.model import model_spec

    spec = SweepSpec(analysis=analysis.name, model=model.name, gear=gear, fixed=fixed, grid=grid,
                     samples=samples, distributions=dists, n_samples=n_samples, options=options,
                     seed=seed, chunk=chunk, source=text,
                     units={k: specs[k].unit for k in seen}, model_spec=model_spec(model))
    if spec.n_points > MAX_POINTS:
        raise InputError("SPEC", f"{spec.n_points} points", f"at most {MAX_POINTS} points")
    return spec


def _not_scalar(name: str, value: Any) -> float:
    raise InputError(name, value, "one value (number or string with a unit); "
                     "ranges go in [grid], distributions in [sample]")


def _integer(value: Any, name: str, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise InputError(name, value, f"an integer in [{low}, {high}]")
    return value


def _gear(value: Any, base: Path | None, model: Any) -> Gear:
    if value is None:
        from shimmylab.model.params import default_gear

        return default_gear(model)
    if not isinstance(value, str):
        raise InputError("sweep.gear", value, "a path to a gear TOML file")
    from shimmylab.io.gearfile import load_gear

    path = Path(value)
    if not path.is_absolute() and base is not None:
        path = base / path
    return load_gear(path)


def _axis_count(ps: ParamSpec, value: Any, name: str) -> tuple[int, Any]:
    """(number of points, what :func:`_axis` builds them from), read without building."""
    if isinstance(value, str):
        fields = value.split(":")
        if len(fields) == 3 and fields[2].strip().lstrip("+").isdigit():
            digits = fields[2].strip().lstrip("+").lstrip("0") or "0"
            if len(digits) > 12 or int(digits) > MAX_POINTS:
                raise InputError(name, value if len(value) <= 80 else DisplayValue(
                    f"{value[:60]!r}... ({len(value)} characters)"),
                    f"{digits if len(digits) <= 12 else 'more than 10^12'} points; at most "
                    f"{MAX_POINTS} points along an axis and in a sweep")
        start, stop, num = parse_range(value, ps.unit, name, max_num=MAX_POINTS)
        if num is None:
            raise InputError(name, value, "a range with a number of points, start:stop:num")
        return num, (start, stop, num, value)
    if isinstance(value, list) and value:
        if len(value) > MAX_POINTS:
            raise InputError(name, DisplayValue(f"a list of {len(value)} values"),
                             f"at most {MAX_POINTS} points along an axis and in a sweep")
        return len(value), value
    raise InputError(name, value, "a range 'start:stop:num' or a non-empty list of values")


def _axis(ps: ParamSpec, axis: tuple[int, Any], name: str) -> np.ndarray:
    """The values of an axis counted by :func:`_axis_count` (SI, checked, distinct)."""
    _, given = axis
    if isinstance(given, tuple):
        start, stop, num, shown = given
        values = np.linspace(start, stop, num)
        distinct = bool(np.all(np.diff(values) > 0))
    else:
        values, shown = np.array([parse_quantity(v, ps.unit, name) for v in given]), given
        distinct = np.unique(values).size == values.size
    bad = np.flatnonzero(~ps._in_bounds(values))
    if bad.size:
        raise InputError(name, DisplayValue(ps.describe(float(values[bad[0]]))), ps.allowed())
    if not distinct:
        raise InputError(name, shown, "distinct values")
    return values


def _distribution(ps: ParamSpec, dist: Any, nominal: float | None, name: str
                  ) -> tuple[dict[str, Any], Any]:
    """The distribution of one sampled parameter and a function ``draw(rng, n)``."""
    if not isinstance(dist, dict) or "dist" not in dist:
        raise InputError(name, dist, "a table like { dist = \"uniform\", rel = 0.2 }; dist is "
                         f"one of {', '.join(DISTRIBUTIONS)}")
    kind = dist["dist"]
    allowed = {"uniform": ({"low", "high", "rel"}), "normal": {"mean", "std", "rel_std"},
               "lognormal": {"median", "sigma"}, "triangular": {"low", "mode", "high", "rel"}}
    if kind not in allowed:
        raise InputError(f"{name}.dist", kind, f"one of {', '.join(DISTRIBUTIONS)}")
    extra = sorted(set(dist) - allowed[kind] - {"dist"})
    if extra:
        raise InputError(f"{name}.{extra[0]}", dist[extra[0]],
                         f"a key of the {kind} distribution: {', '.join(sorted(allowed[kind]))}")

    def number(key: str, unit: str = ps.unit) -> float:
        return parse_quantity(dist[key], unit, f"{name}.{key}")

    def centre(key: str) -> float:
        if key in dist:
            return number(key)
        if nominal is None:
            raise InputError(f"{name}.{key}", None, "required: the parameter has no nominal "
                             "value (give it here or in [fixed])")
        return float(nominal)

    def positive(key: str, unit: str) -> float:
        v = number(key, unit)
        if not v > 0:
            raise InputError(f"{name}.{key}", dist[key], "a value > 0")
        return v

    record: dict[str, Any] = {"dist": kind}
    if kind in ("uniform", "triangular"):
        if "rel" in dist:
            if "low" in dist or "high" in dist:
                raise InputError(f"{name}.rel", dist["rel"], "either rel or low and high")
            rel, mid = positive("rel", ""), centre("mode" if kind == "triangular" else "low")
            low, high = mid - rel * abs(mid), mid + rel * abs(mid)
        else:
            if "low" not in dist or "high" not in dist:
                raise InputError(name, dist, "low and high, or rel")
            low, high = number("low"), number("high")
        if not low < high:
            raise InputError(f"{name}.high", dist.get("high", high), f"above low = {low:g}")
        if not math.isfinite(high - low):
            raise InputError(name, dist, "low and high less than 1.8e308 apart (the width of "
                             "the range must be a finite number)")
        record.update(low=low, high=high)
        if kind == "uniform":
            return record, lambda rng, n: rng.uniform(low, high, n)
        mode = centre("mode")
        if not low <= mode <= high:
            raise InputError(f"{name}.mode", mode, f"in [{low:g}, {high:g}]")
        record["mode"] = mode
        return record, lambda rng, n: rng.triangular(low, mode, high, n)
    if kind == "normal":
        mean = centre("mean")
        if ("std" in dist) == ("rel_std" in dist):
            raise InputError(name, dist, "exactly one of std and rel_std")
        std = positive("std", ps.unit) if "std" in dist else positive("rel_std", "") * abs(mean)
        record.update(mean=mean, std=std)
        return record, lambda rng, n: rng.normal(mean, std, n)
    median = centre("median")
    if not median > 0:
        raise InputError(f"{name}.median", median, "a value > 0 for a lognormal distribution")
    sigma = positive("sigma", "")
    record.update(median=median, sigma=sigma)
    return record, lambda rng, n: median * np.exp(rng.normal(0.0, sigma, n))
