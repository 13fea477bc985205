"""Hostile inputs for every command: how many are refused cleanly.

Generates command lines (every command and option of the CLI, bad values, hostile gear,
sweep and table files, unsafe output places; see ``tests/fuzzing.py``) and runs each in
this process in a sandbox folder with a time limit.  Prints

    N inputs, N clean, 0 tracebacks, 0 hangs

and, for every input that was not clean, the command line and what went wrong.  A clean
input is refused with exit code 2 and exactly one ``error:`` line, within the limit, with
no file of the sandbox touched.  The suite runs the same check on fewer examples
(``tests/test_fuzz.py``).

    python benchmarks/fuzz.py [--examples 2000] [--seed 0] [--limit 20]
"""

from __future__ import annotations

import argparse
import collections
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from hypothesis import HealthCheck, Phase, given, seed, settings  # noqa: E402

import fuzzing  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--examples", type=int, default=120, help="per command")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--limit", type=float, default=20.0, help="seconds per input")
    parser.add_argument("--command", action="append", help="only these commands")
    args = parser.parse_args()
    outcomes: list[fuzzing.Outcome] = []
    with tempfile.TemporaryDirectory() as tmp:
        box = fuzzing.Sandbox.create(Path(tmp) / "box")

        start = time.perf_counter()
        for command in args.command or sorted(fuzzing.cli_options()):
            @seed(args.seed)
            @settings(max_examples=args.examples, deadline=None, database=None,
                      suppress_health_check=list(HealthCheck),
                      phases=[Phase.explicit, Phase.generate])
            @given(fuzzing.cases([command]))
            def probe(case: fuzzing.Case) -> None:
                outcomes.append(fuzzing.run_clean(case, box, args.limit))

            probe()
        seconds = time.perf_counter() - start
    bad = [o for o in outcomes if o.problem]
    tracebacks = sum("Traceback" in o.err or "escaped main" in o.problem for o in outcomes)
    hangs = sum(o.problem.startswith("no answer") for o in outcomes)
    print(f"{len(outcomes)} inputs, {len(outcomes) - len(bad)} clean, {tracebacks} "
          f"tracebacks, {hangs} hangs ({seconds:.0f} s, "
          f"{1e3 * seconds / max(len(outcomes), 1):.0f} ms per input)")
    per_command = collections.defaultdict(list)
    for o in outcomes:
        per_command[o.case.command].append(o.seconds)
    print("per command (inputs, median and largest seconds): " + ", ".join(
        f"{k} {len(v)} {sorted(v)[len(v) // 2]:.2f}/{max(v):.2f}"
        for k, v in sorted(per_command.items())))
    slowest = max(outcomes, key=lambda o: o.seconds, default=None)
    if slowest is not None:
        print(f"slowest refusal {slowest.seconds:.2f} s: {' '.join(map(repr, slowest.case.argv))}")
    for o in bad:
        print(f"- {o.problem}: {' '.join(map(repr, o.case.argv))}"
              + (f" [files: {', '.join(o.case.files)}]" if o.case.files else ""))
        tail = (o.err.strip().splitlines() or [""])[-1][:300]
        print(f"    exit {o.code}; stderr: {tail}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
