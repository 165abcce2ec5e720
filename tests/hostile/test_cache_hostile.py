"""The compiled-kernel cache runs no other user's pickles and survives corrupt entries.

Issue 22: the fallback cache folder ``$TMPDIR/snake_pin-numba-<uid>`` was used whoever had
created it, so another local user could plant ``.nbi`` pickles that the next run loaded
(code execution); and a truncated or garbage cache file stopped every later run with a
traceback.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import shutil
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
NOBODY = 65534  # the victim
OTHER = 65533  # the attacker

CODE = """
import json, sys, warnings, numpy as np
sys.path.insert(0, {root!r})
# an editable install's finder would import the repository's snake_pin instead of the copy
sys.meta_path = [f for f in sys.meta_path if "editable" not in repr(f).lower()]
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    import snake_pin
    from snake_pin import kernels
    dy, ok = kernels.stack_derivative(np.arange(3.0), np.arange(3.0) + 10.0, np.array([7.0]))
f = kernels.stack_derivative
print(json.dumps({{"file": snake_pin.__file__, "dy": dy.tolist(), "ok": bool(ok),
    "warnings": [str(w.message) for w in caught if "cache" in str(w.message)],
    "cache": f.stats.cache_path, "hits": sum(f.stats.cache_hits.values())}}))
"""
EXPECTED = [0.0, 1.0, 2.0, 10.0, 11.0, 12.0, 7.0]


def _run(code_root: Path, env: dict[str, str], as_nobody: bool) -> dict:
    prefix = ["setpriv", f"--reuid={NOBODY}", f"--regid={NOBODY}", "--clear-groups"]
    cmd = [*(prefix if as_nobody else []), sys.executable, "-c", CODE.format(root=str(code_root))]
    run = subprocess.run(cmd, cwd="/", env=env, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert len(run.stderr.strip().splitlines()) < 5, run.stderr  # no traceback
    out = json.loads(run.stdout.strip().splitlines()[-1])
    assert out["file"].startswith(str(code_root))
    np.testing.assert_allclose(out["dy"], EXPECTED, rtol=0, atol=0)
    assert out["ok"] is True
    return out


# -- another user's folder in the temporary directory -----------------------------------


def _needs_root_and_setpriv() -> None:
    if not hasattr(os, "geteuid") or os.geteuid() != 0 or shutil.which("setpriv") is None:
        pytest.skip("needs root and setpriv to run as an unprivileged user")


@pytest.fixture
def shared(tmp_path_factory):
    """A read-only copy of the package, a sticky world-writable temporary directory (like
    /tmp, but this test's own) and the environment of a user with no writable home."""
    _needs_root_and_setpriv()
    base = Path(tempfile.mkdtemp(prefix="snake_pin_cache_hostile_"))  # not in root's 700
    base.chmod(0o755)
    site, tmp = base / "site", base / "tmp"
    shutil.copytree(REPO / "snake_pin", site / "snake_pin",
                    ignore=shutil.ignore_patterns("__pycache__"))  # fmt: skip
    shutil.copytree(REPO / "urdf", site / "urdf")
    for p in [site, *site.rglob("*")]:
        p.chmod(0o555 if p.is_dir() else 0o444)
    tmp.mkdir()
    tmp.chmod(0o1777)
    env = {k: v for k, v in os.environ.items() if not k.startswith(("NUMBA_", "XDG_"))}
    env.pop("PYTHONPATH", None)
    env.update(HOME="/nonexistent", TMPDIR=str(tmp))
    probe = subprocess.run(
        ["setpriv", f"--reuid={NOBODY}", f"--regid={NOBODY}", "--clear-groups",
         sys.executable, "-c", "import numpy, numba, pinocchio"],
        cwd="/", env=env, capture_output=True, timeout=120,
    )  # fmt: skip
    if probe.returncode != 0:
        pytest.skip("this interpreter's packages are not readable by an unprivileged user")
    yield base, site, tmp, env
    for p in [base, *base.rglob("*")]:
        if not p.is_symlink():
            p.chmod(0o755 if p.is_dir() else 0o644)
    shutil.rmtree(base)


def _plant_payload(folder: Path, site: Path, marker: Path) -> None:
    """What an attacker writes: the index numba would load for stack_derivative, whose
    first pickle creates ``marker`` when loaded."""
    import snake_pin.kernels as k

    src = site / "snake_pin"
    sub = folder / f"snake_pin_{hashlib.sha1(str(src).encode()).hexdigest()}"
    sub.mkdir(mode=0o777)
    sub.chmod(0o777)
    lineno = k.stack_derivative.py_func.__code__.co_firstlineno
    v = sys.version_info
    name = f"kernels.stack_derivative-{lineno}.py{v[0]}{v[1]}{sys.abiflags}.nbi"
    payload = (exec, (f"open({str(marker)!r}, 'w').write('planted code ran')",))

    class Payload:
        def __reduce__(self):
            return payload

    (sub / name).write_bytes(pickle.dumps(Payload()))
    (sub / name).chmod(0o666)


def _planted_folder(tmp: Path, kind: str) -> Path:
    """The victim's cache folder, created first by the attacker (or loosened)."""
    victim = tmp / f"snake_pin-numba-{NOBODY}"
    if kind == "symlink":
        target = tmp / "attacker"
        target.mkdir()
        os.chown(target, OTHER, OTHER)
        target.chmod(0o777)
        victim.symlink_to(target)
        return target
    victim.mkdir()
    owner = {"root_0777": 0, "other_0777": OTHER, "own_0755": NOBODY}[kind]
    os.chown(victim, owner, owner)
    victim.chmod(0o755 if kind == "own_0755" else 0o777)
    return victim


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["root_0777", "other_0777", "symlink", "own_0755"])
def test_a_folder_another_user_could_write_is_refused(shared, kind):
    base, site, tmp, env = shared
    folder = _planted_folder(tmp, kind)
    marker = tmp / "marker"  # where the payload, run by the victim, can write
    if kind != "own_0755":
        _plant_payload(folder, site, marker)
    before = sorted(str(p) for p in folder.rglob("*"))
    out = _run(site, env, as_nobody=True)
    assert not marker.exists(), "the planted pickle was loaded and ran"
    assert sorted(str(p) for p in folder.rglob("*")) == before  # nothing written into it
    assert out["cache"] is None  # numba's NullCache: compiled in memory
    assert len(out["warnings"]) == 1, out["warnings"]
    assert f"snake_pin-numba-{NOBODY}" in out["warnings"][0]


