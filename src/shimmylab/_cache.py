"""Generated-source modules with an on-disk cache.

Model kernels and integrator loops are generated as Python source and compiled by numba.
numba can cache compiled machine code only for functions that live in a real file, so each
generated module is written once into the cache folder under a name derived from a hash of
its source, and numba's own cache (``cache=True``) sits beside it.  A second process that
asks for the same source imports the file and loads the machine code without compiling.

The folder is ``$SHIMMYLAB_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/shimmylab`` or
``~/.cache/shimmylab``; if it cannot be written, a temporary folder is used for the process.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

_FORMAT = "1"


def cache_dir() -> Path:
    """The folder holding generated modules (created on demand)."""
    env = os.environ.get("SHIMMYLAB_CACHE_DIR")
    if env:
        base = Path(env)
    else:
        xdg = os.environ.get("XDG_CACHE_HOME")
        base = (Path(xdg) if xdg else Path.home() / ".cache") / "shimmylab"
    try:
        base.mkdir(parents=True, exist_ok=True)
        probe = base / f".probe-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError:
        base = Path(tempfile.gettempdir()) / f"shimmylab-{os.getuid()}"
        base.mkdir(parents=True, exist_ok=True)
    return base


def source_key(source: str) -> str:
    """A short hash that changes when the source or the compiler stack changes."""
    import numba

    h = hashlib.sha256()
    for part in (_FORMAT, sys.version, numba.__version__, source):
        h.update(part.encode())
        h.update(b"\0")
    return h.hexdigest()[:16]


def load_generated(stem: str, source: str) -> ModuleType:
    """Import the module with the given source, writing it to the cache first if needed.

    Parameters
    ----------
    stem
        A readable prefix of the module name (letters, digits, underscores).
    source
        The complete Python source of the module.
    """
    name = f"_shimmylab_{stem}_{source_key(source)}"
    if name in sys.modules:
        return sys.modules[name]
    path = cache_dir() / f"{name}.py"
    if not path.exists() or path.read_text() != source:
        tmp = path.with_suffix(f".tmp{os.getpid()}")
        tmp.write_text(source)
        os.replace(tmp, path)
    return _import_path(name, path)


def load_keyed(stem: str, key: str, make_source: Callable[[], str]) -> ModuleType:
    """Import the generated module ``stem`` for ``key``, generating its source only if absent.

    Unlike :func:`load_generated` the name is derived from a caller-supplied ``key`` (for
    instance a hash of the files the source is generated from), so a warm cache never has to
    run the generator, which may be slow (symbolic differentiation).
    """
    name = f"_shimmylab_{stem}_{key}"
    if name in sys.modules:
        return sys.modules[name]
    path = cache_dir() / f"{name}.py"
    if not path.exists():
        source = make_source()
        tmp = path.with_suffix(f".tmp{os.getpid()}")
        tmp.write_text(source)
        os.replace(tmp, path)
    return _import_path(name, path)


def _import_path(name: str, path: Path) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    return module
