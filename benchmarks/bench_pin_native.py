"""What Pinocchio's dynamics cost called from compiled code, against the Python binding.

Run from the repository root::

    pip install cmeel-eigen                    # Eigen's headers (the pin wheel has none)
    python benchmarks/bench_pin_native.py      # paper robot and uniform10
    python benchmarks/bench_pin_native.py --json native.json

Builds ``benchmarks/native/pin_shim.cpp`` with g++ against the headers and the
``libpinocchio_default`` of the installed pin wheel (its explicit instantiations of
``crba`` and ``nonLinearEffects``, the code ``pin.crba`` and ``pin.nonLinearEffects`` run)
in a temporary folder (about a minute of g++), then for each design:

* checks that the shim's M and nle equal the binding's to the bit on random states;
* times, in the same rounds, bare ``pin.aba`` (the yardstick), ``pin.crba`` +
  ``pin.nonLinearEffects`` through boost::python, and the shim called from a numba loop
  (the per-call cost, without Python).

The difference is what calling Pinocchio from compiled code would save per evaluation of
the closed loop; the rest is Pinocchio's own arithmetic. The shim is a measurement only:
snake_pin does not ship or use it (see the README's "Performance").
"""

from __future__ import annotations

import argparse
import ctypes
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pinocchio as pin

import snake_pin
from snake_pin.pin_data import CRBA_CONVENTION

try:
    from benchmarks.timing import round_robin_costs
except ImportError:  # run as a script from the repository root
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from benchmarks.timing import round_robin_costs

SOURCE = Path(__file__).resolve().parent / "native" / "pin_shim.cpp"
DESIGNS = ("paper", "uniform10")
N_STATES = 200  # random states of the bitwise check
LOOP_CALLS = 100  # shim calls per compiled block
#: The shim's joint type codes by Pinocchio's joint short name.
JOINT_CODES = {"JointModelPlanar": 0, "JointModelRUBZ": 1, "JointModelRZ": 2}
#: The preprocessor definitions of the pin wheel's CMake targets.
DEFINES = ("PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION", "PINOCCHIO_WITH_COLLISION",
           "BOOST_MPL_LIMIT_LIST_SIZE=30", "BOOST_MPL_LIMIT_VECTOR_SIZE=30",
           "BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS")  # fmt: skip


def _prefix() -> Path:
    """The cmeel prefix of the installed pin wheel (include/, lib/)."""
    return Path(pin.__file__).resolve().parents[4]


def build_shim(folder: Path) -> Path:
    """Compile the shim into ``folder``; its path. SystemExit with the missing piece."""
    prefix = _prefix()
    eigen = prefix / "include" / "eigen3"
    if not (eigen / "Eigen" / "Core").is_file():
        raise SystemExit(f"Eigen's headers are not in {eigen}: pip install cmeel-eigen")
    compiler = shutil.which("g++")
    if compiler is None:
        raise SystemExit("g++ not found: a C++17 compiler is needed to build the shim")
    out = folder / "libpin_shim.so"
    command = [compiler, "-O2", "-shared", "-fPIC", "-std=c++17",
               *(f"-D{d}" for d in DEFINES), f"-I{prefix / 'include'}", f"-I{eigen}",
               str(SOURCE), "-o", str(out), f"-L{prefix / 'lib'}", "-lpinocchio_default",
               f"-Wl,-rpath,{prefix / 'lib'}"]  # fmt: skip
    subprocess.run(command, check=True)
    return out


