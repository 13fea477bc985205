"""Shared fixtures (the Table 1 gear, the models) and the order of the test files.

The suite runs in two processes (pytest-xdist, one file at a time each).  Two things keep
them busy until the end: the files that take longest run first (so no long file starts
last), and the compiled kernels are built once before the workers start, half in each of
two processes (otherwise each worker would compile every kernel it needs itself).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from shimmylab.model.params import preset
from shimmylab.model.thota2009 import Thota2009
from shimmylab.model.torsion_only import TorsionOnly

# the files that take longest (seconds on one core, measured with --durations), longest first
LONGEST_FIRST = (
    "analyses/test_bifurcation_set.py",  # 250
    "sweep/test_sweep.py",  # 105
    "test_cli.py",  # 95
    "test_paper.py",  # 60
    "test_report.py",  # 50
    "numerics/test_dop853.py",  # 45
    "analyses/test_regions.py",  # 45
    "analyses/test_two_param.py",  # 40
    "analyses/test_orbits.py",  # 30
    "test_processes.py",  # 25
    "analyses/test_scenario.py",  # 20
    "test_docs_site.py",  # 20
    "structures/test_shimmy_stress.py",  # 20
)
HERE = Path(__file__).parent


def pytest_collection_modifyitems(config, items):
    rank = {name: k for k, name in enumerate(LONGEST_FIRST)}

    def key(item):
        path = Path(str(item.fspath)).resolve()
        try:
            name = path.relative_to(HERE).as_posix()
        except ValueError:
            return len(rank)
        return rank.get(name, len(rank))

    items.sort(key=key)  # stable: the order within a file is kept


def pytest_configure(config):
    """Build the compiled kernels before the xdist workers start (controller only)."""
    if hasattr(config, "workerinput") or not getattr(config.option, "numprocesses", None):
        return
    warm = HERE / "_warm.py"
    env = dict(os.environ)
    children = [subprocess.Popen([sys.executable, str(warm), part], env=env)
                for part in ("thota2009", "others")]
    for child in children:
        child.wait()


@pytest.fixture(scope="session")
def gear():
    return preset("thota2009")


@pytest.fixture(scope="session")
def thota():
    return Thota2009()


@pytest.fixture(scope="session")
def torsion():
    return TorsionOnly()
