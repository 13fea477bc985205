"""Checkpoints of a running sweep: one file per finished chunk, written atomically.

The folder ``<out>.parts`` holds ``sweep.json`` (the sweep's fingerprint and definition) and
``chunk-NNNNNN.npz`` for every finished chunk.  Each file is written under a temporary name
and renamed, so a run killed at any moment leaves only whole files; a resumed run loads them
and computes the chunks that are missing.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from shimmylab.errors import InputError
from shimmylab.sweep.spec import SweepSpec

__all__ = ["Checkpoint", "parts_folder"]

_CHUNK = re.compile(r"chunk-(\d{6,})\.npz")


def parts_folder(out: Path) -> Path:
    """The checkpoint folder of the result file ``out``."""
    return out.with_name(out.name + ".parts")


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

    def open(self, resume: bool) -> set[int]:
        """Create the folder, or check it belongs to ``spec``; the finished chunk numbers."""
        manifest = self.folder / "sweep.json"
        if self.folder.exists() and not self.finished():
            shutil.rmtree(self.folder)  # an earlier run that stored nothing: start afresh
        if self.folder.exists():
            done = self.finished()
            if not resume:
                raise InputError("--resume", "not given", f"{self.folder.name} holds {len(done)} "
                                 "finished chunks of an earlier run; pass --resume to continue "
                                 "it, or delete that folder to start again")
            try:
                stored = json.loads(manifest.read_text())["fingerprint"]
            except (OSError, ValueError, KeyError):
                stored = None
            if stored != self.spec.fingerprint:
                raise InputError("--resume", self.folder.name, "a checkpoint of this sweep; it "
                                 "belongs to a different sweep definition (delete it, or write "
                                 "to another --out)")
            return done
        self.folder.mkdir(parents=True)
        record = {"fingerprint": self.spec.fingerprint, "n_points": self.spec.n_points,
                  "chunk": self.spec.chunk, "spec": self.spec.source}
        self._write_atomic(manifest, lambda f: f.write(json.dumps(record, indent=1).encode()))
        return set()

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

    def load(self, k: int) -> dict[str, np.ndarray]:
        """The arrays of chunk ``k`` (text arrays as object arrays of str)."""
        with np.load(self.path(k), allow_pickle=False) as data:
            return {name: (data[name].astype(object) if data[name].dtype.kind == "U"
                           else data[name]) for name in data.files}

    def remove(self) -> None:
        """Delete the folder (after the result has been written)."""
        shutil.rmtree(self.folder, ignore_errors=True)

    def _write_atomic(self, target: Path, write: Any) -> None:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", dir=self.folder)
        try:
            with os.fdopen(fd, "wb") as f:
                write(f)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, target)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
