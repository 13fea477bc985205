"""The documentation stays in step with the code: every gear key documented, README rules."""

from __future__ import annotations

import re
from pathlib import Path

from shimmylab.model.params import PARAM_SPECS

ROOT = Path(__file__).resolve().parents[1]


def test_guide_documents_every_gear_key():
    guide = (ROOT / "docs" / "guide.md").read_text()
    for name in PARAM_SPECS:
        assert f"| `{name}` |" in guide, name


def test_readme_quick_start_has_two_commands_and_ci_runs_the_second():
    readme = (ROOT / "README.md").read_text()
    block = re.search(r"## Quick start.*?```bash\n(.*?)```", readme, re.S)
    assert block is not None
    lines = [ln for ln in block.group(1).splitlines() if ln.strip()]
    assert len(lines) == 2
    assert "shimmylab paper" in lines[0]
    assert lines[1] in (ROOT / ".ci" / "run").read_text()


def test_guide_has_a_section_for_every_command():
    from shimmylab.cli import app

    guide = (ROOT / "docs" / "guide.md").read_text()
    names = [c.name or c.callback.__name__.replace("_", "-") for c in app.registered_commands]
    assert len(names) >= 15
    for name in names:
        assert f"### `shimmylab {name}`" in guide, name


def test_example_sweeps_are_valid():
    from shimmylab.sweep import load_spec

    for path in sorted((ROOT / "examples").glob("*.toml")):
        spec = load_spec(path)
        assert spec.n_points > 0, path.name


def test_site_index_repeats_the_readme_quick_start_and_commands():
    readme = (ROOT / "README.md").read_text()
    index = (ROOT / "docs" / "index.md").read_text()
    for title in ("Quick start", "Commands"):
        block = re.search(rf"## {title}\n.*?(?=\n## )", readme, re.S)
        assert block is not None and block.group(0) in index, title
