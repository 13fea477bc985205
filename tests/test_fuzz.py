"""Property-based test over every command: generated hostile inputs are refused cleanly.

For each command of the CLI, hypothesis generates command lines with at least one value
that no option of its kind accepts (see ``tests/fuzzing.py``: garbage, markup, control
characters, absurd numbers, work limits, unsafe output places, hostile gear, sweep and
table files).  Each must end with exit code 2 and exactly one ``error:`` line, within the
time limit, with no file of the working folder touched.  ``benchmarks/fuzz.py`` runs the
same with many more examples.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import HealthCheck, Phase, given, settings

import fuzzing  # tests/fuzzing.py

COMMANDS = sorted(fuzzing.cli_options())
EXAMPLES_PER_COMMAND = 6


@pytest.fixture(scope="module")
def box(tmp_path_factory: pytest.TempPathFactory) -> fuzzing.Sandbox:
    return fuzzing.Sandbox.create(tmp_path_factory.mktemp("fuzz") / "box")


def test_every_option_has_a_kind() -> None:
    missing = [f"{c} {label}" for c, params in fuzzing.cli_options().items()
               for label, is_flag, _, _ in params
               if not is_flag and fuzzing.kind_of(c, label) is None]
    assert not missing, f"give these options a kind in tests/fuzzing.py: {missing}"


@pytest.mark.parametrize("command", COMMANDS)
def test_generated_bad_input_is_refused_in_one_line(command: str, box: fuzzing.Sandbox
                                                     ) -> None:
    @settings(max_examples=EXAMPLES_PER_COMMAND, deadline=None, database=None,
              derandomize=True, suppress_health_check=list(HealthCheck),
              phases=[Phase.explicit, Phase.generate])  # no shrinking: a hang costs 10 s
    @given(fuzzing.cases([command]))
    def check(case: fuzzing.Case) -> None:
        outcome = fuzzing.run_clean(case, box, limit_s=10.0)
        assert not outcome.problem, (outcome.problem, case.argv, outcome.err[-500:])

    check()


def test_the_sandbox_is_hostile(box: fuzzing.Sandbox) -> None:
    """The harness itself: its special files are what they claim to be."""
    root = box.root
    assert (root / "fifo").is_fifo() and (root / "zero.toml").resolve() == Path("/dev/zero")
    assert (root / "deep.toml").stat().st_size > 6000
    assert (root / "big.toml").stat().st_size > 4 << 20
