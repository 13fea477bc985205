"""The compiled-code cache runs only code nobody else could have written.

Each planted module writes a marker file when it runs; the tests assert that the marker
never appears, that the module loaded is the one asked for, and where it came from.
"""

from __future__ import annotations

import hashlib
import os
import stat
import sys
import tempfile
from pathlib import Path

import pytest

from shimmylab import _cache
from shimmylab._cache import cache_dir, load_generated, load_keyed, source_key

ROOT = hasattr(os, "geteuid") and os.geteuid() == 0
OTHER_UID = 4242  # a user that is not us


@pytest.fixture
def env(tmp_path, monkeypatch):
    """A clean slate: nothing checked yet, the system temporary folder in ``tmp_path``."""
    monkeypatch.setattr(_cache, "_CHECKED", {})
    temp = tmp_path / "systemp"
    temp.mkdir(mode=0o700)
    monkeypatch.setattr(tempfile, "tempdir", str(temp))
    monkeypatch.delenv("SHIMMYLAB_CACHE_DIR", raising=False)
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    before = set(sys.modules)
    yield monkeypatch
    for name in set(sys.modules) - before:
        if name.startswith("_shimmylab_test_cache_"):
            del sys.modules[name]


def _planted(marker: Path) -> str:
    return f"open({str(marker)!r}, 'w').write('ran')\nVALUE = 'planted'\n"


def _plant_keyed(folder: Path, name: str, marker: Path) -> None:
    """A planted module with a sidecar that matches it, as an attacker would leave it."""
    folder.mkdir(parents=True, exist_ok=True)
    code = _planted(marker).encode()
    (folder / f"{name}.py").write_bytes(code)
    (folder / f"{name}.sha256").write_text(hashlib.sha256(code).hexdigest() + "\n")


def _use(env, folder: Path) -> None:
    env.setenv("SHIMMYLAB_CACHE_DIR", str(folder))


def _refused(capfd, folder: Path, why: str) -> Path:
    """cache_dir() refuses ``folder`` for ``why``: one warning line, a private folder."""
    used = cache_dir()
    err = capfd.readouterr().err.strip().splitlines()
    assert len(err) == 1 and why in err[0] and str(folder) in err[0], err
    assert used != Path(os.path.realpath(folder))
    assert used.name.startswith("shimmylab-cache-")
    assert stat.S_IMODE(used.stat().st_mode) == 0o700
    assert os.environ["SHIMMYLAB_CACHE_DIR"] == str(used)  # for the processes it starts
    return used


def test_planted_module_in_the_old_fixed_fallback_is_never_run(env, tmp_path, capfd):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    _use(env, blocker / "cache")  # cannot be created: the fallback is taken
    old = Path(tempfile.gettempdir()) / f"shimmylab-{os.getuid()}"  # the old fixed name
    marker = tmp_path / "planted-ran"
    key = "0123456789abcdef"
    _plant_keyed(old, f"_shimmylab_test_cache_keyed_{key}", marker)
    source = "VALUE = 'generated'\n"
    (old / f"_shimmylab_test_cache_gen_{source_key(source)}.py").write_text(_planted(marker))

    used = _refused(capfd, blocker / "cache", "cannot be created")
    keyed = load_keyed("test_cache_keyed", key, lambda: "VALUE = 'keyed'\n")
    generated = load_generated("test_cache_gen", source)
    assert not marker.exists()
    assert (keyed.VALUE, generated.VALUE) == ("keyed", "generated")
    assert Path(keyed.__file__).parent == used != old
    assert cache_dir() == used  # checked once; the same folder for the whole process


@pytest.mark.parametrize("mode", [0o777, 0o775, 0o757])
def test_cache_folder_others_can_write_is_not_used(env, tmp_path, capfd, mode):
    folder = tmp_path / "cache"
    marker = tmp_path / "planted-ran"
    _plant_keyed(folder, "_shimmylab_test_cache_shared_0123456789abcdef", marker)
    folder.chmod(mode)
    _use(env, folder)
    _refused(capfd, folder, "others can write in it")
    module = load_keyed("test_cache_shared", "0123456789abcdef", lambda: "VALUE = 'ours'\n")
    assert module.VALUE == "ours" and not marker.exists()


@pytest.mark.skipif(not ROOT, reason="giving a folder to another user needs root")
def test_folder_of_another_user_is_refused_even_for_root(env, tmp_path, capfd):
    folder = tmp_path / "theirs"
    marker = tmp_path / "planted-ran"
    _plant_keyed(folder, "_shimmylab_test_cache_theirs_0123456789abcdef", marker)
    folder.chmod(0o755)
    os.chown(folder, OTHER_UID, OTHER_UID)
    _use(env, folder)
    _refused(capfd, folder, f"belongs to user {OTHER_UID}")
    assert load_keyed("test_cache_theirs", "0123456789abcdef", lambda: "VALUE = 1\n").VALUE == 1
    assert not marker.exists()