class Shim:
    """The compiled shim for one Pinocchio model (its own Model and Data)."""

    def __init__(self, library: Path, model: pin.Model):
        lib = ctypes.CDLL(str(library))
        lib.snake_shim_new.restype = ctypes.c_void_p
        lib.snake_shim_new.argtypes = [ctypes.c_int] + [ctypes.c_void_p] * 6
        lib.snake_shim_free.argtypes = [ctypes.c_void_p]
        lib.snake_shim_crba_nle.restype = None
        lib.snake_shim_crba_nle.argtypes = [ctypes.c_void_p] * 5
        self.lib, self.crba_nle = lib, lib.snake_shim_crba_nle
        joints = range(1, model.njoints)
        names = [model.joints[i].shortname() for i in joints]
        unknown = sorted(set(names) - set(JOINT_CODES))
        if unknown:
            raise SystemExit(f"the shim knows no joint of type {', '.join(unknown)}")
        inertia = [model.inertias[i] for i in joints]
        self._arrays = [
            np.array([JOINT_CODES[n] for n in names], dtype=np.int32),
            np.array([model.parents[i] for i in joints], dtype=np.int32),
            np.array([np.r_[model.jointPlacements[i].rotation.ravel(),
                            model.jointPlacements[i].translation] for i in joints]),
            np.array([[m.mass, *m.lever, m.inertia[0, 0], m.inertia[0, 1], m.inertia[1, 1],
                       m.inertia[0, 2], m.inertia[1, 2], m.inertia[2, 2]] for m in inertia]),
            np.array(model.armature, dtype=float),
            np.array(model.gravity.vector, dtype=float),
        ]  # fmt: skip
        self.handle = lib.snake_shim_new(len(names), *(a.ctypes.data for a in self._arrays))
        if not self.handle:
            raise SystemExit("the shim could not build the model")

    def __call__(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        nv = len(v)
        M, nle = np.empty((nv, nv)), np.empty(nv)
        self.crba_nle(self.handle, q.ctypes.data, v.ctypes.data, M.ctypes.data, nle.ctypes.data)
        return M, nle

    def close(self) -> None:
        self.lib.snake_shim_free(self.handle)


def _compiled_loop(crba_nle):
    """A numba function calling the shim ``n`` times at (q, v) (no Python between)."""
    from numba import njit

    @njit
    def loop(handle, q, v, M, nle, n):
        total = 0.0
        for _ in range(n):
            crba_nle(handle, q.ctypes, v.ctypes, M.ctypes, nle.ctypes)
            total += M[0, 0]
        return total

    return loop


def measure(library: Path, design: str, rounds: int) -> dict:
    """The bitwise check and the three costs for one design."""
    snake = snake_pin.load(design)
    model, data = snake.model, snake.data
    shim = Shim(library, model)
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(N_STATES):
        q = pin.normalize(model, rng.normal(size=model.nq))
        v = rng.normal(size=model.nv)
        M, nle = shim(q, v)
        dM = M - pin.crba(model, data, q, CRBA_CONVENTION)
        dnle = nle - pin.nonLinearEffects(model, data, q, v)
        worst = max(worst, float(np.max(np.abs(dM))), float(np.max(np.abs(dnle))))
    tau = np.zeros(model.nv)
    M, nle = np.empty((model.nv, model.nv)), np.empty(model.nv)
    loop = _compiled_loop(shim.crba_nle)
    loop(shim.handle, q, v, M, nle, 1)  # compile

    def python_calls():
        pin.crba(model, data, q, CRBA_CONVENTION)
        pin.nonLinearEffects(model, data, q, v)

    fns = {"binding": python_calls,
           "shim_block": lambda: loop(shim.handle, q, v, M, nle, LOOP_CALLS)}  # fmt: skip
    med, _, ref, _ = round_robin_costs(fns, lambda: pin.aba(model, data, q, v, tau), rounds)
    shim.close()
    binding, native = med["binding"], med["shim_block"] / LOOP_CALLS
    return {"design": design, "n_links": snake.n_links, "max_abs_difference": worst,
            "aba_us": ref * 1e6, "binding_us": binding * 1e6, "compiled_us": native * 1e6,
            "binding_aba": binding / ref, "compiled_aba": native / ref,
            "crossing_us": (binding - native) * 1e6}  # fmt: skip


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--designs", nargs="+", default=list(DESIGNS))
    parser.add_argument("--rounds", type=int, default=15)
    parser.add_argument("--json", type=Path, help="write the rows to this file")
    args = parser.parse_args(argv)
    if CRBA_CONVENTION != pin.Convention.WORLD:
        raise SystemExit("the shim calls crba with the WORLD convention, snake_pin does not")
    with tempfile.TemporaryDirectory() as folder:
        library = build_shim(Path(folder))
        rows = [measure(library, d, args.rounds) for d in args.designs]
    print(f"{'design':10s} {'N':>3s} {'max |diff|':>10s} {'aba [us]':>9s} "
          f"{'binding [us]':>12s} {'compiled [us]':>13s} {'binding [aba]':>13s} "
          f"{'compiled [aba]':>14s}")  # fmt: skip
    for r in rows:
        print(f"{r['design']:10s} {r['n_links']:3d} {r['max_abs_difference']:10.3g} "
              f"{r['aba_us']:9.2f} {r['binding_us']:12.2f} {r['compiled_us']:13.2f} "
              f"{r['binding_aba']:13.2f} {r['compiled_aba']:14.2f}")  # fmt: skip
    if args.json is not None:
        tmp = args.json.with_name(args.json.name + ".tmp")
        tmp.write_text(json.dumps(rows, indent=2))
        tmp.replace(args.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
