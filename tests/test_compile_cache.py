"""The compiled kernels load from a read-only install with no writable home (issue 9)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]

CODE = """
import json, sys, numpy as np
sys.path.insert(0, {root!r})
# an editable install's finder would import the repository's snake_pin instead of the copy
sys.meta_path = [f for f in sys.meta_path if "editable" not in repr(f).lower()]
import snake_pin
from snake_pin import kernels
s = snake_pin.load("paper")
xddot = s.forward_dynamics(s.straight_state(0.3), np.full(6, 0.1), np.ones(3))
used = {{f.stats.cache_path for f in vars(kernels).values() if getattr(f, "overloads", None)}}
print(json.dumps([snake_pin.__file__, xddot.tolist(), sorted(map(str, used))]))
"""


@pytest.mark.skipif(
    not hasattr(os, "geteuid") or os.geteuid() != 0 or shutil.which("setpriv") is None,
    reason="needs root and setpriv to run as an unprivileged user",
)
@pytest.mark.slow
def test_read_only_install_and_home_fall_back_cleanly(tmp_path):
    # pytest's tmp_path sits in a folder only root can enter: the copy goes to /tmp
    base = Path(tempfile.mkdtemp(prefix="snake_pin_readonly_"))
    base.chmod(0o755)
    try:
        _check_read_only_copy(base / "site")
    finally:
        for p in [base, *base.rglob("*")]:
            p.chmod(0o755 if p.is_dir() else 0o644)
        shutil.rmtree(base)


def _check_read_only_copy(root: Path) -> None:
    shutil.copytree(REPO / "snake_pin", root / "snake_pin",
                    ignore=shutil.ignore_patterns("__pycache__"))  # fmt: skip
    shutil.copytree(REPO / "urdf", root / "urdf")
    for p in [root, *root.rglob("*")]:  # read-only for everyone
        p.chmod(0o555 if p.is_dir() else 0o444)
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    env["HOME"] = "/nonexistent"
    env["TMPDIR"] = str(root.parent / "tmp")  # this test's own /tmp: sticky, world-writable
    (root.parent / "tmp").mkdir()
    (root.parent / "tmp").chmod(0o1777)
    probe = subprocess.run(
        ["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups", sys.executable, "-c",
         "import numpy, numba, pinocchio"],
        cwd="/", env=env, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    if probe.returncode != 0:
        pytest.skip("this interpreter's packages are not readable by an unprivileged user")
    run = subprocess.run(
        ["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups", sys.executable, "-c",
         CODE.format(root=str(root))],
        cwd="/", env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    where, values, cache = json.loads(run.stdout.strip().splitlines()[-1])
    assert where.startswith(str(root))  # the read-only copy was imported, not the repository
    import snake_pin

    s = snake_pin.load("paper")
    expected = s.forward_dynamics(s.straight_state(0.3), np.full(6, 0.1), np.ones(3))
    np.testing.assert_allclose(values, expected, rtol=1e-14, atol=0)
    private = root.parent / "tmp" / "snake_pin-numba-65534"  # the temporary fallback
    assert cache and all(c.startswith(str(private) + os.sep) for c in cache), cache
    assert private.lstat().st_mode & 0o7777 == 0o700
    assert not any(root.rglob("*.nbi"))  # nothing was written into the install


@pytest.mark.slow
def test_no_cache_location_at_all_compiles_in_memory(tmp_path):
    """With no usable cache locator (numba's own setting), the kernels still load and give
    the same numbers: compiled in memory at the first call."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    env["NUMBA_CACHE_LOCATOR_CLASSES"] = "numba.core.caching.ZipCacheLocator"  # never applies
    code = CODE.format(root=str(REPO))
    run = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=300)  # fmt: skip
    assert run.returncode == 0, run.stderr
    _, values, cache = json.loads(run.stdout.strip().splitlines()[-1])
    assert cache == ["None"]  # no cache folder: compiled in memory
    import snake_pin

    s = snake_pin.load("paper")
    expected = s.forward_dynamics(s.straight_state(0.3), np.full(6, 0.1), np.ones(3))
    np.testing.assert_allclose(values, expected, rtol=1e-14, atol=0)


def test_entry_points_are_kept_per_kernel_and_types():
    """entry_point returns the one function per (kernel, numba types), and it computes the
    kernel's result; other types get another function."""
    from numba import types

    from snake_pin.compile import entry_point
    from snake_pin.kernels import stack_derivative

    vector = types.Array(types.float64, 1, "A")
    first = entry_point(stack_derivative, vector, vector, vector)
    assert entry_point(stack_derivative, vector, vector, vector) is first
    contiguous = types.Array(types.float64, 1, "C")
    assert entry_point(stack_derivative, contiguous, contiguous, contiguous) is not first
    dy, finite = first(np.ones(2), np.full(2, 2.0), np.full(1, 3.0))
    np.testing.assert_array_equal(dy, [1.0, 1.0, 2.0, 2.0, 3.0])
    assert finite


def test_record_type_is_numbas_typeof_for_every_field_kind():
    """record_type gives numba.typeof's type for records whose fields differ only in what
    the type depends on (layout, writability, dimensions, dtype, int range), and for a field
    kind it does not key on (a tuple)."""
    from typing import NamedTuple

    from numba import typeof

    from snake_pin.compile import record_type

    class Record(NamedTuple):
        a: object
        b: object

    readonly = np.zeros(3)
    readonly.setflags(write=False)
    values = [np.zeros(3), readonly, np.zeros(6)[::2], np.zeros((2, 2)), np.zeros((2, 2)).T,
              np.zeros(3, dtype=np.int64), np.zeros(3, dtype=np.float32), 1.5, 3, 2**63,
              True, np.float64(2.0), (1.0, 2.0)]  # fmt: skip
    types_seen = set()
    for a in values:
        for b in (0.5, np.ones(2)):
            record = Record(a, b)
            assert record_type(record) == typeof(record), record
            assert record_type(record) == typeof(record)  # the kept type
            types_seen.add(typeof(record))
    assert len(types_seen) == 2 * (len(values) - 1)  # 1.5 and np.float64(2.0): float64
