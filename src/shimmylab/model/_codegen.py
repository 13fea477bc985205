"""Generate numerical code from a model's symbolic equations.

From the expressions of :meth:`Model.equations` sympy derives

=========  ===============================  =========================
function   meaning                          shape (after batch dims)
=========  ===============================  =========================
``rhs``    f(x, p)                          (n,)
``jac``    ∂f_i/∂x_j                        (n, n)
``jac_p``  ∂f_i/∂p_k                        (n, m)
``d2``     ∂²f_i/∂x_j∂x_k                   (n, n, n)
``d3``     ∂³f_i/∂x_j∂x_k∂x_l               (n, n, n, n)
``jac_xp`` ∂²f_i/∂x_j∂p_k                   (n, n, m)
=========  ===============================  =========================

and prints each twice: as numpy code that broadcasts over leading dimensions of ``x`` (…, n)
and ``p`` (…, m), and as scalar numba kernels ``<name>_k(t, x, p, out)`` writing into ``out``
(for the integrator and for Newton solves).  Common subexpressions are shared within each
function.  The module is written to the cache folder once per version of the model's source.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache, cached_property
from types import ModuleType
from typing import TYPE_CHECKING

import numpy as np

from shimmylab._cache import load_keyed

if TYPE_CHECKING:
    import sympy as sp

    from shimmylab.model.base import Model

FUNCTIONS = ("rhs", "jac", "jac_p", "d2", "d3", "jac_xp")
_GENERATOR_VERSION = "5"


@dataclass(frozen=True)
class CompiledModel:
    """Numerical functions generated for a model.

    The numpy functions broadcast: ``x`` has shape ``(..., n)`` and ``p`` shape ``(..., m)``;
    the result has the broadcast batch shape followed by the shapes in the module docstring.
    :attr:`kernels` holds the scalar numba kernels (``rhs_k``, ``jac_k``, ...) and
    ``kernel_module`` the name of their generated module, for compiled integrators.
    """

    model: Model
    module: ModuleType
    load_kernels: Callable[[], ModuleType] | None = None

    @property
    def kernels(self) -> ModuleType:
        """The module of the scalar numba kernels (loaded, and numba with it, on first use;
        the numpy functions of :attr:`module` never need numba)."""
        return self.load_kernels() if self.load_kernels is not None else self.module

    @cached_property
    def fast(self) -> KernelFunctions:
        """The same functions evaluated by the numba kernels (for x of shape (n,) or (k, n)
        and one parameter vector): a single point costs about a microsecond instead of the
        tens of microseconds of the numpy functions (loads numba on first use)."""
        return KernelFunctions(self)

    @property
    def kernel_module(self) -> str:
        return self.kernels.__name__

    def rhs(self, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        """f(x, p), shape (..., n)."""
        return self.module.rhs(x, p)

    def jac(self, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        """∂f/∂x, shape (..., n, n)."""
        return self.module.jac(x, p)

    def jac_p(self, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        """∂f/∂p, shape (..., n, m), columns in the order of ``model.parameters``."""
        return self.module.jac_p(x, p)

    def d2(self, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        """∂²f/∂x², shape (..., n, n, n), symmetric in the last two axes."""
        return self.module.d2(x, p)

    def d3(self, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        """∂³f/∂x³, shape (..., n, n, n, n), symmetric in the last three axes."""
        return self.module.d3(x, p)

    def jac_xp(self, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        """∂²f/∂x∂p, shape (..., n, n, m)."""
        return self.module.jac_xp(x, p)

    def switching(self, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        """Switching functions g (..., r): f is smooth where no g changes sign (r ≥ 1; a
        model without kinks has the single function g = 0)."""
        return self.module.switching(x, p)

    @property
    def smooth(self) -> bool:
        """True if the model's vector field has no kinks."""
        return bool(getattr(self.module, "SMOOTH", False))

    def outputs(self, x: np.ndarray, p: np.ndarray) -> dict[str, np.ndarray]:
        """Derived outputs by name, each of the broadcast batch shape."""
        values = self.module.outputs(x, p)
        return {q.name: values[..., i] for i, q in enumerate(self.model.outputs)}


