"""Writing results without ever losing the user's files.

* :func:`atomic_write` writes one file under a temporary name and renames it into place,
  so a reader never sees a partial file and a failed write leaves none.
* :func:`atomic_folder` builds an output folder as a temporary sibling and moves it into
  place when complete.  A folder is only ever replaced if shimmylab wrote it: every folder
  it writes carries the marker file :data:`MARKER`.  A folder without it that holds anything
  is refused, and so are the current directory, its parents, the root and the home folder.
* :func:`check_file_target` and :func:`check_folder_target` check an output location before
  any computation (writable, a name the file system can store), so a long run never ends in
  a failed write that could have been foreseen.
* :func:`clean_stale` removes the temporary siblings a killed run left behind.

Every refusal or failed write raises :class:`~shimmylab.errors.OutputError` (one line).
Created files and folders get the modes an ordinary ``open``/``mkdir`` would give under the
process umask.
"""

from __future__ import annotations

import errno
import os
import re
import shutil
import socket
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

from shimmylab._json import dumps
from shimmylab.errors import OutputError

__all__ = [
    "MARKER",
    "atomic_folder",
    "atomic_write",
    "check_file_target",
    "check_folder_target",
    "clean_stale",
    "is_shimmylab_folder",
]

MARKER = ".shimmylab-output"
"""Name of the marker file inside every folder shimmylab writes."""

_TMP = "shimmylab-tmp"  # temporary siblings: .<name>.shimmylab-tmp-<pid>-<random>
_OLD = "shimmylab-old"  # a replaced folder on its way out
_NAME_BYTES = 120  # longest part of a target name copied into a temporary name


def _host_tag() -> str:
    import hashlib

    return hashlib.sha256(socket.gethostname().encode()).hexdigest()[:6]


def _tmp_prefix(target: Path, kind: str = _TMP) -> str:
    """``.<name>.<kind>-<host>-<pid>-``: whose and which process's temporary file it is."""
    return f".{_short(target.name)}.{kind}-{_host_tag()}-{os.getpid()}-"


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _why(err: OSError) -> str:
    return err.strerror or type(err).__name__


def _short(name: str) -> str:
    """``name`` cut to at most _NAME_BYTES bytes, for temporary names."""
    return os.fsdecode(os.fsencode(name)[:_NAME_BYTES]) or "out"


# errors of a write that are about the location, not about the program
_WRITE_ERRORS = {errno.ENOSPC, errno.EROFS, errno.EACCES, errno.EPERM, errno.EDQUOT,
                 errno.EFBIG, errno.EIO, errno.ENAMETOOLONG, errno.EILSEQ, errno.ENOENT,
                 errno.ENOTDIR, errno.EISDIR, errno.EEXIST}


def _failed_write(err: BaseException, folder: Path) -> str | None:
    """The reason to print for a failed write, or None if ``err`` is not one."""
    if isinstance(err, OSError) and err.errno in _WRITE_ERRORS:
        return "no space left on the device" if err.errno == errno.ENOSPC else _why(err)
    if isinstance(err, OSError | RuntimeError) and ("HDF" in str(err) or "NetCDF" in str(err)):
        try:  # the netCDF library reports a full disk as an HDF error
            full = shutil.disk_usage(folder).free < 1 << 20
        except OSError:
            full = False
        return "no space left on the device" if full else f"netCDF library: {err}"
    return None


# --------------------------------------------------------------------------- checks
def _encodable(path: Path, parameter: str) -> None:
    if "\0" in str(path):
        raise OutputError(parameter, str(path), "a name without NUL characters")
    try:
        os.fsencode(str(path))
    except UnicodeError:
        raise OutputError(parameter, str(path), "a name the file system can encode") from None
    if len(os.fsencode(path.name)) > 255:
        raise OutputError(parameter, str(path), "a file name of at most 255 bytes")


def _probe(folder: Path, name: str, parameter: str, shown: str) -> None:
    """Create and remove a file named like the target in ``folder``."""
    probe = folder / f".{_short(name)}.{_TMP}-probe-{os.getpid()}"
    try:
        fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        raise OutputError(parameter, shown, f"cannot write in {folder} ({_why(err)})") from None


def _existing_parent(path: Path) -> Path:
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    return parent


def check_file_target(path: str | os.PathLike[str], parameter: str = "out",
                      suffixes: tuple[str, ...] | None = None) -> Path:
    """Check that a result file can be written at ``path``; returns it as a ``Path``.

    Parameters
    ----------
    path
        The file to write (replaced if it is a file; never if it is a folder).
    parameter
        Name of the option, for the message.
    suffixes
        Allowed suffixes (lower case, e.g. ``(".nc", ".csv")``); None: any.

    Raises
    ------
    OutputError
        Empty name, wrong suffix, a folder of that name, a name the file system cannot
        store, or a location that cannot be written.
    """
    text = os.fspath(path)
    if not str(text).strip():
        raise OutputError(parameter, str(text), "a file name")
    target = Path(text)
    if suffixes is not None and target.suffix.lower() not in suffixes:
        raise OutputError(parameter, str(text), "a file name ending in "
                          + " or ".join(suffixes))
    _encodable(target, parameter)
    if target.is_dir():
        raise OutputError(parameter, str(text), "a file (a folder of that name exists)")
    parent = _existing_parent(target.absolute())
    if not parent.is_dir():
        raise OutputError(parameter, str(text), f"a path in a folder ({parent} is a file)")
    _probe(parent, target.name, parameter, str(text))
    return target


