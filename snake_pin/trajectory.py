"""A sampled closed-loop run and how it was made: Trajectory, TrajectoryMeta and its file.

A :class:`Trajectory` holds t, x, xdot (layout of :class:`snake_pin.StateLayout`), the
controller states z and the recorded signals; its :class:`TrajectoryMeta` records the
plant (design or URDF text), its environment, the controller and the solver, enough to
rebuild the plant. Files are ``.npz`` written atomically and read with bounds (a crafted
file gives a SnakePinError, never a traceback or unbounded memory).
"""

from __future__ import annotations

import functools
import json
import os
import zipfile
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .contact.record import ContactRecord
from .design import MAX_LINKS
from .dynamics import Snake
from .errors import SnakePinError
from .io import atomic_write
from .npz import ArrayHeader, read_npz
from .state import StateLayout

if TYPE_CHECKING:
    import pandas as pd

__all__ = [
    "MAX_SAMPLES",
    "MAX_STATE_WIDTH",
    "MAX_TRAJECTORY_BYTES",
    "MAX_TRAJECTORY_VALUES",
    "Trajectory",
    "TrajectoryMeta",
    "plant_record",
]

#: Most samples a trajectory may hold (t_final / dt_sample + 1); its file must also keep
#: within MAX_TRAJECTORY_BYTES.
MAX_SAMPLES = 10_000_000
#: Widest state x (and xdot) of a trajectory file: N + 2 for N = MAX_LINKS links.
MAX_STATE_WIDTH = MAX_LINKS + 2
#: Most bytes the arrays of a trajectory file may declare uncompressed (1 GB), checked
#: before any of them is decompressed.
MAX_TRAJECTORY_BYTES = 1_000_000_000
#: Most numbers (elements of t, x, xdot, z and the signals together) of a trajectory
#: file: MAX_TRAJECTORY_BYTES as float64.
MAX_TRAJECTORY_VALUES = MAX_TRAJECTORY_BYTES // 8
_MAX_META_CHARS = 10_000_000
_MAX_ARRAYS = 10_000  # arrays in a trajectory file
_RESERVED = ("t", "x", "xdot", "z", "state_names", "meta")  # names of the file's own arrays
# the arrays of a hybrid run's contact record (ContactRecord.arrays)
_CONTACT = ("contact_alpha", "contact_force", "contact_impacts", "contact_summary")
_MAX_IMPACT_ROWS = 10_000_000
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
        _check_plant(data.get("plant", {}))
        return cls(**data)

    def rebuild_plant(self) -> Snake:
        """The plant's Snake (robot and environment) from this record.

        A URDF plant's ``source`` is the label ``"<recorded PATH>"`` (PATH: the record's
        ``urdf_path``): a trajectory file can name any path, so the viewers do not look
        for meshes in that folder (see :mod:`snake_pin.viz.meshes`).

        Raises:
            SnakePinError: The record holds neither a design nor a URDF, or an entry of
                the wrong type (the message names it).
        """
        from .design import SnakeDesign
        from .environments import environment_from_dict

        _check_plant(self.plant)
        env = environment_from_dict(self.environment) if self.environment else None
        if "design" in self.plant:
            try:
                design = SnakeDesign(**self.plant["design"])
            except TypeError as exc:  # a required field missing
                raise SnakePinError(f"trajectory meta plant 'design': {exc}") from None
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


_PLANT_ENTRIES = {  # entry of a plant record: (its type, how the message names it)
    "n_links": (int, "an integer"),
    "link_names": (list, "a list of names"),
    "source": (str, "a string"),
    "design": (dict, "a JSON object of SnakeDesign fields"),
    "urdf_text": (str, "a string"),
    "urdf_path": (str, "a string"),
    "head": (str, "'tip' or 'root'"),
}


def _check_plant(plant: dict) -> None:
    """SnakePinError, naming the entry, for a plant record entry of the wrong type."""
    from .design import SnakeDesign

    if not isinstance(plant, dict):
        raise SnakePinError("trajectory meta 'plant' must be a JSON object")
    for key, (kind, said) in _PLANT_ENTRIES.items():
        value = plant.get(key)
        if key in plant and (not isinstance(value, kind) or isinstance(value, bool)):
            raise SnakePinError(
                f"trajectory meta plant {key!r} must be {said}, got {type(value).__name__}"
            )
    if plant.get("head", "tip") not in ("tip", "root"):
        raise SnakePinError("trajectory meta plant 'head' must be 'tip' or 'root'")
    if not all(isinstance(name, str) for name in plant.get("link_names", ())):
        raise SnakePinError("trajectory meta plant 'link_names' must be a list of names")
    known = {f.name for f in fields(SnakeDesign) if f.init}
    unknown = sorted(set(plant.get("design", {})) - known)
    if unknown:
        shown = ", ".join(repr(k) for k in unknown[:5]) + (", ..." if len(unknown) > 5 else "")
        raise SnakePinError(f"trajectory meta plant 'design' has unknown fields {shown}")