class KernelFunctions:
    """A compiled model's functions (``rhs``, ``jac``, ``jac_p``, ``d2``, ``d3``,
    ``jac_xp``, ``switching``) evaluated by its numba kernels, with the
    signatures of :class:`CompiledModel`'s: for ``x`` of shape (n,) or (k, n) and ``p`` of
    shape (m,) they loop the scalar kernel over the rows of x; other shapes (a batch of
    parameter vectors) go to the broadcasting numpy functions."""

    def __init__(self, compiled: CompiledModel) -> None:
        self._compiled = compiled
        kernels = compiled.kernels
        model = compiled.model
        n, m = model.n_states, model.n_params
        with np.errstate(all="ignore"):  # (only the number of functions is wanted)
            r = int(np.asarray(compiled.switching(np.zeros(n), np.ones(m))).shape[-1])
        self._shapes = {"rhs": (n,), "jac": (n, n), "jac_p": (n, m), "d2": (n, n, n),
                        "d3": (n, n, n, n), "jac_xp": (n, n, m), "switching": (r,)}
        self._n = n
        self._batch = {name: getattr(kernels, f"{name}_b") for name in self._shapes}
        self.model = model
        self.smooth = compiled.smooth

    def _call(self, name: str, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        if (type(x) is np.ndarray and type(p) is np.ndarray and x.ndim == 2 and p.ndim == 1
                and x.dtype == np.float64 and p.dtype == np.float64
                and x.shape[1] == self._n and x.flags.c_contiguous and p.flags.c_contiguous):
            out = np.empty((x.shape[0],) + self._shapes[name])  # (the common case, quickly)
            self._batch[name](x, p, out)
            return out
        x = np.asarray(x, dtype=float)
        p = np.asarray(p, dtype=float)
        if p.ndim != 1 or x.ndim not in (1, 2) or x.shape[-1] != self._n:
            return np.asarray(getattr(self._compiled, name)(x, p))
        rows = np.ascontiguousarray(x.reshape(-1, self._n))
        out = np.empty((rows.shape[0],) + self._shapes[name])
        self._batch[name](rows, np.ascontiguousarray(p), out)
        return out.reshape(x.shape[:-1] + self._shapes[name])

    def rhs(self, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        return self._call("rhs", x, p)

    def jac(self, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        return self._call("jac", x, p)

    def jac_p(self, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        return self._call("jac_p", x, p)

    def d2(self, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        return self._call("d2", x, p)

    def d3(self, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        return self._call("d3", x, p)

    def jac_xp(self, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        return self._call("jac_xp", x, p)

    def switching(self, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        return self._call("switching", x, p)


def model_key(model: Model) -> str:
    """Hash of everything the generated code depends on (sources, versions)."""
    from importlib.metadata import version

    h = hashlib.sha256()
    h.update(f"{_GENERATOR_VERSION}|{type(model).__qualname__}|{model.variant}|"
             f"{version('sympy')}".encode())
    for path in model.source_files():
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


@cache
def _compile_cached(cls: type, variant: tuple[tuple[str, str], ...] = ()) -> CompiledModel:
    model = cls(**dict(variant))
    key = model_key(model)
    source = cache(lambda: generate_source(model))  # generated at most once, if at all
    module = load_keyed(f"model_{model.ident}", key, lambda: numpy_part(source()))
    kernels = cache(lambda: load_keyed(f"model_{model.ident}_k", key, source))
    return CompiledModel(model, module, kernels)


def numpy_part(source: str) -> str:
    """The generated source without its numba kernels (every ``@njit`` function and the
    numba import): the broadcasting numpy functions, importable without numba."""
    import ast

    lines = source.splitlines(keepends=True)
    drop: set[int] = set()
    for node in ast.parse(source).body:
        if isinstance(node, ast.FunctionDef) and any(
                "njit" in ast.unparse(d) for d in node.decorator_list):
            first = min(d.lineno for d in node.decorator_list)
            drop.update(range(first - 1, node.end_lineno or first))
        elif isinstance(node, ast.ImportFrom) and node.module == "numba":
            drop.update(range(node.lineno - 1, node.end_lineno or node.lineno))
    return "".join(line for i, line in enumerate(lines) if i not in drop)


def compile_model(model: Model) -> CompiledModel:
    """Generated functions of ``model`` (memoised per model class and choice of laws)."""
    return _compile_cached(type(model), model.variant)


# --------------------------------------------------------------------------- generation
def _symbols(model: Model) -> tuple[list[sp.Symbol], dict[str, sp.Symbol]]:
    import sympy as sp

    x = [sp.Symbol(f"x_{s.name}", real=True) for s in model.states]
    p = {name: sp.Symbol(f"p_{name}", real=True) for name in model.parameters}
    return x, p


def derivatives(model: Model) -> dict[str, sp.Array]:
    """The symbolic arrays of every generated function, plus ``outputs``."""
    import sympy as sp

    x, p = _symbols(model)
    pv = [p[k] for k in model.parameters]
    f = sp.Array(model.equations(x, p))
    fx = sp.derive_by_array(f, x).transpose()  # (n, n): [i, j] = ∂f_i/∂x_j
    fp = sp.derive_by_array(f, pv).transpose()
    n = len(x)
    d2 = sp.Array([[[sp.diff(f[i], x[j], x[k]) for k in range(n)] for j in range(n)]
                   for i in range(n)])
    d3 = sp.Array([[[[sp.diff(d2[i, j, k], x[m]) for m in range(n)] for k in range(n)]
                    for j in range(n)] for i in range(n)])
    fxp = sp.Array([[[sp.diff(fx[i, j], q) for q in pv] for j in range(n)] for i in range(n)])
    out_exprs = model.output_expressions(x, p)
    outputs = sp.Array([out_exprs[q.name] for q in model.outputs])
    return {"rhs": f, "jac": fx, "jac_p": fp, "d2": d2, "d3": d3, "jac_xp": fxp,
            "outputs": outputs, "switching": sp.Array(switching_functions(list(f)) or [0])}


def switching_functions(exprs: list[sp.Expr]) -> list[sp.Expr]:
    """g(x, p) whose zero sets are where the vector field is not smooth: for every condition
    ``a <= b`` (or ``<``, ``>=``, ``>``) of a Piecewise in ``exprs``, g = b − a (or a − b)."""
    import sympy as sp

    found: list[sp.Expr] = []
    for e in exprs:  # atoms() is a set: sorted, so the order never depends on hashing
        for pw in sorted(e.atoms(sp.Piecewise), key=sp.default_sort_key):
            for _, cond in pw.args:
                if isinstance(cond, sp.core.relational.Relational):
                    g = (cond.rhs - cond.lhs) if isinstance(cond, sp.LessThan | sp.StrictLessThan) \
                        else (cond.lhs - cond.rhs)
                    if g not in found:
                        found.append(g)
    return found


def _printers() -> tuple[object, object]:
    from sympy.printing.numpy import NumPyPrinter
    from sympy.printing.pycode import PythonCodePrinter

    class _Numpy(NumPyPrinter):
        def _print_Piecewise(self, expr: sp.Piecewise) -> str:
            *pieces, (last, _) = expr.args
            text = self._print(last)
            for value, cond in reversed(pieces):
                text = (f"numpy.where({self._print(cond)}, {self._print(value)}, {text})")
            return text

    return _Numpy(), PythonCodePrinter()


def _body(model: Model, exprs: sp.Array, printer: object, batch: bool) -> tuple[list[str], list]:
    import sympy as sp

    x, p = _symbols(model)
    flat = list(exprs.reshape(len(exprs)) if exprs.rank() > 1 else exprs)
    nonzero = [(i, e) for i, e in enumerate(flat) if e != 0]
    repl, reduced = sp.cse([e for _, e in nonzero], symbols=sp.numbered_symbols("c"),
                           optimizations="basic")
    used = set().union(*(e.free_symbols for e in flat)) if flat else set()
    for _, r in repl:
        used |= r.free_symbols
    lines = []
    ix = "..., " if batch else ""
    for i, s in enumerate(x):
        if s in used:
            lines.append(f"{s} = x[{ix}{i}]")
    for k, name in enumerate(model.parameters):
        if p[name] in used:
            lines.append(f"{p[name]} = p[{ix}{k}]")
    for sym, r in repl:
        lines.append(f"{sym} = {printer.doprint(r)}")  # type: ignore[attr-defined]
    entries = [(idx, printer.doprint(r)) for (idx, _), r in zip(nonzero, reduced, strict=True)]  # type: ignore[attr-defined]
    return lines, entries


def hoist_parameters(exprs: list[sp.Expr], params: list[sp.Symbol]
                     ) -> tuple[list[sp.Expr], list[tuple[sp.Symbol, sp.Expr]]]:
    """Replace every sub-expression that depends on parameters only by a new symbol.

    Within sums and products the parameter-only terms or factors are grouped into one
    symbol.  Returns the rewritten expressions and the ``(symbol, expression)`` pairs, which
    are evaluated once per parameter vector instead of once per right-hand-side call.
    """
    import sympy as sp

    pset = set(params)
    table: dict[sp.Expr, sp.Symbol] = {}

    def name(e: sp.Expr) -> sp.Expr:
        if e.is_Atom or not e.free_symbols:
            return e
        if e not in table:
            table[e] = sp.Symbol(f"q_{len(table)}", real=True)
        return table[e]

    def visit(e: sp.Basic) -> sp.Basic:
        if e.is_Atom or not e.free_symbols:
            return e
        # only expressions are named: a (value, condition) pair of a Piecewise or a
        # condition stays in place even if it depends on parameters only
        if e.free_symbols <= pset and isinstance(e, sp.Expr):
            return name(e)
        if isinstance(e, sp.Add | sp.Mul):
            fixed = [a for a in e.args if a.free_symbols <= pset]
            moving = [visit(a) for a in e.args if not a.free_symbols <= pset]
            if fixed:
                moving.append(name(e.func(*fixed)))
            return e.func(*moving)
        return e.func(*[visit(a) for a in e.args])

    return [visit(e) for e in exprs], [(sym, e) for e, sym in table.items()]


def _fast_rhs_source(model: Model, printer: object, np_printer: object) -> list[str]:
    """``rhs_extend(p) -> q`` (numpy) and the kernel ``rhs_fast_k(t, x, q, out)``, which reads
    the parameters and the hoisted parameter-only sub-expressions from ``q``."""
    import sympy as sp

    x, p = _symbols(model)
    pv = [p[k] for k in model.parameters]
    exprs, hoisted = hoist_parameters(list(model.equations(x, p)), pv)
    m = len(pv)
    lines = ["def rhs_extend(p):",
             '    """Parameter vector extended by the hoisted sub-expressions of the rhs."""',
             "    p = numpy.asarray(p, dtype=float)"]
    lines += [f"    {sym} = p[..., {k}]" for k, sym in enumerate(pv)]
    lines += [f"    {sym} = {np_printer.doprint(e)}" for sym, e in hoisted]  # type: ignore[attr-defined]
    parts = ", ".join(f"numpy.broadcast_to({sym}, p.shape[:-1])" for sym, _ in hoisted)
    lines += [f"    extra = numpy.stack([{parts}], axis=-1)" if hoisted else
              "    extra = numpy.zeros(p.shape[:-1] + (0,))",
              "    return numpy.concatenate([p, extra], axis=-1)", "", ""]
    repl, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("c"), optimizations="basic")
    used: set[sp.Symbol] = set().union(*(e.free_symbols for e in reduced))
    for _, r in repl:
        used |= r.free_symbols
    lines += ["@njit(cache=True)", "def rhs_fast_k(t, x, q, out):"]
    lines += [f"    {s} = x[{i}]" for i, s in enumerate(x) if s in used]
    lines += [f"    {s} = q[{k}]" for k, s in enumerate(pv) if s in used]
    lines += [f"    {sym} = q[{m + k}]" for k, (sym, _) in enumerate(hoisted) if sym in used]
    lines += [f"    {sym} = {printer.doprint(r)}" for sym, r in repl]  # type: ignore[attr-defined]
    lines += [f"    out[{i}] = {printer.doprint(e)}" for i, e in enumerate(reduced)]  # type: ignore[attr-defined]
    return lines + ["", ""]


def _unravel(i: int, shape: tuple[int, ...]) -> str:
    return ", ".join(str(k) for k in np.unravel_index(i, shape))


def generate_source(model: Model) -> str:
    """Python source of the generated module for ``model``."""
    arrays = derivatives(model)
    np_printer, py_printer = _printers()
    out = [
        f'"""Generated by shimmylab from model {model.name!r}; do not edit."""',
        "import math",
        "import numpy",
        "from numba import njit",
        "",
    ]
    out.append(f"SMOOTH = {all(g == 0 for g in arrays['switching'])}")
    out.append("")
    for name, arr in arrays.items():
        shape = tuple(arr.shape)
        # numpy, broadcasting
        lines, entries = _body(model, arr, np_printer, batch=True)
        out.append(f"def {name}(x, p):")
        out.append("    x = numpy.asarray(x, dtype=float)")
        out.append("    p = numpy.asarray(p, dtype=float)")
        out.append("    batch = numpy.broadcast_shapes(x.shape[:-1], p.shape[:-1])")
        out += [f"    {line}" for line in lines]
        out.append(f"    out = numpy.zeros(batch + {shape!r})")
        out += [f"    out[..., {_unravel(i, shape)}] = {e}" for i, e in entries]
        out += ["    return out", ""]
        # scalar numba kernel
        lines, entries = _body(model, arr, py_printer, batch=False)
        out.append("@njit(cache=True)")
        out.append(f"def {name}_k(t, x, p, out):")
        if len(entries) < int(np.prod(shape)):
            out.append("    out[...] = 0.0")
        out += [f"    {line}" for line in lines]
        out += [f"    out[{_unravel(i, shape)}] = {e}" for i, e in entries]
        out += ["", ""]
        # the kernel over the rows of x (k, n) at one parameter vector
        out += ["@njit(cache=True)", f"def {name}_b(x, p, out):",
                "    for i in range(x.shape[0]):", f"        {name}_k(0.0, x[i], p, out[i])",
                "", ""]
    out += _fast_rhs_source(model, py_printer, np_printer)
    return "\n".join(out) + "\n"


# --------------------------------------------------------------------------- scenarios
_SCENARIO_VERSION = "1"


def scenario_source(model: Model, kernel_module: str) -> str:
    """Source of the scenario module of ``model``: ``rhs_extend_k(q)`` and
    ``rhs_scenario_k(t, x, q, out)``, importing ``rhs_fast_k`` from ``kernel_module``.

    ``q`` is the extended vector of ``rhs_extend`` (parameters, then the hoisted
    sub-expressions, ``N_EXTENDED`` entries) followed by a table: its length N, N strictly
    increasing times (s), N values of V (m/s) and N values of Fz (N).  ``rhs_scenario_k``
    interpolates V(t) and Fz(t) linearly (constant outside the table); only if one differs
    from the value in ``q`` does it write both and recompute the hoisted entries in place,
    so a constant table gives exactly the arithmetic of ``rhs_fast_k``.
    """
    _, p = _symbols(model)
    pv = [p[k] for k in model.parameters]
    x, _ = _symbols(model)
    _, hoisted = hoist_parameters(list(model.equations(x, p)), pv)
    _, printer = _printers()
    m, h = len(pv), len(hoisted)
    used: set[sp.Symbol] = set().union(*(e.free_symbols for _, e in hoisted)) if hoisted \
        else set()
    iv, ifz = model.param_index("V"), model.param_index("Fz")
    lines = [f'"""Generated by shimmylab: scenario kernels of model {model.name!r}; '
             'do not edit."""',
             "import math",
             "from numba import njit",
             f"from {kernel_module} import rhs_fast_k",
             "",
             f"N_PARAMS = {m}",
             f"N_EXTENDED = {m + h}",
             f"PARAM_V = {iv}",
             f"PARAM_FZ = {ifz}",
             "",
             "",
             "@njit(cache=True)",
             "def rhs_extend_k(q):",
             '    """Recompute the hoisted entries q[N_PARAMS:N_EXTENDED] from q[:N_PARAMS]."""']
    lines += [f"    {sym} = q[{k}]" for k, sym in enumerate(pv) if sym in used]
    lines += [f"    q[{m + k}] = {printer.doprint(e)}"  # type: ignore[attr-defined]
              for k, (_, e) in enumerate(hoisted)]
    if not hoisted:
        lines.append("    return")
    lines += ["", "",
              "@njit(cache=True)",
              "def rhs_scenario_k(t, x, q, out):",
              '    """rhs_fast_k with V, Fz interpolated from the table after q[:N_EXTENDED]."""',
              f"    n = int(q[{m + h}])",
              f"    it = {m + h + 1}",
              "    iv = it + n",
              "    iz = iv + n",
              "    if t <= q[it]:",
              "        v = q[iv]",
              "        f = q[iz]",
              "    elif t >= q[it + n - 1]:",
              "        v = q[iv + n - 1]",
              "        f = q[iz + n - 1]",
              "    else:",
              "        lo = 0",
              "        hi = n - 1",
              "        while hi - lo > 1:",
              "            mid = (lo + hi) // 2",
              "            if q[it + mid] <= t:",
              "                lo = mid",
              "            else:",
              "                hi = mid",
              "        w = (t - q[it + lo]) / (q[it + hi] - q[it + lo])",
              "        v = q[iv + lo] + w * (q[iv + hi] - q[iv + lo])",
              "        f = q[iz + lo] + w * (q[iz + hi] - q[iz + lo])",
              f"    if v != q[{iv}] or f != q[{ifz}]:",
              f"        q[{iv}] = v",
              f"        q[{ifz}] = f",
              "        rhs_extend_k(q)",
              "    rhs_fast_k(t, x, q, out)",
              ""]
    return "\n".join(lines) + "\n"


@cache
def _scenario_cached(cls: type, variant: tuple[tuple[str, str], ...] = ()) -> ModuleType:
    compiled = _compile_cached(cls, variant)
    model = compiled.model
    h = hashlib.sha256(f"{_SCENARIO_VERSION}|{model_key(model)}".encode()).hexdigest()[:16]
    kernels = compiled.kernel_module  # loaded first: the scenario module imports from it
    return load_keyed(f"scenario_{model.ident}", h, lambda: scenario_source(model, kernels))


def scenario_module(model: Model) -> ModuleType:
    """The generated scenario module of ``model`` (see :func:`scenario_source`); the model
    needs the parameters ``V`` and ``Fz``.  Memoised per model class, cached on disk under a
    key of the model's sources and the scenario generator version."""
    return _scenario_cached(type(model), model.variant)
