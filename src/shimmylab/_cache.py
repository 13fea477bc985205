"""Generated-source modules with an on-disk cache.

Model kernels and integrator loops are generated as Python source and compiled by numba.
numba can cache compiled machine code only for functions that live in a real file, so each
generated module is written once into the cache folder under a name derived from a hash of
its source, and numba's own cache (``cache=True``) sits beside it.  A second process that
asks for the same source imports the file and loads the machine code without compiling.

The folder is ``$SHIMMYLAB_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/shimmylab`` or
``~/.cache/shimmylab`` (created private, mode 0700).

Only code nobody else could have written is run:

* the folder must belong to the current user and be writable by nobody else (no group or
  other write permission), and each folder above it must belong to the user or to root and
  be writable by nobody else unless it is sticky (like ``/tmp``, where others cannot
  rename or remove what is ours).  For root the same rules hold: a folder owned by any
  other user is refused;
* numba's cache files (``__pycache__/*.nbi``, ``*.nbc``: pickled machine code, i.e. code
  too) live in ``__pycache__`` inside the folder, which is kept private (mode 0700); cache
  files there that others could have changed are removed (numba compiles again).  numba's
  own ``NUMBA_CACHE_DIR``, if set, is the user's choice and is not checked here;
* every module is verified before it runs: :func:`load_generated` runs the caller's source
  only after checking that the file holds exactly that source (its name carries the hash of
  the source), and :func:`load_keyed` keeps the SHA-256 of the file's content beside it
  (``<module>.sha256``) and runs the content only if it matches.  A file that does not
  match is regenerated, never imported.  The verified text itself is compiled, so no
  bytecode file is ever read.

A folder that fails these checks (also one named by ``$SHIMMYLAB_CACHE_DIR``: the user's
choice, but a folder others can write is no place for code) or cannot be written is not
used: one warning line says why, and the process (with the processes it starts, through
``$SHIMMYLAB_CACHE_DIR``) uses a private temporary folder (``tempfile.mkdtemp``, mode
0700), removed at exit.  The run works, only it compiles again.
"""

from __future__ import annotations

import atexit
import functools
import hashlib
import importlib.machinery
import importlib.util
import os
import shutil
import stat
import sys
import tempfile
import threading
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

_FORMAT = "1"
_ENV = "SHIMMYLAB_CACHE_DIR"
_CHECKED: dict[str, Path] = {}  # configured folder -> folder in use (checked once)
_PRIVATE: list[Path] = []  # private temporary folders of this process


class _Unsafe(Exception):
    """A folder that must not hold code for this user (the reason)."""


def cache_dir() -> Path:
    """The folder holding generated modules (created on demand, checked once per process;
    see the module notes)."""
    env = os.environ.get(_ENV)
    if env:
        base = Path(env)
    else:
        xdg = os.environ.get("XDG_CACHE_HOME")
        base = (Path(xdg) if xdg else Path.home() / ".cache") / "shimmylab"
    key = os.path.abspath(base)
    if key not in _CHECKED:
        try:
            _CHECKED[key] = _usable(base)
        except _Unsafe as why:
            private = _private_folder()
            _warn(f"warning: not using the compiled-code cache {base}: {why}; compiling "
                  f"into a private temporary folder for this run")
            _CHECKED[key] = _CHECKED[str(private)] = private
            os.environ[_ENV] = str(private)  # for the processes this one starts
    return _CHECKED[key]


def _warn(text: str) -> None:
    from shimmylab.errors import printable

    print(printable(text, limit=600), file=sys.stderr)


def _uid() -> int:
    return os.geteuid() if hasattr(os, "geteuid") else -1