@pytest.mark.slow
def test_a_swappable_temporary_directory_is_refused(shared):
    """TMPDIR in a folder others may write to without the sticky bit: they could rename the
    private folder away and put theirs in its place."""
    base, site, tmp, env = shared
    loose = base / "loose"
    loose.mkdir()
    os.chown(loose, OTHER, OTHER)
    loose.chmod(0o777)
    out = _run(site, {**env, "TMPDIR": str(loose)}, as_nobody=True)
    assert out["cache"] is None  # numba's NullCache: compiled in memory
    assert len(out["warnings"]) == 1 and str(loose) in out["warnings"][0]
    assert not (loose / f"snake_pin-numba-{NOBODY}").exists()


@pytest.mark.slow
def test_the_private_folder_is_created_700_and_used(shared):
    base, site, tmp, env = shared
    first = _run(site, env, as_nobody=True)
    folder = tmp / f"snake_pin-numba-{NOBODY}"
    st = folder.lstat()
    assert (st.st_uid, st.st_mode & 0o7777) == (NOBODY, 0o700)
    assert first["cache"].startswith(str(folder)) and first["warnings"] == []
    second = _run(site, env, as_nobody=True)
    assert second["hits"] == 1 and second["warnings"] == []


# -- the checks themselves, in this process ---------------------------------------------


