"""Shared fixtures (the Table 1 gear, the models, the Fig. 3 set) and the test cache folder.

The suite never uses the user's cache: generated code, compiled kernels and stored curves go
to a folder of its own under the temporary directory, private to the user and one per
checkout (``shimmylab-tests-<uid>-<tag>``).  Compiled kernels are kept between runs; stored
curves and region maps are removed at the start of each run, so every run computes them
afresh.

The suite runs in two processes (pytest-xdist, one file at a time each).  Three things keep
them busy until the end and stop them from doing the same work twice: the files that take
longest run first (so no long file starts last); the compiled kernels are built before the
workers start, half in each of two processes; and the Fig. 3 set of curves with its region
map, which several files need, is computed by whichever worker asks first while the other
waits for it (:func:`fig3_set`).
"""

from __future__ import annotations

import fcntl
import os
import pickle
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

import pytest

from shimmylab.model.params import preset
from shimmylab.model.thota2009 import Thota2009
from shimmylab.model.torsion_only import TorsionOnly

# the files that take longest (seconds on one core, measured with --durations on a clean
# clone), longest first; pyproject's addopts keep xdist from reordering by test count
LONGEST_FIRST = (
    "analyses/test_bifurcation_set.py",  # 110, and 75 for the Fig. 3 set (fig3_set)
    "sweep/test_sweep.py",  # 60
    "test_cli.py",  # 55
    "test_report.py",  # 45
    "test_paper.py",  # 35
    "test_user_model.py",  # 40 (report and diagram are marked slow)
    "numerics/test_dop853.py",  # 25
    "analyses/test_regions.py",  # 25
    "analyses/test_orbits.py",  # 20
    "test_docs_site.py",  # 20
    "analyses/test_two_param.py",  # 20
    "numerics/test_shooting.py",  # 15
    "test_processes.py",  # 15
    "analyses/test_scenario.py",  # 15
    "test_notebook.py",  # 10 (a kernel runs examples/workflow.ipynb)
    "structures/test_shimmy_stress.py",  # 10
)
HERE = Path(__file__).parent

# A shell starts a background job (`cmd &` without job control) with SIGINT ignored, and
# every process started from it inherits that.  The tests of Ctrl-C (a run stops in one
# line, its workers leave it to the parent) need the disposition a terminal gives, so
# each test process starts from it whatever launched the suite.
if (signal.getsignal(signal.SIGINT) == signal.SIG_IGN
        and threading.current_thread() is threading.main_thread()):
    signal.signal(signal.SIGINT, signal.default_int_handler)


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


_SESSION = "SHIMMYLAB_TEST_CACHE"  # set by the first pytest process; its workers inherit it


def test_cache_folder() -> Path:
    """The cache folder of the test suite (kernels kept, stored curves removed per run), one
    per checkout, so that test runs of two checkouts do not share stored curves."""
    import hashlib

    tag = hashlib.sha256(str(HERE.resolve()).encode()).hexdigest()[:8]
    return Path(tempfile.gettempdir()) / f"shimmylab-tests-{os.geteuid()}-{tag}"


def pytest_configure(config):
    """Point the cache at the test folder, empty its stores, and build the compiled kernels
    before the xdist workers start (in the controlling process only)."""
    if _SESSION in os.environ:  # an xdist worker, or a pytest run started by a test
        return
    folder = test_cache_folder()
    os.environ[_SESSION] = os.environ["SHIMMYLAB_CACHE_DIR"] = str(folder)
    shutil.rmtree(folder / "diagrams", ignore_errors=True)
    (folder / _FIG3).unlink(missing_ok=True)
    if not getattr(config.option, "numprocesses", None):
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


_FIG3 = "fig3-set.pickle"


@pytest.fixture(scope="session")
def fig3_set(thota, gear):
    """The Fig. 3 set — (result, store path, region map) — computed afresh once per run into
    the store, where the commands tested later (diagram, paper) find it.  The first worker
    to ask computes it; the other waits on the lock and loads what it wrote."""
    from shimmylab._cache import cache_dir
    from shimmylab.analyses.bifurcation_set import bifurcation_set, store_path, stored_region_map

    store = store_path(thota, gear, ("V", "Fz"))
    done = cache_dir() / _FIG3
    with open(cache_dir() / "fig3-set.lock", "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if done.exists():
            with open(done, "rb") as fh:
                return pickle.load(fh)
        result = bifurcation_set(thota, gear, workers=2, reuse=False, store=store)
        ds, _ = stored_region_map(thota, gear, result.curves, result.window, workers=2,
                                  reuse=False)
        value = (result, store, ds)
        tmp = done.with_suffix(".tmp")
        with open(tmp, "wb") as fh:
            pickle.dump(value, fh)
        os.replace(tmp, done)
        return value