def _usable(base: Path) -> Path:
    """The real path of ``base``, created if needed, if it is safe for code and writable."""
    try:
        base.mkdir(mode=0o700, parents=True, exist_ok=True)
    except OSError as err:
        raise _Unsafe(f"it cannot be created ({err.strerror or type(err).__name__})"
                      ) from None
    folder = Path(os.path.realpath(base))
    try:
        _check_private(folder)
        probe = folder / f".probe-{os.getpid()}"
        fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        os.close(fd)
        probe.unlink()
        _private_pycache(folder)
    except OSError as err:
        raise _Unsafe(f"it cannot be written ({err.strerror or type(err).__name__})"
                      ) from None
    return folder


def _check_private(folder: Path) -> None:
    """Raise ``_Unsafe`` unless ``folder`` (a real path, no symbolic links) belongs to
    this user and nobody else can change it or any folder above it."""
    if not hasattr(os, "geteuid"):  # no POSIX ownership to check
        return
    uid = _uid()
    st = os.lstat(folder)
    if not stat.S_ISDIR(st.st_mode):
        raise _Unsafe("it is not a folder")
    if st.st_uid != uid:
        raise _Unsafe(f"it belongs to user {st.st_uid}, not to you ({uid})")
    if st.st_mode & 0o022:
        raise _Unsafe(f"others can write in it (mode {stat.S_IMODE(st.st_mode):o}; "
                      f"'chmod go-w {folder}' makes it private)")
    for parent in folder.parents:
        st = os.lstat(parent)
        if st.st_uid not in (uid, 0):
            raise _Unsafe(f"{parent} belongs to user {st.st_uid}")
        if st.st_mode & 0o022 and not st.st_mode & stat.S_ISVTX:
            raise _Unsafe(f"others can replace what is in {parent} (mode "
                          f"{stat.S_IMODE(st.st_mode):o}, not sticky)")


def _private_pycache(folder: Path) -> None:
    """Make ``folder/__pycache__`` (numba's cache files) reachable by this user only,
    removing files in it that someone else could have written."""
    pycache = folder / "__pycache__"
    if not hasattr(os, "geteuid"):  # no POSIX ownership
        pycache.mkdir(exist_ok=True)
        return
    try:
        st = os.lstat(pycache)
    except FileNotFoundError:
        try:
            pycache.mkdir(mode=0o700)
        except FileExistsError:  # made by another process meanwhile
            _private_pycache(folder)
        return
    if not stat.S_ISDIR(st.st_mode) or st.st_uid != _uid():
        raise _Unsafe(f"{pycache} is not a folder of yours")
    if not st.st_mode & 0o077:  # private already: only this user can have written there
        return
    others_wrote = bool(st.st_mode & 0o022)
    for entry in os.scandir(pycache):
        s = entry.stat(follow_symlinks=False)
        if (others_wrote or s.st_uid != st.st_uid or s.st_mode & 0o022
                or not stat.S_ISREG(s.st_mode)):
            if stat.S_ISDIR(s.st_mode):
                shutil.rmtree(entry.path, ignore_errors=True)
            else:
                os.unlink(entry.path)
    os.chmod(pycache, 0o700)


def _private_folder() -> Path:
    """A new folder only this user can use, removed when the process ends."""
    folder = Path(os.path.realpath(tempfile.mkdtemp(prefix="shimmylab-cache-")))
    atexit.register(shutil.rmtree, folder, True)
    _PRIVATE.append(folder)
    try:
        _check_private(folder)
    except _Unsafe as why:
        from shimmylab.errors import InputError

        raise InputError("TMPDIR", tempfile.gettempdir(), "a temporary folder nobody else "
                         f"can change, for compiled code ({folder}: {why})") from None
    (folder / "__pycache__").mkdir(mode=0o700)
    return folder


@functools.cache
def _numba_version() -> str:
    """numba's version from its package metadata (importing numba costs 0.2 s, and a module
    that does not use it should not pay that for a cache key)."""
    from importlib.metadata import version

    return version("numba")


def source_key(source: str) -> str:
    """A short hash that changes when the source or the compiler stack changes."""
    h = hashlib.sha256()
    for part in (_FORMAT, sys.version, _numba_version(), source):
        h.update(part.encode())
        h.update(b"\0")
    return h.hexdigest()[:16]


