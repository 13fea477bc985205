"""Write a shimmylab model as an AUTO-07p problem, for the comparison in benchmarks/README.md.

    python benchmarks/auto07p.py OUT_DIR [--model thota2009] [--Fz 500e3] [--V 0.5:180]
                                         [--ntst 40]

Writes three files into OUT_DIR (created if missing, existing files of these names are
replaced only if this script wrote them):

* ``shimmy.f90``: the equations file — FUNC with f, ∂f/∂u and ∂f/∂PAR (AUTO's JAC = 1) and
  STPNT at the straight-rolling equilibrium at the window's lower speed;
* ``c.shimmy``: the constants (NDIM, NTST, NCOL, the speed window as user stops, …);
* ``shimmy.auto``: the AUTO-07p Python script that runs the equilibrium branch in V with its
  Hopf points, then the orbit branch from the first Hopf point, and prints the run time and
  the special points.

V is PAR(1) and Fz is PAR(2) (both are in DFDP); the model's other parameters are the gear's
values, written as numbers.  AUTO keeps PAR(11) for the period of orbits.  The Fortran is
printed by sympy's ``fcode`` from the same symbolic equations shimmylab compiles (a
Piecewise becomes ``merge``), so both programs solve the same model.
"""

from __future__ import annotations

import argparse
from pathlib import Path

MARK = "! written by shimmylab's benchmarks/auto07p.py"


def fortran(expr: object, target: str) -> str:
    """``target = expr`` as free-form Fortran 95 in double precision (sympy's printer, which
    also breaks long lines); π as a number, and the branches of a Piecewise (``merge``) as
    reals, since ``merge`` needs both of one type."""
    import re

    import sympy as sp

    e = sp.sympify(expr).xreplace({sp.pi: sp.Float(sp.pi.evalf(20), 20)})
    e = e.replace(lambda a: isinstance(a, sp.Piecewise),
                  lambda a: sp.Piecewise(*[(sp.Float(v) if v.is_Number else v, c)
                                           for v, c in a.args]))
    text = str(sp.fcode(e, assign_to=target, source_format="free", standard=95))
    text = re.sub(r"\b(U|PAR)(\d+)\b", r"\1(\2)", text)  # U1 → U(1), PAR1 → PAR(1)
    return "\n".join("  " + line for line in text.splitlines())


def equations_file(model_name: str, Fz: float, V0: float) -> tuple[str, int, list[str]]:
    """(the text of the equations file, the state dimension, the state names)."""
    import sympy as sp

    from shimmylab.model import get_model
    from shimmylab.model.params import preset

    model = get_model(model_name)
    gear = preset("thota2009")
    u = sp.symbols(f"U1:{model.n_states + 1}", real=True)
    par_v, par_fz = sp.symbols("PAR1 PAR2", real=True)
    values = model.param_vector(gear, V0, Fz)
    p: dict[str, sp.Expr] = {}
    for i, name in enumerate(model.parameters):
        p[name] = {"V": par_v, "Fz": par_fz}.get(name, sp.Float(float(values[i]), 17))
    f = [sp.sympify(e) for e in model.equations(list(u), p)]
    n = len(f)
    x0 = model.straight_rolling(values)

    lines = [MARK, f"! model {model.name}, gear thota2009 (Table 1); PAR(1) = V m/s, "
             "PAR(2) = Fz N", "",
             "SUBROUTINE FUNC(NDIM,U,ICP,PAR,IJAC,F,DFDU,DFDP)",
             "  IMPLICIT NONE",
             "  INTEGER, INTENT(IN) :: NDIM, ICP(*), IJAC",
             "  DOUBLE PRECISION, INTENT(IN) :: U(NDIM), PAR(*)",
             "  DOUBLE PRECISION, INTENT(OUT) :: F(NDIM)",
             "  DOUBLE PRECISION, INTENT(INOUT) :: DFDU(NDIM,NDIM), DFDP(NDIM,*)"]
    lines += [fortran(e, f"F({i + 1})") for i, e in enumerate(f)]
    lines.append("  IF (IJAC == 0) RETURN")
    lines += [fortran(sp.diff(f[i], u[j]), f"DFDU({i + 1},{j + 1})")
              for i in range(n) for j in range(n)]
    lines.append("  IF (IJAC == 1) RETURN")
    lines += [fortran(sp.diff(f[i], q), f"DFDP({i + 1},{k + 1})")
              for i in range(n) for k, q in enumerate((par_v, par_fz))]
    lines += ["END SUBROUTINE FUNC", "",
              "SUBROUTINE STPNT(NDIM,U,PAR,T)",
              "  IMPLICIT NONE",
              "  INTEGER, INTENT(IN) :: NDIM",
              "  DOUBLE PRECISION, INTENT(INOUT) :: U(NDIM), PAR(*)",
              "  DOUBLE PRECISION, INTENT(IN) :: T",
              f"  PAR(1) = {V0!r}D0",
              f"  PAR(2) = {Fz!r}D0"]
    lines += [f"  U({i + 1}) = {float(v)!r}D0" for i, v in enumerate(x0)]
    lines += ["END SUBROUTINE STPNT", ""]
    for name in ("BCND", "ICND", "FOPT", "PVLS"):
        lines += [f"SUBROUTINE {name}", f"END SUBROUTINE {name}", ""]
    return "\n".join(lines), n, [s.name for s in model.states]


