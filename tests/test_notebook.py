"""The example notebook runs from top to bottom and prints what the library computes.

``examples/workflow.ipynb`` is stored without outputs.  It is executed here in a fresh
kernel (nbclient, in a temporary folder, with the environment of the test run, so that it
uses the suite's cache folder and its compiled model); every cell must run without an error
or a line on stderr, and the numbers it prints must be those the library gives when called
here directly.
"""

from __future__ import annotations

import json
import os
import re
import sys
import time
from pathlib import Path

import pytest

NOTEBOOK = Path(__file__).resolve().parents[1] / "examples" / "workflow.ipynb"


def _read():
    import nbformat

    return nbformat.read(NOTEBOOK, as_version=4)


def _text(cell) -> str:
    return "".join(o.get("text", "") for o in cell.outputs if o.output_type == "stream"
                   and o.name == "stdout")


def _tagged(nb, tag: str):
    cells = [c for c in nb.cells if tag in c.metadata.get("tags", [])]
    assert len(cells) == 1, f"one cell tagged {tag!r}"
    return cells[0]


def _numbers(pattern: str, text: str) -> list[float]:
    return [float(x) for x in re.findall(pattern, text)]


def test_notebook_is_stored_valid_and_without_outputs():
    import nbformat

    nb = _read()
    nbformat.validate(nb)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code
    for cell in code:
        assert cell.outputs == [] and cell.execution_count is None, cell.source[:60]
    assert "matplotlib.use" not in "".join(c.source for c in code)


KERNEL = "shimmylab-tests"


def _kernel_manager(folder: Path) -> type:
    """A kernel manager class that starts a kernel of this interpreter (whatever kernel
    named python3 a Jupyter installation of the machine may define elsewhere)."""
    from jupyter_client.kernelspec import KernelSpecManager
    from jupyter_client.manager import AsyncKernelManager

    spec = folder / KERNEL
    spec.mkdir()
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "shimmylab tests", "language": "python"}))

    class Manager(AsyncKernelManager):
        def __init__(self, **kwargs: object) -> None:
            specs = KernelSpecManager(kernel_dirs=[str(folder)])
            super().__init__(kernel_spec_manager=specs, **kwargs)

    return Manager


@pytest.fixture(scope="module")
def executed(tmp_path_factory):
    """The notebook run in a fresh kernel in a folder of its own, and its run time (s)."""
    from nbclient import NotebookClient

    nb = _read()
    folder = tmp_path_factory.mktemp("notebook")
    env = dict(os.environ)  # SHIMMYLAB_CACHE_DIR: the suite's cache folder (conftest)
    assert env.get("SHIMMYLAB_CACHE_DIR")
    env.pop("MPLBACKEND", None)  # the kernel's own inline backend, as in Jupyter
    manager = _kernel_manager(tmp_path_factory.mktemp("kernels"))
    client = NotebookClient(nb, kernel_name=KERNEL, kernel_manager_class=manager,
                            timeout=300, resources={"metadata": {"path": str(folder)}})
    start = time.perf_counter()
    client.execute(env=env)
    return nb, folder, time.perf_counter() - start


def test_notebook_runs_without_errors_or_warnings(executed):
    nb, folder, seconds = executed
    for cell in (c for c in nb.cells if c.cell_type == "code"):
        kinds = {o.output_type for o in cell.outputs}
        assert "error" not in kinds, cell.source[:60]
        stderr = [o.text for o in cell.outputs if o.output_type == "stream"
                  and o.name == "stderr"]
        assert not stderr, stderr
    images = sum("image/png" in o.get("data", {}) for c in nb.cells
                 for o in c.get("outputs", []))
    assert images == 3  # the orbit branch, the diagram, the stress history
    assert sorted(p.name for p in folder.iterdir()) == ["workflow-curves.nc"]
    assert seconds < 120.0


def test_notebook_prints_the_library_numbers(executed, thota, gear):
    from shimmylab.analyses.stability import linear_hopf_points
    from shimmylab.analyses.stress import shimmy_stress

    nb = executed[0]
    hopf = linear_hopf_points(thota, gear, 150e3, 0.5, 300.0)
    shown = _numbers(r"V = ([0-9.]+) m/s", _text(_tagged(nb, "hopf")))
    assert len(shown) == len(hopf) == 2
    for h, v in zip(hopf, shown, strict=True):
        assert v == pytest.approx(h.V, rel=1e-6)
    orbits = _text(_tagged(nb, "orbits"))
    assert "torsional orbit branch" in orbits
    assert "shrank onto an equilibrium" in orbits
    assert _numbers(r"^(\d+) curves", _text(_tagged(nb, "diagram"))) == [2.0]
    report = shimmy_stress(40.0, 150e3, model=thota, gear=gear)
    stress = _text(_tagged(nb, "stress"))
    assert report.motion in stress
    (vm,) = _numbers(r"von Mises max ([0-9.]+) MPa", stress)
    assert vm == pytest.approx(report.von_mises_max_Pa / 1e6, abs=5e-4)