def plant_record(snake: Snake) -> dict:
    """The :attr:`TrajectoryMeta.plant` record of a Snake (a new dict at every call)."""
    out: dict = {
        "n_links": snake.n_links,
        "link_names": list(snake.link_names),
        "source": snake.source,
    }
    if snake.design is not None:
        try:
            record = _design_record(snake.design)
        except TypeError:  # an unhashable design (a subclass's field): typed afresh
            record = _design_record.__wrapped__(snake.design)
        out["design"] = {k: list(v) if isinstance(v, list) else v for k, v in record.items()}
    else:
        out["urdf_text"] = snake.urdf_text
        out["urdf_path"] = snake.source
        out["head"] = "root" if snake.chain.head_is_root else "tip"
    return out


@functools.lru_cache(maxsize=64)
def _design_record(design: Any) -> dict:
    """``asdict(design)`` with tuples as lists, kept per (frozen, hashable) design: asdict
    copies field by field (about 50 us a run, paid by every short run, e.g. each
    Gymnasium step). Callers copy its lists."""
    from dataclasses import asdict

    return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(design).items()}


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
        contact: The :class:`snake_pin.contact.ContactRecord` of a run with obstacles
            (alpha and signed contact forces per sample, the impacts, the peg field), else
            None.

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
    contact: ContactRecord | None = None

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

    @property
    def x_names(self) -> tuple[str, ...]:
        """Names of the columns of x (:attr:`StateLayout.names`): q_1..q_{N-1}, theta_N,
        p_x, p_y."""
        return self.layout.names

    def to_dataframe(self) -> pd.DataFrame:
        """The run as a ``pandas.DataFrame``: one row per sample, indexed by t (``"t [s]"``).

        Columns, in this order: x by :attr:`x_names` (``q_1`` .. ``theta_N``, ``p_x``,
        ``p_y``), xdot as ``xdot:`` + that name (``xdot:q_1``, ...), z by
        :attr:`state_names`, and each signal by its name, a (T, k) one as ``name[0]`` ..
        ``name[k-1]`` (``name[i,j]`` for more axes), i the index into ``traj.name[:, i]``.

        Raises:
            SnakePinError: Two columns would share a name (a controller state or signal
                named like an entry of x, or like a column of another signal).
        """
        import pandas as pd

        columns: dict[str, np.ndarray] = {}

        def add(name: str, values: np.ndarray) -> None:
            if name in columns:
                raise SnakePinError(f"two columns of the trajectory would be named {name!r}")
            columns[name] = values

        for j, name in enumerate(self.x_names):
            add(name, self.x[:, j])
        for j, name in enumerate(self.x_names):
            add(f"xdot:{name}", self.xdot[:, j])
        for j, name in enumerate(self.state_names):
            add(name, self.z[:, j])
        for name, value in self.signals.items():
            v = np.asarray(value)
            if v.ndim == 1:
                add(name, v)
                continue
            flat = v.reshape(len(v), -1)
            for k, index in enumerate(np.ndindex(*v.shape[1:])):
                add(f"{name}[{','.join(map(str, index))}]", flat[:, k])
        return pd.DataFrame(columns, index=pd.Index(np.asarray(self.t), name="t [s]"))

    def save(self, path: str | os.PathLike) -> Path:
        """Write to ``.npz`` atomically (a temporary file in the same folder, then a
        rename): arrays t, x, xdot, z, the signals, ``state_names``
        and ``meta`` (JSON text of :meth:`TrajectoryMeta.to_dict`); each signal once, by its
        name (a signal may not take one of those six names, nor ``file`` or
        ``allow_pickle``, the keywords of numpy.savez_compressed). A trajectory that
        :meth:`load` would refuse as too large (over :data:`MAX_TRAJECTORY_BYTES` or
        :data:`MAX_TRAJECTORY_VALUES`) is refused with a SnakePinError, nothing written."""
        path = Path(path)
        arrays = {"t": self.t, "x": self.x, "xdot": self.xdot, "z": self.z}
        if self.contact is not None:
            arrays.update(self.contact.arrays())
        for name, value in self.signals.items():
            if name in _RESERVED or name in _CONTACT or name in arrays:
                raise SnakePinError(f"a signal cannot be named {name!r} (reserved in the file)")
            if name in _SAVEZ_KEYWORDS:
                raise SnakePinError(
                    f"a signal cannot be named {name!r} (a keyword of numpy.savez_compressed)"
                )
            arrays[name] = value
        arrays["state_names"] = np.array(self.state_names, dtype=str)
        arrays["meta"] = np.array(json.dumps(self.meta.to_dict(), allow_nan=True))
        n_bytes = sum(np.asarray(a).nbytes for a in arrays.values())
        n_values = sum(np.asarray(a).size for k, a in arrays.items()
                       if k not in _RESERVED[4:] and k != "contact_summary")  # fmt: skip
        if n_bytes > MAX_TRAJECTORY_BYTES or n_values > MAX_TRAJECTORY_VALUES:  # load() refuses
            raise SnakePinError(
                f"a trajectory of {n_values:,} numbers ({n_bytes:,} bytes) cannot be saved: "
                f"more than MAX_TRAJECTORY_VALUES = {MAX_TRAJECTORY_VALUES:,} or "
                f"MAX_TRAJECTORY_BYTES = {MAX_TRAJECTORY_BYTES:,} (sample it more coarsely)"
            )
        atomic_write(
            path, lambda f: np.savez_compressed(f, allow_pickle=True, **arrays), binary=True
        )
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> Trajectory:
        """Read a trajectory written by :meth:`save`, with bounded memory and time.

        Every array's header (shape, dtype) and the archive's declared sizes are checked
        before any data is decompressed (:func:`snake_pin.npz.read_npz`): real numbers
        for t, x, xdot, z and the signals (bool too for a signal), at most
        :data:`MAX_SAMPLES` samples, N <= MAX_LINKS, at most :data:`MAX_TRAJECTORY_BYTES`
        uncompressed and :data:`MAX_TRAJECTORY_VALUES` numbers; no pickles, encrypted
        members or compressions other than stored and deflate. t must be finite and
        increasing; the meta's records must have the types :class:`TrajectoryMeta` gives.

        Raises:
            SnakePinError: The file is missing, truncated, not an ``.npz``, over a limit
                or not a trajectory (the message says which file and why).
        """
        try:
            data = read_npz(path, _check_headers, MAX_TRAJECTORY_BYTES, _MAX_ARRAYS)
        except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
            raise SnakePinError(f"cannot read trajectory {path}: {exc}") from None
        t, x, xdot, z = (np.asarray(data.pop(k), dtype=float) for k in ("t", "x", "xdot", "z"))
        names = tuple(str(s) for s in data.pop("state_names").reshape(-1))
        meta_text = str(data.pop("meta"))
        contact = None
        if "contact_summary" in data:
            parts = {k: data.pop(k) for k in _CONTACT}
            try:
                contact = ContactRecord.from_arrays(parts)
            except (ValueError, RecursionError, TypeError) as exc:
                raise SnakePinError(f"cannot read trajectory {path}: bad contact record "
                                    f"({exc})") from None  # fmt: skip
        bad = np.flatnonzero(~np.isfinite(t))
        if bad.size:
            raise SnakePinError(f"cannot read trajectory {path}: t is not finite at sample "
                                f"{bad[0]} ({t[bad[0]]})")  # fmt: skip
        if np.any(np.diff(t) <= 0):
            k = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1
            raise SnakePinError(f"cannot read trajectory {path}: t is not increasing at sample {k}")
        try:
            meta = TrajectoryMeta.from_dict(json.loads(meta_text))
        except (ValueError, RecursionError, TypeError, SnakePinError) as exc:
            raise SnakePinError(f"cannot read trajectory {path}: bad meta ({exc})") from None
        return cls(t=t, x=x, xdot=xdot, z=z, state_names=names, signals=data, meta=meta,
                   contact=contact)  # fmt: skip


