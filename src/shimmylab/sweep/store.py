"""Checkpoints of a running sweep: one file per finished chunk, written atomically.

The folder ``<out>.parts`` holds ``sweep.json`` (the sweep's fingerprint and definition) and
``chunk-NNNNNN.npz`` for every finished chunk.  Each file is written under a temporary name
and renamed, so a run killed at any moment leaves only whole files; a resumed run checks
them (a chunk that cannot be read, or holds other arrays than the sweep's, is dropped and
computed again), loads them and computes the chunks that are missing.

One run at a time writes an output: it holds an exclusive lock (``flock``) on the file
``.<out>.lock`` beside it for as long as it runs (:class:`OutputLock`).  The kernel drops
the lock of a process that dies, so a killed run never blocks the next one; that next run
removes what the killed one left of its temporary files (:func:`remove_stale`), and only
files named as shimmylab names its own temporary files for that output.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import uuid
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np

from shimmylab._files import atomic_write
from shimmylab._json import dumps
from shimmylab.errors import InputError
from shimmylab.sweep.spec import SweepSpec

try:
    import fcntl
except ImportError:  # not a POSIX system: runs on one output are not kept apart
    fcntl = None  # type: ignore[assignment]

__all__ = ["Checkpoint", "OutputLock", "lock_path", "parts_folder", "remove_stale",
           "temporary_path"]

_CHUNK = re.compile(r"chunk-(\d{6,})\.npz")
# what a killed write leaves inside the folder: atomic_write's temporary files, and those
# of earlier versions (tempfile.mkstemp(prefix=".<name>."))
_PART_TMP = re.compile(r"\.(?:chunk-\d{6,}\.npz|sweep\.json)\.(?:[a-z0-9_]{8}"
                       r"|shimmylab-tmp-[0-9a-f]{6}-\d+-[a-z0-9_]+\.tmp)")


def parts_folder(out: Path) -> Path:
    """The checkpoint folder of the result file ``out``."""
    return out.with_name(out.name + ".parts")


def lock_path(out: Path) -> Path:
    """The lock file of the result ``out``: ``.<name>.lock`` beside it."""
    return out.with_name(f".{out.name}.lock")


def temporary_path(out: Path) -> Path:
    """A temporary name of the form earlier versions wrote ``out`` under:
    ``.<name>.<8 hex digits>.tmp`` beside it (results are now written by
    :func:`~shimmylab._files.atomic_write`, whose temporary files it removes itself; these
    names are still recognised by :func:`remove_stale`)."""
    return out.with_name(f".{out.name}.{uuid.uuid4().hex[:8]}.tmp")


def _remove(path: Path) -> None:
    if path.is_symlink() or not path.is_dir():
        path.unlink(missing_ok=True)
    else:
        shutil.rmtree(path, ignore_errors=True)


def remove_stale(out: Path) -> list[str]:
    """Remove what a killed run left of its temporary files for ``out``; the names removed.

    Only names of the forms :func:`temporary_path` makes, and ``.<name>.old`` (the previous
    Zarr result while earlier versions replaced it: put back when the result itself is
    missing).  The temporary files of :func:`~shimmylab._files.atomic_write` and
    :func:`~shimmylab._files.atomic_folder` are removed by those functions.
    Call it only while holding the :class:`OutputLock` of ``out``.
    """
    folder = out.parent
    try:
        names = os.listdir(folder)
    except FileNotFoundError:
        return []
    pattern = re.compile(rf"\.{re.escape(out.name)}\.[0-9a-f]{{8}}\.tmp")
    removed = []
    for name in names:
        if pattern.fullmatch(name):
            _remove(folder / name)
            removed.append(name)
    old = out.with_name(f".{out.name}.old")
    if old.is_dir() and not old.is_symlink():
        if out.exists() or out.is_symlink():
            shutil.rmtree(old, ignore_errors=True)
            removed.append(old.name)
        else:
            os.replace(old, out)
    return removed


class OutputLock:
    """Exclusive right to write one sweep result: ``with OutputLock(out): ...``.

    Raises
    ------
    InputError
        At once, when another run holds the lock of ``out``, or the folder of ``out``
        cannot be written.
    """

    def __init__(self, out: Path) -> None:
        self.out = out
        self.path = lock_path(out)
        self._fd: int | None = None
        self._made: list[Path] = []

    def __enter__(self) -> OutputLock:
        missing = [p for p in [self.out.parent, *self.out.parent.parents] if not p.exists()]
        try:
            self.out.parent.mkdir(parents=True, exist_ok=True)
            self._made = missing
        except OSError as err:
            raise InputError("out", str(self.out), "a file in a folder that can be created "
                             f"({err.strerror or err})") from None
        for _ in range(10):
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
            except OSError as err:
                raise InputError("out", str(self.out), "a file in a writable folder (cannot "
                                 f"create {self.path.name}: {err.strerror or err})") from None
            if fcntl is None:
                self._fd = fd
                return self
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                os.close(fd)
                raise InputError("out", str(self.out), "an output no other run is writing: "
                                 "another shimmylab sweep on it is running (wait for it to "
                                 "end, or write to another --out)") from None
            try:  # the run that held the lock may have removed the file meanwhile
                same = os.path.samestat(os.fstat(fd), os.stat(self.path))
            except FileNotFoundError:
                same = False
            if same:
                os.ftruncate(fd, 0)
                os.write(fd, f"{os.getpid()}\n".encode())
                self._fd = fd
                return self
            os.close(fd)
        raise InputError("out", str(self.out), "an output no other run is writing: its lock "
                         "file keeps changing")

    def __exit__(self, kind: type[BaseException] | None, err: BaseException | None,
                 tb: TracebackType | None) -> None:
        if self._fd is None:
            return
        try:
            self.path.unlink(missing_ok=True)  # while still holding the lock
        except OSError:
            pass
        os.close(self._fd)
        self._fd = None
        if err is not None:  # a run that failed leaves no folder it made for its output
            for folder in self._made:  # deepest first
                try:
                    folder.rmdir()
                except OSError:
                    break


class Checkpoint:
    """The stored chunks of one sweep.

    Parameters
    ----------
    folder
        The checkpoint folder.
    spec
        The sweep; its fingerprint must match a folder that is resumed.
    """

    def __init__(self, folder: Path, spec: SweepSpec) -> None:
        self.folder = folder
        self.spec = spec
        self.dropped: list[int] = []
        self._layout: dict[str, tuple[str, tuple[int, ...]]] | None = None

    def inspect(self, resume: bool) -> set[int]:
        """The numbers of the usable finished chunks; creates nothing.

        An earlier folder without a finished chunk is removed (the run starts afresh); one
        with finished chunks needs ``resume`` and the same sweep definition.  Temporary
        files of a killed write are removed, and so is every chunk that cannot be read or
        holds other arrays than this sweep's (listed in :attr:`dropped`; computed again).

        Raises
        ------
        InputError
            A folder with finished chunks but no ``resume``, or of another sweep.
        """
        if not self.folder.is_dir():
            if self.folder.exists() or self.folder.is_symlink():
                raise InputError("out", str(self.folder), "a checkpoint folder; this is a "
                                 "file that shimmylab did not write (move it away)")
            return set()
        done = self.finished()
        if not done:  # an earlier run that stored nothing: start afresh
            if any(name != "sweep.json" and not _PART_TMP.fullmatch(name)
                   for name in os.listdir(self.folder)):
                raise InputError("out", str(self.folder), "a checkpoint folder; it holds "
                                 "files that shimmylab did not write (move them away)")
            shutil.rmtree(self.folder)
            return set()
        if not resume:
            raise InputError("resume", "not given", f"{self.folder.name} holds {len(done)} "
                             "finished chunks of an earlier run; pass --resume to continue "
                             "it, or delete that folder to start again")
        try:
            stored = json.loads((self.folder / "sweep.json").read_text("utf-8"))["fingerprint"]
        except (OSError, ValueError, KeyError, TypeError):
            stored = None
        if stored != self.spec.fingerprint:
            raise InputError("resume", self.folder.name, "a checkpoint of this sweep; it "
                             "belongs to a different sweep definition (delete it, or write "
                             "to another --out)")
        for name in os.listdir(self.folder):
            if _PART_TMP.fullmatch(name):
                _remove(self.folder / name)
        for k in sorted(done):
            if self.read(k) is None:
                self.path(k).unlink(missing_ok=True)
                self.dropped.append(k)
        return done - set(self.dropped)

    def create(self) -> None:
        """Create the folder with its manifest (nothing if it exists)."""
        if self.folder.is_dir():
            return
        self.folder.mkdir(parents=True)
        record = {"fingerprint": self.spec.fingerprint, "n_points": self.spec.n_points,
                  "chunk": self.spec.chunk, "spec": self.spec.source}
        self._write_atomic(self.folder / "sweep.json",
                           lambda f: f.write(dumps(record, indent=1).encode()))

    def finished(self) -> set[int]:
        """Numbers of the chunks stored so far."""
        if not self.folder.exists():
            return set()
        return {int(m[1]) for f in os.listdir(self.folder) if (m := _CHUNK.fullmatch(f))}

    def path(self, k: int) -> Path:
        return self.folder / f"chunk-{k:06d}.npz"

    def save(self, k: int, arrays: dict[str, np.ndarray]) -> None:
        """Store chunk ``k`` (text arrays as unicode); atomic."""
        plain = {name: (a.astype(str) if a.dtype == object else a) for name, a in arrays.items()}
        self._write_atomic(self.path(k), lambda f: np.savez(f, **plain))  # type: ignore[arg-type]

    def layout(self) -> dict[str, tuple[str, tuple[int, ...]]]:
        """Array name → (dtype kind, shape after the point axis) of a chunk of this sweep."""
        if self._layout is None:
            from shimmylab.sweep.analyses import ANALYSES, _model

            outputs = ANALYSES[self.spec.analysis].outputs(_model(self.spec),
                                                           self.spec.options)
            kinds = {"f": "f", "i": "i", "s": "U"}
            self._layout = {o.name: (kinds[o.kind], o.shape) for o in outputs}
            self._layout["status"] = ("U", ())
        return self._layout

    def read(self, k: int) -> dict[str, np.ndarray] | None:
        """The arrays of chunk ``k`` (text as object arrays of str), or None when the file is
        missing, unreadable or not a chunk of this sweep (other arrays, sizes or types)."""
        n, size = self.spec.n_points, self.spec.chunk
        if not 0 <= k < -(-n // size):
            return None
        points = min(size, n - k * size)
        layout = self.layout()
        try:
            with open(self.path(k), "rb") as f, np.load(f, allow_pickle=False) as data:
                if sorted(data.files) != sorted(layout):
                    return None
                arrays = {name: data[name] for name in data.files}
        except Exception:  # noqa: BLE001 - whatever a damaged file raises, it is unusable
            return None
        for name, (kind, shape) in layout.items():
            a = arrays[name]
            if a.dtype.kind != kind or a.shape != (points, *shape):
                return None
            if kind == "U":
                arrays[name] = a.astype(object)
        if np.any(arrays["status"] == ""):
            return None
        return arrays

    def load(self, k: int) -> dict[str, np.ndarray]:
        """The arrays of chunk ``k`` (text arrays as object arrays of str).

        Raises
        ------
        ValueError
            The file is damaged or not a chunk of this sweep.
        """
        arrays = self.read(k)
        if arrays is None:
            raise ValueError(f"{self.folder.name}/{self.path(k).name} is damaged or belongs to "
                             "another sweep")
        return arrays

    def remove(self) -> None:
        """Delete the folder (after the result has been written)."""
        shutil.rmtree(self.folder, ignore_errors=True)

    def _write_atomic(self, target: Path, write: Any) -> None:
        """``write(file)`` into ``target`` through :func:`~shimmylab._files.atomic_write`
        (the folder's temporary files were tidied by :meth:`inspect`)."""
        def into(tmp: Path) -> None:
            with open(tmp, "wb") as f:
                write(f)

        atomic_write(target, into, "out", parents=False, tidy=False)