def is_shimmylab_folder(path: Path) -> bool:
    """True if ``path`` is a folder holding shimmylab's marker file."""
    return (path / MARKER).is_file()


def check_folder_target(path: str | os.PathLike[str], parameter: str = "out") -> Path:
    """Check that an output folder may be written (and replaced) at ``path``.

    Allowed: a path that does not exist, an empty folder, or a folder shimmylab wrote (it
    holds :data:`MARKER`).  Refused: an empty name, the current directory or any of its
    parents, the root or home folder, a symbolic link, a file, a folder holding anything
    not written by shimmylab, and locations that cannot be written.

    Returns
    -------
    Path
        The absolute path of the folder.

    Raises
    ------
    OutputError
        With the reason, in one line.
    """
    text = os.fspath(path)
    if not str(text).strip():
        raise OutputError(parameter, str(text), "a folder name (not empty)")
    raw = Path(text)
    _encodable(raw, parameter)
    target = Path(os.path.abspath(raw))
    cwd = Path(os.path.abspath(os.getcwd()))
    home = Path(os.path.abspath(Path.home()))
    if target == cwd or target in cwd.parents:
        raise OutputError(parameter, str(text), "a new folder, not the current directory or "
                          "one of its parents")
    if target == target.parent or target == home:
        raise OutputError(parameter, str(text), "a new folder, not the root or home folder")
    if raw.is_symlink():
        raise OutputError(parameter, str(text), "a folder, not a symbolic link")
    if target.exists():
        if not target.is_dir():
            raise OutputError(parameter, str(text), "a folder (a file of that name exists)")
        if not is_shimmylab_folder(target):
            try:
                empty = not any(target.iterdir())
            except OSError as err:
                raise OutputError(parameter, str(text), f"a readable folder ({_why(err)})"
                                  ) from None
            if not empty:
                raise OutputError(parameter, str(text), "a new or empty folder, or one "
                                  f"shimmylab wrote (this one has files and no {MARKER} "
                                  "marker: it is left untouched)")
    parent = _existing_parent(target)
    if not parent.is_dir():
        raise OutputError(parameter, str(text), f"a path in a folder ({parent} is a file)")
    _probe(parent, target.name, parameter, str(text))
    return target


# --------------------------------------------------------------------------- writing
def _mkdir_parents(folder: Path, parameter: str, shown: str) -> None:
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise OutputError(parameter, shown, f"cannot create {folder} ({_why(err)})") from None


def atomic_write(path: str | os.PathLike[str], write: Callable[[Path], object],
                 parameter: str = "out", *, mode: int | None = None, parents: bool = True,
                 tidy: bool = True) -> Path:
    """Call ``write(tmp_path)`` and move the finished file onto ``path`` in one rename.

    The temporary file lives beside ``path``; once ``write`` returns it is flushed to the
    disk (``fsync``) and renamed onto ``path`` (``os.replace``).  If ``write``, the flush or
    the rename fails it is removed, so no partial file is ever left.

    Parameters
    ----------
    path
        The file to write (replaced if it is a file; never if it is a folder).
    write
        Writes the complete content to the path it is given.
    parameter
        Name of the destination, for messages.
    mode
        Permission bits of the file; default ``0o666`` minus the umask, as ``open`` would
        give it (``0o600`` for a private file, the old file's mode to keep it).
    parents
        Create missing folders above ``path`` (else a missing folder is a failed write).
    tidy
        First remove the temporary files killed runs left beside ``path``
        (:func:`clean_stale`); a caller that has just done so for the folder may skip it.

    Raises
    ------
    OutputError
        If the file cannot be written (no space, read-only, permissions, ...).
    """
    target = Path(path)
    shown = os.fspath(path)
    if target.is_dir():
        raise OutputError(parameter, shown, "a file (a folder of that name exists)")
    if parents:
        _mkdir_parents(target.parent, parameter, shown)
    try:
        if tidy:
            clean_stale(target)
        fd, tmp_name = tempfile.mkstemp(prefix=_tmp_prefix(target), suffix=".tmp",
                                        dir=target.parent)
    except OSError as err:
        raise OutputError(parameter, shown, f"cannot write ({_why(err)})") from None
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        write(tmp)
        _fsync(tmp)
        os.chmod(tmp, 0o666 & ~_umask() if mode is None else mode)
        os.replace(tmp, target)
    except BaseException as err:
        reason = _failed_write(err, target.parent)  # before the space is freed again
        tmp.unlink(missing_ok=True)
        if reason is None:
            raise
        raise OutputError.failed_write(parameter, shown, reason) from None
    return target