@pytest.mark.skipif(not ROOT, reason="giving a folder to another user needs root")
def test_folder_inside_a_folder_of_another_user_is_refused(env, tmp_path, capfd):
    parent = tmp_path / "theirs"
    parent.mkdir(mode=0o755)
    folder = parent / "cache"
    folder.mkdir(mode=0o700)
    os.chown(parent, OTHER_UID, OTHER_UID)  # they can rename our folder and put theirs
    _use(env, folder)
    _refused(capfd, folder, f"{parent} belongs to user {OTHER_UID}")


def test_parent_others_can_write_is_refused_unless_sticky(env, tmp_path, capfd):
    shared = tmp_path / "shared"
    shared.mkdir()
    folder = shared / "cache"
    _use(env, folder)
    shared.chmod(0o777)  # anybody can swap our folder for theirs
    _refused(capfd, folder, "not sticky")
    env.setattr(_cache, "_CHECKED", {})
    env.setenv("SHIMMYLAB_CACHE_DIR", str(folder))
    shared.chmod(0o1777)  # like /tmp: others cannot rename what is ours
    assert cache_dir() == folder and capfd.readouterr().err == ""
    assert stat.S_IMODE(folder.stat().st_mode) == 0o700  # created private


def test_generated_file_that_does_not_match_its_name_is_rewritten(env, tmp_path):
    _use(env, tmp_path / "cache")
    marker = tmp_path / "planted-ran"
    source = "VALUE = 'generated'\n"
    path = cache_dir() / f"_shimmylab_test_cache_mismatch_{source_key(source)}.py"
    path.write_text(_planted(marker))
    assert load_generated("test_cache_mismatch", source).VALUE == "generated"
    assert not marker.exists() and path.read_text() == source


@pytest.mark.parametrize("sidecar", ["other content", None])
def test_keyed_file_that_does_not_match_its_hash_is_regenerated(env, tmp_path, sidecar):
    _use(env, tmp_path / "cache")
    marker = tmp_path / "planted-ran"
    name = "_shimmylab_test_cache_keymis_0123456789abcdef"
    path = cache_dir() / f"{name}.py"
    path.write_text(_planted(marker))
    if sidecar is not None:  # the hash of something else; None: an old file without one
        path.with_suffix(".sha256").write_text(hashlib.sha256(sidecar.encode()).hexdigest())
    calls = []

    def make() -> str:
        calls.append(1)
        return "VALUE = 'regenerated'\n"

    module = load_keyed("test_cache_keymis", "0123456789abcdef", make)
    assert module.VALUE == "regenerated" and not marker.exists() and calls == [1]
    assert path.read_text() == "VALUE = 'regenerated'\n"
    assert path.with_suffix(".sha256").read_text().strip() == \
        hashlib.sha256(b"VALUE = 'regenerated'\n").hexdigest()


def test_warm_keyed_module_is_loaded_without_generating(env, tmp_path):
    _use(env, tmp_path / "cache")
    calls = []

    def make() -> str:
        calls.append(1)
        return "VALUE = 7\n"

    assert load_keyed("test_cache_warm", "0123456789abcdef", make).VALUE == 7
    del sys.modules["_shimmylab_test_cache_warm_0123456789abcdef"]  # as a new process
    env.setattr(_cache, "_CHECKED", {})
    assert load_keyed("test_cache_warm", "0123456789abcdef", make).VALUE == 7
    assert calls == [1]


def test_numba_cache_others_could_reach_is_made_private(env, tmp_path):
    folder = tmp_path / "cache"
    pycache = folder / "__pycache__"
    pycache.mkdir(parents=True)
    folder.chmod(0o755)
    (pycache / "kept.nbi").write_bytes(b"ours")
    (pycache / "kept.nbi").chmod(0o644)
    (pycache / "changed.nbc").write_bytes(b"someone could have written this")
    (pycache / "changed.nbc").chmod(0o666)
    _use(env, folder)
    assert cache_dir() == folder
    assert stat.S_IMODE(pycache.stat().st_mode) == 0o700
    assert sorted(p.name for p in pycache.iterdir()) == ["kept.nbi"]
    pycache.chmod(0o777)  # a __pycache__ others could write: nothing in it is kept
    env.setattr(_cache, "_CHECKED", {})
    assert cache_dir() == folder and not any(pycache.iterdir())


def test_threads_never_take_a_half_run_module(env):
    """Eight threads load one new generated module at once: each gets it complete (a module
    is in sys.modules before its code has run; without the lock some threads took it from
    there empty)."""
    import threading
    import time
    import uuid

    source = f"import time\ntime.sleep(0.2)\nTAG = {uuid.uuid4().hex!r}\n"
    got: list[object] = []
    start = threading.Barrier(8)

    def load(k: int) -> None:
        start.wait()
        time.sleep(0.02 * k)  # (the later ones arrive while the first one runs it)
        got.append(getattr(load_generated("threads", source), "TAG", None))

    threads = [threading.Thread(target=load, args=(k,)) for k in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(got) == 8 and len(set(got)) == 1 and got[0] is not None