def _check_headers(headers: dict[str, ArrayHeader]) -> None:
    """Refuse (ValueError) a trajectory file by its arrays' headers, before their data."""
    missing = [k for k in _RESERVED if k not in headers]
    if missing:
        raise ValueError(f"not a snake-pin trajectory (it lacks {', '.join(missing)})")
    _check_contact_headers(headers)
    _check_kinds(headers)
    _check_shapes(headers)
    if headers["meta"].dtype.itemsize // 4 > _MAX_META_CHARS:
        raise ValueError(f"meta is over {_MAX_META_CHARS:,} chars")


def _check_kinds(headers: dict[str, ArrayHeader]) -> None:
    """Refuse (ValueError) an array of the wrong kind (text, numbers, booleans) and a file
    whose arrays hold more than :data:`MAX_TRAJECTORY_VALUES` values in all."""
    values = 0
    for name, h in headers.items():
        if name in _CONTACT:
            values += h.size
            continue
        if name in ("state_names", "meta"):
            if h.dtype.kind != "U" or len(h.shape) > (1 if name == "state_names" else 0):
                raise ValueError(f"{name} must be text, got dtype {h.dtype}, shape {h.shape}")
            continue
        kinds = "fiu" if name in ("t", "x", "xdot", "z") else "fiub"
        if h.dtype.kind not in kinds or h.dtype.names is not None:
            what = "real numbers" if "b" not in kinds else "real numbers or booleans"
            raise ValueError(f"{name} must hold {what}, got dtype {h.dtype}")
        values += h.size
    if values > MAX_TRAJECTORY_VALUES:
        raise ValueError(f"its arrays hold {values:,} numbers, more than {MAX_TRAJECTORY_VALUES:,}")


