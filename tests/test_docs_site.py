"""The documentation site builds, its links resolve, and its example output is the real one.

``mkdocs build --strict`` fails on a broken link, a missing anchor or page, an unresolved
API cross-reference and a missing snippet file.  The example scripts are run and what they
print is compared with the output quoted in ``docs/examples.md``.
"""

from __future__ import annotations

import math
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
EXAMPLES_PAGE = DOCS / "examples.md"
SCRIPTS = ("custom_gear.py", "damper_sizing.py")

_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
_LINK = re.compile(r"(?<!!)\[[^\]]*\]\(([^)\s]+)\)")
_FENCE = re.compile(r"^```.*?^```", re.S | re.M)


def _quoted_output(script: str) -> list[str]:
    """The lines of the text block that follows ``<!-- output of examples/<script> -->``."""
    page = EXAMPLES_PAGE.read_text(encoding="utf-8")
    match = re.search(rf"<!-- output of examples/{re.escape(script)} -->\s*```text\n(.*?)```",
                      page, re.S)
    assert match is not None, f"docs/examples.md quotes no output of {script}"
    return match.group(1).rstrip("\n").splitlines()


def _same_line(printed: str, quoted: str) -> bool:
    """Equal text; numbers equal to the last digit shown, up to a relative 1e-3."""
    if _NUMBER.sub("#", printed) != _NUMBER.sub("#", quoted):
        return False
    for a, b in zip(_NUMBER.findall(printed), _NUMBER.findall(quoted), strict=True):
        digits = b.lower().split("e")[0]
        last = 10.0 ** -len(digits.split(".")[1]) if "." in digits else 1.0
        if "e" in b.lower():
            last *= 10.0 ** int(b.lower().split("e")[1])
        x, y = float(a), float(b)
        if not math.isclose(x, y, rel_tol=1e-3, abs_tol=1.01 * last):
            return False
    return True


def test_same_line_compares_numbers_to_the_digits_shown():
    assert _same_line("V = 20.244 m/s", "V = 20.244 m/s")
    assert _same_line("V = 20.245 m/s", "V = 20.244 m/s")
    assert not _same_line("V = 20.3 m/s", "V = 20.244 m/s")
    assert not _same_line("V = 20.244 km/h", "V = 20.244 m/s")
    assert _same_line("life 3.31e+06 h", "life 3.3e+06 h")


def test_mkdocs_build_is_strict_clean(tmp_path):
    # mkdocs and mkdocstrings come with the test extra: a missing one is a failure
    import mkdocs  # noqa: F401
    import mkdocstrings_handlers.python  # noqa: F401
    run = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )
    assert run.returncode == 0, run.stdout + run.stderr
    for page in ("index", "guide", "theory", "examples", "design", "validation", "api"):
        assert (tmp_path / "site" / f"{page}.html").is_file(), page
    api = (tmp_path / "site" / "api.html").read_text(encoding="utf-8")
    assert 'id="shimmylab.analyses.damper.damper_study"' in api


@pytest.mark.parametrize("script", SCRIPTS)
def test_example_prints_what_the_docs_quote(script, tmp_path):
    out_dir = [str(tmp_path)] if script == "custom_gear.py" else []
    run = subprocess.run([sys.executable, str(ROOT / "examples" / script), *out_dir],
                         cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout + run.stderr
    if script == "custom_gear.py":
        assert [f.name for f in tmp_path.iterdir()] == ["regional.toml"]
    printed = run.stdout.rstrip("\n").splitlines()
    quoted = _quoted_output(script)
    assert len(printed) == len(quoted), "\n".join(printed)
    for got, shown in zip(printed, quoted, strict=True):
        assert _same_line(got, shown), f"printed:\n  {got}\ndocs/examples.md:\n  {shown}"


def test_every_relative_link_in_the_docs_resolves():
    anchors: dict[Path, set[str]] = {}

    def slugs(path: Path) -> set[str]:
        if path not in anchors:
            text = _FENCE.sub("", path.read_text(encoding="utf-8"))
            found = set()
            for heading in re.findall(r"^#+ +(.+?) *$", text, re.M):
                slug = re.sub(r"[^\w\s-]", "", heading.lower()).strip()
                found.add(re.sub(r"[\s]+", "-", slug))
            anchors[path] = found
        return anchors[path]

    bad = []
    for page in sorted(DOCS.glob("*.md")):
        text = _FENCE.sub("", page.read_text(encoding="utf-8"))
        for target in _LINK.findall(text):
            if re.match(r"[a-z]+:", target):
                continue  # an external address
            name, _, anchor = target.partition("#")
            dest = (page.parent / name) if name else page
            if not dest.is_file():
                bad.append(f"{page.name}: {target} (no file)")
            elif anchor and dest.suffix == ".md" and anchor not in slugs(dest):
                bad.append(f"{page.name}: {target} (no heading)")
    assert not bad, "\n".join(bad)


def test_nav_lists_every_page():
    config = (ROOT / "mkdocs.yml").read_text(encoding="utf-8")
    for page in sorted(DOCS.glob("*.md")):
        assert f": {page.name}" in config, page.name