def _fsync(path: str | os.PathLike[str]) -> None:
    """Flush a written file to the disk (before it is renamed into place)."""
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _write_marker(folder: Path) -> None:
    from shimmylab import __version__

    record = {"written_by": "shimmylab", "version": __version__}
    (folder / MARKER).write_text(dumps(record, indent=None) + "\n", encoding="utf-8")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def clean_stale(target: str | os.PathLike[str]) -> list[Path]:
    """Remove the temporary siblings of ``target`` left by killed shimmylab runs.

    Only entries named ``.<name>.shimmylab-tmp-<host>-<pid>-*`` (or ``shimmylab-old``) by a
    process of this host that is gone are removed: folders only if they hold
    :data:`MARKER`, files only if they end in ``.tmp``.  A folder that a killed
    :func:`atomic_folder` had moved aside (``shimmylab-old``) is put back first when
    ``target`` is missing, so the previous result survives a kill between the two renames.
    Returns what was removed.
    """
    target = Path(os.path.abspath(target))
    removed: list[Path] = []
    try:
        siblings = list(target.parent.iterdir())
    except OSError:
        return removed
    pattern = re.compile(re.escape(f".{_short(target.name)}.") + rf"(?:{_TMP}|{_OLD})-"
                         + re.escape(_host_tag()) + r"-(\d+)-[a-z0-9_]+(\.tmp)?")
    for item in siblings:
        match = pattern.fullmatch(item.name)
        if match is None or item.is_symlink() or _alive(int(match[1])):
            continue
        try:
            if item.is_dir() and not match[2] and is_shimmylab_folder(item):
                replaced = item / "replaced"
                if (_OLD in item.name and replaced.is_dir() and not replaced.is_symlink()
                        and not os.path.lexists(target)):
                    os.replace(replaced, target)  # killed between the two renames
                shutil.rmtree(item)
            elif item.is_file() and match[2]:
                item.unlink()
            else:
                continue
        except OSError:
            continue
        removed.append(item)
    return removed


@contextmanager
def atomic_folder(path: str | os.PathLike[str], parameter: str = "out") -> Iterator[Path]:
    """A temporary sibling folder of ``path`` to write into, moved onto ``path`` when the
    block ends without an error; otherwise it is removed.

    ``path`` is first checked with :func:`check_folder_target`: it is replaced only if it is
    empty or was written by shimmylab, and the check is repeated just before the
    replacement.  The folder written carries :data:`MARKER`.  Temporary folders of earlier
    killed runs are removed first (:func:`clean_stale`).  Readers never see a partial
    folder, and an earlier folder stays in place until the new one is complete.

    Raises
    ------
    OutputError
        If ``path`` may not be written, or the folder cannot be moved into place.
    """
    target = check_folder_target(path, parameter)
    shown = os.fspath(path)
    _mkdir_parents(target.parent, parameter, shown)
    clean_stale(target)
    try:
        tmp = Path(tempfile.mkdtemp(prefix=_tmp_prefix(target), dir=target.parent))
    except OSError as err:
        raise OutputError(parameter, shown, f"cannot write ({_why(err)})") from None
    try:
        _write_marker(tmp)
        tmp.chmod(0o777 & ~_umask())  # as an ordinary mkdir would (mkdtemp's is private)
        yield tmp
        if not (tmp / MARKER).is_file():  # a writer that cleared the folder (Zarr's mode "w")
            _write_marker(tmp)
        _fix_modes(tmp)
        check_folder_target(path, parameter)  # still ours: nobody put files there meanwhile
        old = None
        if target.exists():
            old = Path(tempfile.mkdtemp(prefix=_tmp_prefix(target, _OLD), dir=target.parent))
            _write_marker(old)
            os.replace(target, old / "replaced")
        try:
            os.replace(tmp, target)
        except BaseException:
            if old is not None:
                os.replace(old / "replaced", target)
            raise
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException as err:
        reason: str | None = None
        if isinstance(err, OutputError):
            where = Path(str(err.value))
            if where.is_relative_to(tmp):  # a file of the folder: named in the message
                shutil.rmtree(tmp, ignore_errors=True)
                text = f"{where.relative_to(tmp)}: {err.allowed}"
                if not text.endswith("nothing was written there"):
                    text = f"cannot write ({text}); nothing was written there"
                failed = OutputError(parameter, shown, text)
                failed.reason = err.reason or err.allowed
                raise failed from None
        else:
            reason = _failed_write(err, tmp)
        shutil.rmtree(tmp, ignore_errors=True)
        if reason is None:
            raise
        raise OutputError.failed_write(parameter, shown, reason) from None


def _fix_modes(folder: Path) -> None:
    """Give files made with private modes (mkstemp) the umask's modes, and flush every file
    to the disk before the folder is moved into place."""
    mask = _umask()
    for root, dirs, files in os.walk(folder):
        for d in dirs:
            os.chmod(os.path.join(root, d), 0o777 & ~mask)
        for f in files:
            p = os.path.join(root, f)
            if not os.path.islink(p):
                _fsync(p)
                os.chmod(p, 0o666 & ~mask)
