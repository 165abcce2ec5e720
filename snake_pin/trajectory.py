"""A sampled closed-loop run and how it was made: Trajectory, TrajectoryMeta and its file.

A :class:`Trajectory` holds t, x, xdot (layout of :class:`snake_pin.StateLayout`), the
controller states z and the recorded signals; its :class:`TrajectoryMeta` records the
plant (design or URDF text), its environment, the controller and the solver, enough to
rebuild the plant. Files are ``.npz`` written atomically and read with bounds (a crafted
file gives a SnakePinError, never a traceback or unbounded memory).
"""

from __future__ import annotations

import json
import os
import zipfile
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from .dynamics import Snake
from .errors import SnakePinError
from .io import atomic_write
from .state import StateLayout

__all__ = ["MAX_SAMPLES", "Trajectory", "TrajectoryMeta", "plant_record"]

#: Most samples a trajectory may hold (t_final / dt_sample + 1): about 1.3 GB for N = 64.
MAX_SAMPLES = 10_000_000
_MAX_META_CHARS = 10_000_000
_MAX_ARRAYS = 10_000  # arrays in a trajectory file
_RESERVED = ("t", "x", "xdot", "z", "state_names", "meta")  # names of the file's own arrays
# numpy.savez_compressed(file, *args, allow_pickle=True, **kwds) would take a signal of
# one of these names as its own argument (dropping it, or raising TypeError).
_SAVEZ_KEYWORDS = ("file", "allow_pickle")