def _check_shapes(headers: dict[str, ArrayHeader]) -> None:
    """Refuse (ValueError) arrays whose shapes disagree: t (T,), x and xdot (T, N+2), z
    (T, len(state_names)), the contact record's (T, N) and every signal (T, ...)."""
    t, x = headers["t"].shape, headers["x"].shape
    if len(t) != 1 or not 1 <= t[0] <= MAX_SAMPLES:
        raise ValueError(f"t must have shape (T,), 1 <= T <= {MAX_SAMPLES:,}, got shape {t}")
    if len(x) != 2 or x[0] != t[0] or not 4 <= x[1] <= MAX_STATE_WIDTH:
        raise ValueError(f"x must have shape (T, N+2) = ({t[0]}, N+2) with 2 <= N <= "
                         f"{MAX_LINKS}, got shape {x}")  # fmt: skip
    if headers["xdot"].shape != x:
        raise ValueError(f"xdot must have the shape of x {x}, got {headers['xdot'].shape}")
    n_z = headers["state_names"].size
    if headers["z"].shape != (t[0], n_z):
        raise ValueError(f"z must have shape (T, len(state_names)) = ({t[0]}, {n_z}), got "
                         f"{headers['z'].shape}")  # fmt: skip
    if "contact_alpha" in headers:
        for name in ("contact_alpha", "contact_force"):
            if headers[name].shape != (t[0], x[1] - 2):
                raise ValueError(f"{name} must have shape (T, N) = ({t[0]}, {x[1] - 2}), got "
                                 f"{headers[name].shape}")  # fmt: skip
    for name, h in headers.items():
        if name not in _RESERVED and name not in _CONTACT and (not h.shape or h.shape[0] != t[0]):
            raise ValueError(f"signal {name!r} has shape {h.shape}, not ({t[0]}, ...)")


def _check_contact_headers(headers: dict[str, ArrayHeader]) -> None:
    """Refuse (ValueError) a malformed contact record by its headers: all four arrays or
    none, numbers of the right ranks, a bounded impact table and summary."""
    present = [k for k in _CONTACT if k in headers]
    if not present:
        return
    if len(present) != len(_CONTACT):
        raise ValueError(f"a contact record needs all of {', '.join(_CONTACT)}")
    for name in ("contact_alpha", "contact_force", "contact_impacts"):
        h = headers[name]
        if h.dtype.kind not in "fiu" or h.dtype.names is not None or len(h.shape) != 2:
            raise ValueError(f"{name} must be a 2-d array of real numbers, got dtype {h.dtype}, "
                             f"shape {h.shape}")  # fmt: skip
    imp = headers["contact_impacts"].shape
    if imp[1] != 3 or imp[0] > _MAX_IMPACT_ROWS:
        raise ValueError(f"contact_impacts must have shape (K, 3), K <= {_MAX_IMPACT_ROWS:,}, "
                         f"got {imp}")  # fmt: skip
    h = headers["contact_summary"]
    if h.dtype.kind != "U" or h.shape != () or h.dtype.itemsize // 4 > _MAX_META_CHARS:
        raise ValueError("contact_summary must be text of at most "
                         f"{_MAX_META_CHARS:,} chars")  # fmt: skip