@pytest.fixture
def checks(monkeypatch):
    from snake_pin import compile as c

    monkeypatch.setattr(c, "_ROOTS", {})
    monkeypatch.setattr(c, "_WARNED", set())
    return c


def test_the_checks_accept_a_fresh_private_folder(tmp_path, checks):
    tmp_path.chmod(0o1777)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = checks._trusted_root(str(tmp_path / "mine"), private=True)
    assert got == os.path.realpath(tmp_path / "mine")
    assert (tmp_path / "mine").stat().st_mode & 0o7777 == 0o700


@pytest.mark.parametrize("mode", [0o777, 0o750, 0o701])
def test_the_checks_refuse_a_loose_private_folder_with_one_warning(tmp_path, checks, mode):
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine").chmod(mode)
    with pytest.warns(checks.CompileCacheWarning) as caught:
        for _ in range(3):
            assert checks._trusted_root(str(tmp_path / "mine"), private=True) is None
    assert len(caught) == 1 and "open to others" in str(caught[0].message)


def test_the_checks_refuse_a_symlink_and_a_writable_parent(tmp_path, checks):
    (tmp_path / "elsewhere").mkdir(mode=0o700)
    (tmp_path / "link").symlink_to(tmp_path / "elsewhere")
    with pytest.warns(checks.CompileCacheWarning, match="symbolic link"):
        assert checks._trusted_root(str(tmp_path / "link"), private=True) is None
    (tmp_path / "open").mkdir()
    (tmp_path / "open").chmod(0o777)  # not sticky
    with pytest.warns(checks.CompileCacheWarning, match="writable by others"):
        assert checks._trusted_root(str(tmp_path / "open" / "numba")) is None


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() != 0, reason="needs root")
def test_the_checks_refuse_another_owner(tmp_path, checks):
    (tmp_path / "theirs").mkdir(mode=0o700)
    os.chown(tmp_path / "theirs", OTHER, OTHER)
    with pytest.warns(checks.CompileCacheWarning, match=f"owned by uid {OTHER}"):
        assert checks._trusted_root(str(tmp_path / "theirs"), private=True) is None
    with pytest.warns(checks.CompileCacheWarning, match=f"owned by uid {OTHER}"):
        assert checks._trusted_root(str(tmp_path / "theirs" / "numba")) is None


# -- corrupt cache files ----------------------------------------------------------------


def _cache_env(cache: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    env["NUMBA_CACHE_DIR"] = str(cache)
    return env


@pytest.fixture(scope="module")
def warm_cache(tmp_path_factory):
    """A cache folder (NUMBA_CACHE_DIR) holding stack_derivative's entries."""
    cache = tmp_path_factory.mktemp("warm") / "cache"
    first = _run(REPO, _cache_env(cache), as_nobody=False)
    assert first["cache"].startswith(str(cache)) and first["hits"] == 0
    return cache


@pytest.mark.slow
@pytest.mark.parametrize("damage", ["truncated_index", "empty_index", "garbage_data"])
def test_a_corrupt_entry_is_dropped_and_recompiled_once(tmp_path, warm_cache, damage):
    cache = tmp_path / "cache"
    shutil.copytree(warm_cache, cache)
    env = _cache_env(cache)
    (index,) = cache.rglob("kernels.stack_derivative-*.nbi")
    (data,) = cache.rglob("kernels.stack_derivative-*.nbc")
    if damage == "truncated_index":
        index.write_bytes(index.read_bytes()[:20])
    elif damage == "empty_index":
        index.write_bytes(b"")
    else:
        data.write_bytes(b"garbage\n" * 100)
    second = _run(REPO, env, as_nobody=False)
    assert second["hits"] == 0  # recompiled
    assert len(second["warnings"]) == 1 and "could not be loaded" in second["warnings"][0]
    assert str(index) in second["warnings"][0]
    third = _run(REPO, env, as_nobody=False)  # the fresh entry is loaded, silently
    assert third["hits"] == 1 and third["warnings"] == []