@dataclass(frozen=True)
class TrajectoryMeta:
    """How a trajectory was made: enough to rebuild the plant and rerun it.

    Attributes:
        plant: The plant's record: ``n_links``, ``link_names``, ``source`` and either
            ``design`` (the :class:`SnakeDesign` fields) or ``urdf_text``, ``urdf_path``
            and ``head`` (the URDF that was loaded, where from, which end is the head).
        environment: The plant's environment (``Environment.describe()``).
        controller: The controller's description (its ``describe()``).
        solver: method, rtol, atol, max_step, jac_reuse.
        t_final: Duration [s].
        n_rhs: Right-hand-side evaluations (those of the Jacobians included).
        n_jac: Finite-difference Jacobians computed.
        wall_time: Wall time of the integration [s].
        extra: Anything else the caller records (JSON-friendly).
    """

    plant: dict = field(default_factory=dict)
    environment: dict = field(default_factory=dict)
    controller: dict = field(default_factory=dict)
    solver: dict = field(default_factory=dict)
    t_final: float = 0.0
    n_rhs: int = 0
    n_jac: int = 0
    wall_time: float = 0.0
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """JSON-friendly form (what :meth:`Trajectory.save` writes)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def from_dict(cls, data) -> TrajectoryMeta:
        """The meta of :meth:`to_dict`; SnakePinError on anything else."""
        if not isinstance(data, dict):
            raise SnakePinError(f"trajectory meta must be a JSON object, got {type(data).__name__}")
        names = {f.name: f for f in fields(cls)}
        unknown = sorted(set(data) - set(names))
        if unknown:
            raise SnakePinError(f"trajectory meta has unknown entries {unknown}")
        for key in ("plant", "environment", "controller", "solver", "extra"):
            if key in data and not isinstance(data[key], dict):
                raise SnakePinError(f"trajectory meta {key!r} must be a JSON object")
        for key in ("t_final", "n_rhs", "n_jac", "wall_time"):
            if key in data and not isinstance(data[key], (int, float)):
                raise SnakePinError(f"trajectory meta {key!r} must be a number")
        return cls(**data)

    def rebuild_plant(self) -> Snake:
        """The plant's Snake (robot and environment) from this record.

        A URDF plant's ``source`` is the label ``"<recorded PATH>"`` (PATH: the record's
        ``urdf_path``): a trajectory file can name any path, so the viewers do not look
        for meshes in that folder (see :mod:`snake_pin.viz.meshes`).

        Raises:
            SnakePinError: The record holds neither a design nor a URDF.
        """
        from .design import SnakeDesign
        from .environments import environment_from_dict

        env = environment_from_dict(self.environment) if self.environment else None
        if "design" in self.plant:
            design = SnakeDesign(**self.plant["design"])
            return Snake.from_design(design, environment=env)
        head = str(self.plant.get("head", "tip"))
        # The path is the record's word only: the Snake's source is the label
        # "<recorded PATH>", not a file, so no folder of it is trusted (e.g. for meshes).
        label = f"<recorded {self.plant.get('urdf_path', 'URDF')}>"
        if "urdf_text" in self.plant:
            return Snake.from_urdf_text(
                self.plant["urdf_text"], source=label, head=head, environment=env
            )
        if "urdf_path" in self.plant:  # a record without the text: the file, if still there
            from .urdf import read_urdf_text

            kwargs = {} if env is not None else {"c_t": 0.0, "c_n": 0.0}
            text = read_urdf_text(self.plant["urdf_path"])
            return Snake.from_urdf_text(text, source=label, head=head, environment=env, **kwargs)
        raise SnakePinError("the trajectory records neither a design nor a URDF of its plant")


def plant_record(snake: Snake) -> dict:
    """The :attr:`TrajectoryMeta.plant` record of a Snake."""
    from dataclasses import asdict

    out: dict = {
        "n_links": snake.n_links,
        "link_names": list(snake.link_names),
        "source": snake.source,
    }
    if snake.design is not None:
        out["design"] = {k: list(v) if isinstance(v, tuple) else v
                         for k, v in asdict(snake.design).items()}  # fmt: skip
    else:
        out["urdf_text"] = snake.urdf_text
        out["urdf_path"] = snake.source
        out["head"] = "root" if snake.snake_model.head_is_root else "tip"
    return out


@dataclass
class Trajectory:
    """A sampled closed-loop run.

    Attributes:
        t: Sample times (T,) [s].
        x: States (T, N+2), layout of :class:`snake_pin.StateLayout`.
        xdot: Their derivatives (T, N+2).
        z: Controller states (T, n_z).
        state_names: Names of the columns of z.
        signals: Named recorded signals, each (T,) or (T, k).
        meta: The :class:`TrajectoryMeta` (plant, environment, controller, solver).

    The state's parts over the whole run, by name: :attr:`q`, :attr:`theta_n`, :attr:`p`
    and their rates :attr:`q_dot`, :attr:`theta_n_dot`, :attr:`p_dot`.
    """

    t: np.ndarray
    x: np.ndarray
    xdot: np.ndarray
    z: np.ndarray
    state_names: tuple[str, ...] = ()
    signals: dict[str, np.ndarray] = field(default_factory=dict)
    meta: TrajectoryMeta = field(default_factory=TrajectoryMeta)

    @property
    def layout(self) -> StateLayout:
        """The :class:`StateLayout` of x."""
        return StateLayout(self.x.shape[1] - 2)

    @property
    def q(self) -> np.ndarray:
        """Joint angles (T, N-1) [rad]."""
        return self.layout.joint_angles(self.x)

    @property
    def q_dot(self) -> np.ndarray:
        """Joint rates (T, N-1) [rad/s]."""
        return self.layout.joint_angles(self.xdot)

    @property
    def theta_n(self) -> np.ndarray:
        """Head angle theta_N (T,) [rad]."""
        return self.layout.head_angle(self.x)

    @property
    def theta_n_dot(self) -> np.ndarray:
        """Head angle rate (T,) [rad/s]."""
        return self.layout.head_angle(self.xdot)

    @property
    def p(self) -> np.ndarray:
        """CM position (T, 2) [m], WORLD."""
        return self.layout.cm_position(self.x)

    @property
    def p_dot(self) -> np.ndarray:
        """CM velocity (T, 2) [m/s], WORLD."""
        return self.layout.cm_position(self.xdot)

    @property
    def link_angles(self) -> np.ndarray:
        """Absolute link angles (T, N) [rad], tail first."""
        return self.layout.link_angles(self.x)

    def __getattr__(self, name: str):
        # controller states and signals by name: traj.phi_o, traj.theta_ref ...
        if name.startswith("__"):
            raise AttributeError(name)
        names = self.__dict__.get("state_names", ())
        if name in names:
            return self.z[:, names.index(name)]
        sig = self.__dict__.get("signals", {})
        if name in sig:
            return sig[name]
        raise AttributeError(f"Trajectory has no field, state or signal {name!r}")

    @property
    def n_links(self) -> int:
        """Number of links N."""
        return self.x.shape[1] - 2

    def save(self, path: str | os.PathLike) -> Path:
        """Write to ``.npz`` atomically (a temporary file in the same folder, then a
        rename): arrays t, x, xdot, z, the signals, ``state_names``
        and ``meta`` (JSON text of :meth:`TrajectoryMeta.to_dict`); each signal once, by its
        name (a signal may not take one of those six names, nor ``file`` or
        ``allow_pickle``, the keywords of numpy.savez_compressed)."""
        path = Path(path)
        arrays = {"t": self.t, "x": self.x, "xdot": self.xdot, "z": self.z}
        for name, value in self.signals.items():
            if name in _RESERVED or name in arrays:
                raise SnakePinError(f"a signal cannot be named {name!r} (reserved in the file)")
            if name in _SAVEZ_KEYWORDS:
                raise SnakePinError(
                    f"a signal cannot be named {name!r} (a keyword of numpy.savez_compressed)"
                )
            arrays[name] = value
        arrays["state_names"] = np.array(self.state_names, dtype=str)
        arrays["meta"] = np.array(json.dumps(self.meta.to_dict(), allow_nan=True))
        atomic_write(
            path, lambda f: np.savez_compressed(f, allow_pickle=True, **arrays), binary=True
        )
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> Trajectory:
        """Read a trajectory written by :meth:`save`.

        Raises:
            SnakePinError: The file is missing, truncated, not an ``.npz`` or not
                a trajectory (the message says which file and why).
        """
        try:
            with np.load(path, allow_pickle=False) as data:
                if not hasattr(data, "files"):
                    raise ValueError("not an .npz archive")
                if len(data.files) > _MAX_ARRAYS:
                    raise ValueError(f"more than {_MAX_ARRAYS} arrays")
                signals = {k: data[k] for k in data.files if k not in _RESERVED}
                t, x, xdot, z = (np.asarray(data[k], dtype=float) for k in ("t", "x", "xdot", "z"))
                names = tuple(str(s) for s in np.atleast_1d(data["state_names"]))
                meta_text = str(data["meta"])
        except (OSError, KeyError, ValueError, TypeError, zipfile.BadZipFile, EOFError) as exc:
            reason: object = exc
            if "allow_pickle" in str(exc):  # numpy's message for a file that is not .npz
                reason = "not an .npz archive"
            raise SnakePinError(f"cannot read trajectory {path}: {reason}") from None
        if t.ndim != 1 or x.ndim != 2 or x.shape[0] != len(t) or x.shape[1] < 4:
            raise SnakePinError(f"cannot read trajectory {path}: t must be (T,), x (T, N+2)")
        if xdot.shape != x.shape or z.ndim != 2 or z.shape != (len(t), len(names)):
            raise SnakePinError(f"cannot read trajectory {path}: xdot, z do not fit t and x")
        for name, value in signals.items():
            if value.ndim == 0 or value.shape[0] != len(t):
                raise SnakePinError(f"cannot read trajectory {path}: signal {name!r} has shape "
                                    f"{value.shape}, not ({len(t)}, ...)")  # fmt: skip
        if len(meta_text) > _MAX_META_CHARS:
            raise SnakePinError(
                f"cannot read trajectory {path}: meta is over {_MAX_META_CHARS} chars"
            )
        try:
            meta = TrajectoryMeta.from_dict(json.loads(meta_text))
        except (ValueError, RecursionError, TypeError, SnakePinError) as exc:
            raise SnakePinError(f"cannot read trajectory {path}: bad meta ({exc})") from None
        return cls(t=t, x=x, xdot=xdot, z=z, state_names=names, signals=signals, meta=meta)
