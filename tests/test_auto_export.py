"""The AUTO-07p export of benchmarks/auto07p.py: its Fortran evaluates to the model's f and
∂f/∂u (read back by a small Fortran-expression reader), and it never replaces a file it did
not write."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import numpy as np
import pytest

from shimmylab.model.params import preset
from shimmylab.model.thota2009 import Thota2009

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "auto07p.py"


def _script():  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location("auto07p_export", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _assignments(text: str) -> dict[str, str]:
    """``NAME(i[,j]) = expression`` of the Fortran text, continuation lines joined, as
    Python expressions (d-exponents, merge, <=)."""
    joined = re.sub(r"&\s*\n\s*", "", text)
    out = {}
    for line in joined.splitlines():
        m = re.match(r"\s*((?:F|DFDU|DFDP)\([\d,]+\))\s*=\s*(.+)$", line)
        if m:
            expr = re.sub(r"(\d)[dD]([+-]?\d+)", r"\1e\2", m.group(2))
            out[m.group(1).replace(" ", "")] = expr
    return out


def _evaluate(expr: str, u: np.ndarray, par: np.ndarray) -> float:
    names = {"sin": np.sin, "cos": np.cos, "tan": np.tan, "atan": np.arctan, "abs": abs,
             "exp": np.exp, "sqrt": np.sqrt, "log": np.log, "tanh": np.tanh,
             "merge": lambda a, b, c: a if c else b,
             "U": lambda i: u[i - 1], "PAR": lambda i: par[i - 1]}
    return float(eval(expr, {"__builtins__": {}}, names))  # noqa: S307 (our own output)


def test_the_exported_equations_are_the_models(tmp_path: Path) -> None:
    module = _script()
    module.main([str(tmp_path), "--Fz", "500e3", "--V", "0.5:180"])
    text = (tmp_path / "shimmy.f90").read_text()
    found = _assignments(text)
    model, gear = Thota2009(), preset("thota2009")
    c = model.compiled()
    n = model.n_states
    assert sum(k.startswith("F(") for k in found) == n
    assert sum(k.startswith("DFDU(") for k in found) == n * n
    rng = np.random.default_rng(3)
    for V, Fz in ((7.5, 500e3), (120.0, 150e3)):
        p = model.param_vector(gear, V, Fz)
        for scale in (0.01, 0.3):  # inside and outside the tyre's sliding limit
            x = rng.normal(scale=scale, size=n)
            f, jac = c.rhs(x, p), c.jac(x, p)
            par = np.array([V, Fz])
            got_f = [_evaluate(found[f"F({i + 1})"], x, par) for i in range(n)]
            got_j = [[_evaluate(found[f"DFDU({i + 1},{j + 1})"], x, par) for j in range(n)]
                     for i in range(n)]
            np.testing.assert_allclose(got_f, f, rtol=1e-12, atol=1e-12 * np.abs(f).max())
            np.testing.assert_allclose(got_j, jac, rtol=1e-12, atol=1e-12 * np.abs(jac).max())
    constants = (tmp_path / "c.shimmy").read_text()
    assert f"NDIM = {n}," in constants and "NTST = 40," in constants
    assert "UZSTOP = {'V': [0.5, 180.0]}" in constants


def test_the_export_refuses_to_replace_a_foreign_file(tmp_path: Path) -> None:
    (tmp_path / "c.shimmy").write_text("a user's own constants\n")
    with pytest.raises(SystemExit, match="was not written by this script"):
        _script().main([str(tmp_path)])
    assert (tmp_path / "c.shimmy").read_text() == "a user's own constants\n"
    assert not (tmp_path / "shimmy.f90").exists()  # nothing written before the refusal