_LOADING = threading.RLock()
"""Held while a generated module is looked up and run: a module is in ``sys.modules``
before its code has run (numba's cache needs the name), so another thread must not take
it from there half-made (a server's request threads compile the same kernels at once)."""


def load_generated(stem: str, source: str) -> ModuleType:
    """Import the module with the given source, writing it to the cache first if needed.

    The file is (re)written unless it holds exactly ``source``; what runs is ``source``.

    Parameters
    ----------
    stem
        A readable prefix of the module name (letters, digits, underscores).
    source
        The complete Python source of the module.
    """
    with _LOADING:
        name = f"_shimmylab_{stem}_{source_key(source)}"
        if name in sys.modules:
            return sys.modules[name]
        path = cache_dir() / f"{name}.py"
        data = source.encode()
        if _read(path) != data:
            _write(path, data)
        return _run(name, path, data)


def fill_template(package: str, name: str, tag: str, text: str) -> str:
    """The source file ``name`` of ``package`` with its one block from ``# <tag>`` to
    ``# </tag>`` (whole lines) replaced by ``text`` (e.g. the import of a model's kernels
    into a compiled template); RuntimeError if the block is missing or not unique."""
    import re
    from importlib import resources

    template = resources.files(package).joinpath(name).read_text()
    block = re.compile(rf"^# <{tag}>\n.*?^# </{tag}>\n", re.MULTILINE | re.DOTALL)
    source, count = block.subn(lambda _: text, template)
    if count != 1:
        raise RuntimeError(f"the template {name} has no unique '# <{tag}>' ... "
                           f"'# </{tag}>' block")
    return source


def load_keyed(stem: str, key: str, make_source: Callable[[], str]) -> ModuleType:
    """Import the generated module ``stem`` for ``key``, generating its source only if absent.

    Unlike :func:`load_generated` the name is derived from a caller-supplied ``key`` (for
    instance a hash of the files the source is generated from), so a warm cache never has to
    run the generator, which may be slow (symbolic differentiation).  The SHA-256 of the
    file's content is stored beside it (``<module>.sha256``); a file that does not match it
    (or has none) is generated again.  A file whose content is still the generated one is
    kept as it is, so numba's compiled code for it stays valid.
    """
    with _LOADING:
        name = f"_shimmylab_{stem}_{key}"
        if name in sys.modules:
            return sys.modules[name]
        folder = cache_dir()
        path = folder / f"{name}.py"
        digest_path = folder / f"{name}.sha256"
        data = _read(path)
        stored = _read(digest_path)
        if data is None or stored is None or stored.decode("ascii", "replace").strip() != \
                hashlib.sha256(data).hexdigest():
            fresh = make_source().encode()
            if data != fresh:
                _write(path, fresh)
            _write(digest_path, (hashlib.sha256(fresh).hexdigest() + "\n").encode())
            data = fresh
        return _run(name, path, data)


def _read(path: Path) -> bytes | None:
    try:
        return path.read_bytes()
    except (FileNotFoundError, IsADirectoryError):
        return None


def _write(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` in one rename (private mode; the temporary file is new, so
    never written through a link)."""
    from shimmylab._files import atomic_write

    atomic_write(path, lambda tmp: tmp.write_bytes(data), "SHIMMYLAB_CACHE_DIR", mode=0o600,
                 parents=False)


def _run(name: str, path: Path, data: bytes) -> ModuleType:
    """Run the verified ``data`` as module ``name`` whose file is ``path``."""
    spec = importlib.machinery.ModuleSpec(name, None, origin=str(path))
    spec.has_location = True
    module = importlib.util.module_from_spec(spec)
    code = compile(data, str(path), "exec", dont_inherit=True)
    sys.modules[name] = module
    try:
        exec(code, module.__dict__)
    except BaseException:
        del sys.modules[name]
        raise
    return module
