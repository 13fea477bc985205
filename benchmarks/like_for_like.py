"""Benchmark: the work of the AUTO-07p comparison (benchmarks/README.md), optionally side by
side with an earlier commit.

    python benchmarks/like_for_like.py [--repeat 3] [--against REV] [--rounds 2] [--json]

Timed in this process, after a warm-up (compiled code loaded), the best and the median of
``--repeat`` runs of each:

* ``eq+orbit 500 kN``: straight rolling in V over 0.5–180 m/s at Fz = 500 kN with its Hopf
  points, and every orbit branch born there to its end, NTST 40, NCOL 4
  (``diagram(..., isolated=False)``); also per orbit point;
* ``eq+orbit 150 kN``: the same at 150 kN;
* ``orbits alone 500 kN``: the orbit branch from the first Hopf point of 500 kN alone
  (``orbit_branch``), per orbit point the figure to hold against AUTO's 2.7 ms, which is
  that of its orbit run;
* ``unreachable 500 kN``: the search for orbit branches no Hopf point of 500 kN reaches
  (``diagram`` with the search, minus the above);
* ``Hopf curves``: every Hopf curve of the default (V, Fz) window with its HH, DH and
  extremal points (``hopf_curves``, the seeding equilibrium branches included);
* ``Ht isola``, ``Hl``: one Hopf curve each from its Hopf point at 500 and 300 kN, in the
  window V 0.5–200 m/s, Fz 10–700 kN (``hopf_curve``).

With ``--against REV`` the same script is run, in turn, ``--rounds`` times each, as a new
process on this tree and on a temporary git worktree of REV (so the baseline is measured in
the same run, on the same machine load), and the ratio of the medians of every row is
printed.  The worktree is removed afterwards.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def measure(repeat: int) -> dict[str, dict[str, float]]:
    from shimmylab.analyses.one_param import diagram, equilibrium_branch, orbit_branch
    from shimmylab.analyses.two_param import hopf_curve, hopf_curves
    from shimmylab.model.params import preset
    from shimmylab.model.thota2009 import Thota2009

    model, gear = Thota2009(), preset("thota2009")
    rows: dict[str, dict[str, float]] = {}

    def timed(name: str, job, points=None) -> list:  # type: ignore[no-untyped-def]
        out = job()  # warm-up
        runs = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            out = job()
            runs.append(time.perf_counter() - t0)
        rows[name] = {"best_s": min(runs), "median_s": statistics.median(runs)}
        if points is not None:
            rows[name].update(points(out))
        return out

    def orbit_points(branches) -> dict[str, float]:  # type: ignore[no-untyped-def]
        orbits = sum(len(b) for b in branches if b.kind == "periodic")
        return {"points": float(sum(len(b) for b in branches)), "orbit_points": float(orbits)}

    for fz in (500e3, 150e3):
        timed(f"eq+orbit {fz / 1e3:g} kN",
              lambda fz=fz: diagram(model, gear, "V", 0.5, 180.0, Fz=fz, ntst=40,
                                    isolated=False), orbit_points)
        row = rows[f"eq+orbit {fz / 1e3:g} kN"]
        row["ms_per_orbit_point"] = 1e3 * row["median_s"] / max(row["orbit_points"], 1.0)
    # the orbit branch alone, from the first Hopf point (AUTO's per-point figure is that
    # of its orbit run, without the equilibria)
    eq = equilibrium_branch(model, gear, "V", 0.5, 180.0, Fz=500e3)
    first = eq.of_kind("H")[0]
    timed("orbits alone 500 kN",
          lambda: [orbit_branch(model, gear, first, "V", lower=0.5, upper=180.0, Fz=500e3,
                                ntst=40)], orbit_points)
    row = rows["orbits alone 500 kN"]
    row["ms_per_orbit_point"] = 1e3 * row["median_s"] / max(row["orbit_points"], 1.0)
    timed("with search 500 kN",
          lambda: diagram(model, gear, "V", 0.5, 180.0, Fz=500e3, ntst=40), orbit_points)
    search = rows.pop("with search 500 kN")
    base = rows["eq+orbit 500 kN"]
    rows["unreachable 500 kN"] = {"best_s": search["best_s"] - base["best_s"],
                                  "median_s": search["median_s"] - base["median_s"]}
    timed("Hopf curves", lambda: hopf_curves(model, gear),
          lambda cs: {"curves": float(len(cs)), "points": float(sum(len(c) for c in cs))})
    window = {"V": (0.5, 200.0), "Fz": (10e3, 700e3)}
    for name, fz, mode in (("Ht isola", 500e3, "torsional"), ("Hl", 300e3, "lateral")):
        eq = equilibrium_branch(model, gear, "V", 0.5, 200.0, Fz=fz)
        seed = next(h for h in eq.of_kind("H") if h.data.get("mode") == mode)
        timed(name, lambda seed=seed: hopf_curve(model, gear, seed, ("V", "Fz"),
                                                 bounds=window),
              lambda c: {"points": float(len(c))})
    return rows


def against(rev: str, rounds: int, repeat: int) -> None:
    """This tree and REV's, each as new processes in turn; ratios of the medians."""
    with tempfile.TemporaryDirectory(prefix="shimmylab-baseline-") as tmp:
        tree = Path(tmp) / "tree"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q",
                        str(tree), rev], check=True)
        try:
            results: dict[str, list[dict[str, dict[str, float]]]] = {"this": [], rev: []}
            for _ in range(rounds):
                for name, src in (("this", ROOT / "src"), (rev, tree / "src")):
                    env = {**os.environ, "PYTHONPATH": str(src)}
                    out = subprocess.run([sys.executable, __file__, "--json", "--repeat",
                                          str(repeat)], env=env, check=True,
                                         capture_output=True, text=True).stdout
                    results[name].append(json.loads(out))
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force",
                            str(tree)], check=False)
    print(f"{'work':22s} {'this (median s)':>16s} {rev[:12]:>16s} {'ratio':>7s}")
    for row in results["this"][0]:
        a = statistics.median(r[row]["median_s"] for r in results["this"])
        b = statistics.median(r[row]["median_s"] for r in results[rev])
        extra = ""
        if "ms_per_orbit_point" in results["this"][0][row]:
            pa = statistics.median(r[row]["ms_per_orbit_point"] for r in results["this"])
            pb = statistics.median(r[row]["ms_per_orbit_point"] for r in results[rev])
            extra = f"   {pa:.1f} vs {pb:.1f} ms per orbit point"
        print(f"{row:22s} {a:16.3f} {b:16.3f} {b / a:7.2f}x{extra}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--against", metavar="REV")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    if not 1 <= args.repeat <= 100 or not 1 <= args.rounds <= 100:
        raise SystemExit("error: --repeat and --rounds take an integer from 1 to 100")
    if args.against:
        against(args.against, args.rounds, args.repeat)
        return
    rows = measure(args.repeat)
    if args.json:
        print(json.dumps(rows))
        return
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} cores, "
          f"load {os.getloadavg()[0]:.2f}")
    for name, row in rows.items():
        rest = "  ".join(f"{k} {v:.4g}" for k, v in row.items() if k not in ("best_s",
                                                                            "median_s"))
        print(f"{name:22s} best {row['best_s']:7.3f} s  median {row['median_s']:7.3f} s  "
              f"{rest}")


if __name__ == "__main__":
    main()