def constants_file(n: int, states: list[str], V: tuple[float, float], ntst: int) -> str:
    names = ", ".join(f"{i + 1}: '{s}'" for i, s in enumerate(states))
    return "\n".join([
        MARK.replace("!", "#"),
        "e = 'shimmy'",
        f"unames = {{{names}}}",
        "parnames = {1: 'V', 2: 'Fz', 11: 'period'}",
        f"NDIM = {n}, IPS = 1, IRS = 0, ILP = 1",
        "ICP = ['V']",
        f"NTST = {ntst}, NCOL = 4, IAD = 3, ISP = 2, ISW = 1, IPLT = 0, NBC = 0, NINT = 0",
        "NMX = 3000, NPR = 3000, MXBF = 0, IID = 0, ITMX = 8, ITNW = 7, NWTN = 3, JAC = 1",
        "EPSL = 1e-08, EPSU = 1e-08, EPSS = 1e-06",
        "DS = 0.01, DSMIN = 1e-08, DSMAX = 2.0, IADS = 1",
        f"UZSTOP = {{'V': [{V[0]!r}, {V[1]!r}]}}",
        "",
    ])


def script_file() -> str:
    return "\n".join([
        MARK.replace("!", "#"),
        "# Run with AUTO-07p's Python interface:  auto shimmy.auto",
        "import time",
        "t0 = time.perf_counter()",
        "eq = run('shimmy')",
        "hb = eq('HB')",
        "t1 = time.perf_counter()",
        "po = run(hb[0], IPS=2, ICP=['V', 'period'], ISP=2) if hb else None",
        "t2 = time.perf_counter()",
        "print('equilibria: %d points, %d Hopf points, %.3f s' % (len(eq), len(hb), t1 - t0))",
        "if po is not None:",
        "    print('orbits: %d points, %.3f s, %.2f ms per point'",
        "          % (len(po), t2 - t1, 1e3 * (t2 - t1) / max(len(po), 1)))",
        "    for label in ('LP', 'TR', 'PD', 'BP'):",
        "        for sp in po(label):",
        "            print('  %s V = %.6f m/s' % (label, sp['V']))",
        "for sp in hb:",
        "    print('  HB V = %.6f m/s' % sp['V'])",
        "",
    ])


def refuse_foreign(out: Path, names: list[str]) -> None:
    """Stop (before anything is written) if one of ``names`` exists in ``out`` and was not
    written by this script."""
    for name in names:
        path = out / name
        if path.exists() and MARK.lstrip("!# ") not in path.read_text(errors="replace"):
            raise SystemExit(f"error: {name} exists in OUT_DIR and was not written by this "
                             "script; choose another OUT_DIR")


def write(out: Path, name: str, text: str) -> None:
    """Write ``out/name`` atomically (shimmylab's own writer: a temporary file beside it,
    flushed and renamed)."""
    from shimmylab._files import atomic_write

    atomic_write(out / name, lambda tmp: tmp.write_text(text), "OUT_DIR")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--model", default="thota2009")
    parser.add_argument("--Fz", type=float, default=500e3, help="vertical force, N")
    parser.add_argument("--V", default="0.5:180", help="speed window lo:hi, m/s")
    parser.add_argument("--ntst", type=int, default=40)
    args = parser.parse_args(argv)
    try:
        lo, hi = (float(v) for v in args.V.split(":"))
    except ValueError:
        raise SystemExit(f"error: --V {args.V!r}: expected lo:hi in m/s, e.g. 0.5:180") from None
    if not 0 < lo < hi:
        raise SystemExit(f"error: --V {args.V!r}: expected 0 < lo < hi")
    if not 2 <= args.ntst <= 10_000:
        raise SystemExit(f"error: --ntst {args.ntst}: expected an integer from 2 to 10000")
    args.out.mkdir(parents=True, exist_ok=True)
    refuse_foreign(args.out, ["shimmy.f90", "c.shimmy", "shimmy.auto"])
    text, n, states = equations_file(args.model, args.Fz, lo)
    write(args.out, "shimmy.f90", text)
    write(args.out, "c.shimmy", constants_file(n, states, (lo, hi), args.ntst))
    write(args.out, "shimmy.auto", script_file())
    print(f"wrote shimmy.f90, c.shimmy, shimmy.auto ({args.model}, Fz = {args.Fz:g} N, "
          f"V {lo:g}-{hi:g} m/s, NTST = {args.ntst})")


if __name__ == "__main__":
    main()
