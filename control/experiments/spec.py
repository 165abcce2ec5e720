"""One run's description: :class:`RunSpec`, its validation and its run_id.

A :class:`RunSpec` describes one closed-loop run completely (design, gains,
gait, guidance, initial state, duration, solver, the plant's environment and
the controller's model error as flat fields; every other leaf of the configuration tree,
such as the obstacles and the controller's kind, by its dotted key in
:attr:`RunSpec.leaves`); it is frozen and validated,
and its :attr:`RunSpec.run_id` hashes the parameters (not the code), so the
same spec has the same id in every process and on every machine.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields

import numpy as np

from snake_pin import Snake, SnakeDesign, get_design
from snake_pin.errors import SnakePinError
from snake_pin.simulation import DEFAULT_ATOL, DEFAULT_METHOD, DEFAULT_RTOL

from .. import scenario
from ..errors import ExperimentError
from . import keys, plant
from .columns import PARAMETER_COLUMNS
from .values import (
    MAX_RHS,
    coerce_design,
    design_json,
    integer,
    json_value,
    number,
    path_value,
    ranged,
    run_length,
    shorten,
    shown,
    vector,
)

__all__ = ["ANGLE_ALIASES", "METHODS", "RunSpec", "as_base", "as_spec", "design_json", "number"]

#: Version of the row/run_id schema; part of every run_id. 2: the plant's environment
#: and the controller's model error are parameters (every run_id of schema 1 changed);
#: 3: the path and the guidance law are parameters (every run_id of schema 2 changed).
_SCHEMA = 3

#: The robot's own friction leaves of ``RunSpec.leaves`` (they change its design).
_ROBOT_FRICTION = ("robot.c_t", "robot.c_n")
#: The leaves of the physical contact model, used with ``obstacles.model = "physical"`` only.
_PHYSICAL_LEAVES = ("obstacles.link_half_width", "obstacles.time_step", "obstacles.contact_solver")

#: Guidance laws a spec accepts: "los" (26) or "ilos" (integral LOS).
GUIDANCE_LAWS = ("los", "ilos")

#: solve_ivp methods a spec accepts.
METHODS = ("RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA")

#: Parameter names that can also be given in degrees with a ``_deg`` suffix.
ANGLE_ALIASES = {"alpha_deg": "alpha", "delta_deg": "delta", "theta_n0_deg": "theta_n0"}


@dataclass(frozen=True)
class RunSpec:
    """Everything that defines one closed-loop run (defaults: the paper's Section VI).

    Frozen and validated; numbers are stored as float, sequences as tuples.
    Initial velocities and the compensator state z = [phi_o, phi_o_dot] are
    zero; the path is the world x-axis. Use :meth:`from_dict` for the configuration's
    dotted keys, which are also the row columns (``controller.gait.alpha``,
    ``start.p0_x``; :mod:`snake_control.experiments.keys`), and :meth:`from_dict` or
    :meth:`replace` for the degree aliases (``alpha_deg``, ``delta_deg``,
    ``theta_n0_deg``; ``controller.gait.alpha_deg`` ... by dotted key).

    Attributes:
        design: Shipped design name (see :data:`snake_pin.SHIPPED_DESIGNS`) or a
            :class:`snake_pin.SnakeDesign`.
        k_p: Joint tracking proportional gain [1/s^2] (> 0).
        k_d: Joint tracking derivative gain [1/s] (> 0).
        k_theta_p: Head-angle proportional gain [1/s^2] (> 0).
        k_theta_d: Head-angle derivative gain [1/s] (> 0).
        alpha: Gait amplitude [rad] (>= 0).
        omega: Gait angular frequency [rad/s].
        delta: Gait phase shift between joints [rad].
        look_ahead: LOS look-ahead distance Delta [m] (> 0).
        path: The path, in the command line's form (``line:X,Y,DX,DY``, ``circle:X,Y,R[,cw]``,
            ``waypoints:X,Y;X,Y;...``, ``spline:...``; :func:`snake_control.paths.parse_path`);
            default the x-axis.
        guidance: "los" (26) or "ilos" (integral LOS).
        sigma: The ILOS integral gain [m/s] (>= 0; default
            :attr:`snake_control.guidance.IntegralLOS.integral_gain`, 1.0); not part of a
            "los" run (None).
        accept_radius: Way-point circle of acceptance [m] (> 0; default
            :attr:`snake_control.paths.Waypoints.accept_radius`, 0.5); not part of a run on
            another path (None), likewise ``loop``.
        loop: Start the way-points again after the last one.
        theta_n0: Initial head angle theta_N [rad].
        p0: Initial centre of mass (2,) [m].
        q0: Initial joint angles (N-1,) [rad]; None means all zero.
        t_final: Duration [s] (0 < t_final <= MAX_T_FINAL = 1e6).
        dt_sample: Sampling period of the trajectory [s] (0 < dt_sample <= t_final; at most
            MAX_SAMPLES = 1e7 samples).
        method: solve_ivp method ("LSODA", "RK45", "DOP853", "RK23", "Radau", "BDF").
        rtol: Relative solver tolerance (1e-13 <= rtol <= 1).
        atol: Absolute solver tolerance (1e-20 <= atol <= 1).
        settle_time: Time after which "ultimate" outcomes are measured [s]
            (0 <= settle_time <= t_final); None means t_final / 2.
        path_tolerance: |cross-track error| that counts as on the path [m] (> 0).
        max_rhs: Budget of right-hand-side evaluations, 1 to 2**53 (None: ``simulate``'s
            default, max(1e6, 2e4 per simulated second)); a run exceeding it, or on pace to need
            ten times it, stops with :class:`RunBudgetError` (status "error").
        environment: The plant's environment: "viscous" (default: the design's
            c_t, c_n, the paper's (10)-(11)), "coulomb" or "water"
            (see :mod:`snake_control.experiments.plant`).
        c_t, c_n: Viscous ground friction, or the water's linear drag [N s/m]
            (None: the design's per-link values).
        mu_t, mu_n: Coulomb friction coefficients [-] (default 0.1, 0.5).
        eps: Coulomb smoothing velocity of tanh(v / eps) [m/s] (default 1e-3).
        c_t2, c_n2: Quadratic drag in water [N s^2/m^2] (default 0).
        mu_n_added: Added mass along the link normal in water [kg] (default 0).
        lambda_1: Added moment of inertia of a link in water [kg m^2] (default 0).
        lambda_2, lambda_3: Linear [N m s] and quadratic [N m s^2] fluid torque
            damping (default 0).
        current_x, current_y: The water's current, world frame [m/s] (default 0).
        mu: Isotropic Coulomb friction of the "isotropic" ground [-] (default 0.3).
        model_environment: The environment the controller's model assumes (None:
            the plant's kind), built from the same parameter fields.
        model_c_t_scale: The model's tangential friction over the plant's (> 0; 1 exact):
            c_t on viscous ground, mu_t on Coulomb ground, c_t and c_t2 in water.
        model_c_n_scale: Likewise for the normal friction (c_n; mu_n; c_n and c_n2).
        model_mass_scale: The model's link masses and link inertias over the plant's
            (> 0; 1 exact).
        leaves: Every other leaf of the configuration tree by its dotted key
            (:data:`snake_control.experiments.keys.LEAF_KEYS`: ``obstacles.field``,
            ``obstacles.pegs``, ``controller.kind``, ``controller.serpenoid.alpha``,
            ``controller.obstacle_aided.pd.k_p``, ``robot.head``, ...): a mapping (or
            pairs), validated by the tree's nodes and stored as the sorted pairs
            (key, value) of the leaves that differ from :data:`snake_control.config.PAPER`
            (None, or a leaf's default, is leaving it out). :meth:`from_dict` and
            :meth:`replace` take them as dotted keys. The run is
            ``RunConfig.replace(...)`` of them on top of the flat fields
            (:meth:`to_config`).

    The environment parameters a run uses are those of ``environment`` and
    ``model_environment``; used ones that are not given take their defaults. The
    others are kept as given (a grid can put ``environment`` on an axis with every
    environment's parameters in its base) but are not part of the run: they are None
    in :meth:`to_dict` and in the row, do not change the run_id, and two specs that
    differ only in them are equal. Each given value is validated by its environment
    class (ExperimentError naming the field).

    Example:
        >>> spec = RunSpec(k_theta_p=100.0, k_theta_d=100.0, t_final=5.0)
        >>> len(spec.run_id)
        16
    """

    design: str | SnakeDesign = "paper"
    k_p: float = scenario.K_P  # [1/s^2]
    k_d: float = scenario.K_D  # [1/s]
    k_theta_p: float = scenario.K_THETA_P  # [1/s^2]
    k_theta_d: float = scenario.K_THETA_D  # [1/s]
    alpha: float = scenario.ALPHA  # [rad]
    omega: float = scenario.OMEGA  # [rad/s]
    delta: float = scenario.DELTA  # [rad]
    look_ahead: float = scenario.LOOK_AHEAD  # [m]
    path: str = "line:0,0,1,0"
    guidance: str = "los"
    sigma: float | None = None  # [m/s]
    accept_radius: float | None = None  # [m]
    loop: bool | None = None
    theta_n0: float = scenario.THETA_N0  # [rad]
    p0: tuple[float, float] = scenario.P0  # [m]
    q0: tuple[float, ...] | None = None  # [rad]
    t_final: float = 20.0  # [s]: a sweep's run; the paper's (config.PAPER) is 400 s
    dt_sample: float = 0.05  # [s]
    method: str = DEFAULT_METHOD
    rtol: float = DEFAULT_RTOL
    atol: float = DEFAULT_ATOL
    settle_time: float | None = None  # [s]
    path_tolerance: float = 0.05  # [m]
    max_rhs: int | None = None
    environment: str = "viscous"
    c_t: float | None = None  # [N s/m]
    c_n: float | None = None  # [N s/m]
    mu_t: float | None = None  # [-]
    mu_n: float | None = None  # [-]
    eps: float | None = None  # [m/s]
    c_t2: float | None = None  # [N s^2/m^2]
    c_n2: float | None = None  # [N s^2/m^2]
    mu_n_added: float | None = None  # [kg]
    lambda_1: float | None = None  # [kg m^2]
    lambda_2: float | None = None  # [N m s]
    lambda_3: float | None = None  # [N m s^2]
    current_x: float | None = None  # [m/s]
    current_y: float | None = None  # [m/s]
    mu: float | None = None  # [-]
    model_environment: str | None = None
    model_c_t_scale: float = 1.0
    model_c_n_scale: float = 1.0
    model_mass_scale: float = 1.0
    leaves: tuple[tuple[str, object], ...] = ()
    _id: str = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        set_ = object.__setattr__
        leaves = _pairs(self.leaves)
        set_(self, "leaves", ())  # checked last, on the configuration of the flat fields
        design = coerce_design(self.design)
        set_(self, "design", design)
        n_links = (design if isinstance(design, SnakeDesign) else get_design(design)).n_links
        for name in ("k_p", "k_d", "k_theta_p", "k_theta_d", "look_ahead"):
            set_(self, name, number(name, getattr(self, name), positive=True))
        set_(self, "alpha", number("alpha", self.alpha, nonneg=True))
        for name in ("omega", "delta", "theta_n0"):
            set_(self, name, number(name, getattr(self, name)))
        set_(self, "p0", vector("p0", self.p0, 2))
        if self.q0 is not None:
            set_(self, "q0", vector("q0", self.q0, n_links - 1))
        self._check_run()
        set_(self, "path_tolerance", number("path_tolerance", self.path_tolerance, positive=True))
        self._check_guidance()
        self._check_environment(design)
        self._check_leaves(leaves)
        set_(self, "_id", hashlib.sha1(self.canonical_json().encode()).hexdigest()[:16])

    def _check_run(self) -> None:
        """Duration, sampling, solver and budget in their ranges (:mod:`.values`), so that
        ``simulate`` never refuses a spec's run (which would be recorded as diverged)."""
        set_ = object.__setattr__
        t_final, dt = run_length(self.t_final, self.dt_sample)
        set_(self, "t_final", t_final)
        set_(self, "dt_sample", dt)
        if self.method not in METHODS:
            raise ExperimentError(
                f"invalid method={shown(self.method)}: one of {', '.join(METHODS)}", "method"
            )
        set_(self, "rtol", ranged("rtol", self.rtol))
        set_(self, "atol", ranged("atol", self.atol))
        if self.settle_time is not None:
            s = number("settle_time", self.settle_time, nonneg=True)
            if s > t_final:
                raise ExperimentError(
                    f"invalid settle_time={s!r}: must be <= t_final={t_final!r} [s]",
                    "settle_time",
                )
            set_(self, "settle_time", s)
        if self.max_rhs is not None:
            set_(self, "max_rhs", integer("max_rhs", self.max_rhs, 1, MAX_RHS))

    def _check_guidance(self) -> None:
        """Validate path and guidance; store the defaults of what the run uses, None else."""
        from ..errors import GuidanceError, PathError
        from ..guidance import IntegralLOS
        from ..paths import Waypoints

        set_ = object.__setattr__
        path = path_value(self.path)
        if self.guidance not in GUIDANCE_LAWS:
            raise ExperimentError(
                f"invalid guidance={shown(self.guidance)}: one of {', '.join(GUIDANCE_LAWS)}",
                "guidance",
            )
        # a parameter the run does not use is kept as given (a grid may change the guidance
        # or the path later) but left out of the row and the run_id (see _unused)
        sigma = self.sigma
        if sigma is not None:
            sigma = number("sigma", sigma, nonneg=True)
        elif self.guidance == "ilos":
            sigma = IntegralLOS.integral_gain  # the law's own default
        set_(self, "sigma", sigma)
        waypoints = isinstance(path, Waypoints)
        radius = self.accept_radius
        if radius is not None:
            set_(self, "accept_radius", number("accept_radius", radius, positive=True))
        elif waypoints:
            set_(self, "accept_radius", path.accept_radius)  # the path's own default
        loop = self.loop
        if isinstance(loop, float) and loop in (0.0, 1.0):  # a table's 0/1 column
            loop = bool(loop)
        if loop is not None and not isinstance(loop, bool):
            raise ExperimentError(f"invalid loop={shown(self.loop)}: true or false", "loop")
        set_(self, "loop", bool(loop) if waypoints or loop is not None else None)
        try:
            self.guidance_object()
        except (GuidanceError, PathError) as exc:
            raise ExperimentError(f"invalid guidance: {shorten(str(exc))}", "guidance") from None

    def guidance_object(self):
        """The :class:`snake_control.guidance.LOSGuidance` (or IntegralLOS) of this run,
        built by the configuration's node (:class:`snake_control.config.GuidanceConfig`)."""
        from ..config import GuidanceConfig

        return GuidanceConfig(kind=self.guidance, look_ahead=self.look_ahead, sigma=self.sigma,
                              path=self.path, accept_radius=self.accept_radius,
                              loop=self.loop).build()  # fmt: skip

    def _check_environment(self, design) -> None:
        set_ = object.__setattr__
        kind = plant.check_kind("environment", self.environment)
        model_kind = plant.check_kind("model_environment", self.model_environment, optional=True)
        if model_kind == kind:
            model_kind = None  # the same run as leaving it out
        set_(self, "model_environment", model_kind)
        used = {kind, model_kind or kind}
        for f in plant.ENVIRONMENT_FIELDS:
            value = getattr(self, f.name)
            if value is not None:
                value = plant.check_field(f, number(f.name, value))
            elif used.intersection(f.kinds):
                value = f.default
            set_(self, f.name, value)
        for name in plant.MODEL_SCALES:
            set_(self, name, number(name, getattr(self, name), positive=True))
        d = design if isinstance(design, SnakeDesign) else get_design(design)
        plant.model_design(d, self.model_mass_scale)  # the scaled design is valid
        self.plant_environment()  # per-link lengths etc.
        self.model_environment_object()

    def _check_leaves(self, pairs: list[tuple]) -> None:
        """Validate ``leaves`` through the tree (the error names the dotted key); keep the
        canonical values of those that differ from the paper's, in tree order."""
        from ..config import PAPER

        values = {}
        for key, value in pairs:
            if key not in keys.LEAF_KEYS:
                known = key in keys.SPEC_KEYS or key in keys.REFUSED_KEYS
                keys.spec_names({key: None}, strict=True, where="RunSpec.leaves")
                raise ExperimentError(
                    f"{shown(key)} is not a key of RunSpec.leaves"
                    + (" (give it as a parameter of from_dict)" if known else ""),
                    key,
                )
            value = keys.leaf_value(key, value)
            if value is not None:
                values[key] = value
        try:
            config = self._flat_config().replace(values)  # each node validates its leaves
        except SnakePinError as exc:  # a sweep's bad value is the sweep's error, by its key
            if isinstance(exc, ExperimentError):
                raise
            key = getattr(exc, "parameter", None)  # the tree names the dotted key it refused
            raise ExperimentError(str(exc), key if key in values else None) from exc
        flat, default = config.to_flat(), PAPER.to_flat()
        kept = tuple((k, flat[k]) for k in keys.LEAF_KEYS if k in values and flat[k] != default[k])
        object.__setattr__(self, "leaves", kept)

    def leaf_used(self, key: str) -> bool:
        """True when the run uses the leaf ``key`` of :data:`keys.LEAF_KEYS`: the
        obstacle-aided controller's with ``controller.kind = "obstacle_aided"`` only, the
        serpenoid's with "serpenoid" only, ``controller.heading.wrap`` and
        ``controller.tracking.torque_limit`` with "path_following" only, the obstacles'
        parameters with a field or pegs only (and the physical contact model's,
        :data:`_PHYSICAL_LEAVES`, with ``obstacles.model = "physical"`` only)."""
        kind = self.controller_kind
        needs = {
            "controller.obstacle_aided.": kind == "obstacle_aided",
            "controller.serpenoid.": kind == "serpenoid",
            "controller.heading.": kind == "path_following",
            "controller.tracking.": kind == "path_following",
            "obstacles.": self.has_obstacles,
        }
        if key in ("obstacles.field", "obstacles.pegs"):
            return True
        if key in _PHYSICAL_LEAVES:  # the physical contact model's own
            needs["obstacles."] = self.has_obstacles and self._leaf("obstacles.model") == "physical"
        return all(needed for prefix, needed in needs.items() if key.startswith(prefix))

    def _leaf(self, key: str):
        """The value of ``key`` in ``leaves``, else the paper's."""
        from ..config import PAPER

        return dict(self.leaves).get(key, PAPER.to_flat()[key])

    def used_leaves(self) -> dict:
        """The leaves of ``leaves`` the run uses (:meth:`leaf_used`)."""
        return {k: v for k, v in self.leaves if self.leaf_used(k)}

    @property
    def controller_kind(self) -> str:
        """The run's ``controller.kind`` ("path_following" unless set in ``leaves``)."""
        return str(dict(self.leaves).get("controller.kind", "path_following"))

    @property
    def has_obstacles(self) -> bool:
        """True when the plant's world has obstacles (a field or pegs in ``leaves``)."""
        given = dict(self.leaves)
        return "obstacles.field" in given or "obstacles.pegs" in given

    # ---- identity

    def _unused(self) -> set[str]:
        """Parameters the run does not use: environment fields neither the plant's nor the
        model's environment uses, sigma of a plain LOS run, the way-point parameters of a
        run on another path."""
        used = {self.environment, self.model_environment or self.environment}
        out = {f.name for f in plant.ENVIRONMENT_FIELDS if not used.intersection(f.kinds)}
        if self.guidance != "ilos":
            out.add("sigma")
        if not self.path.strip().lower().startswith("waypoints:"):
            out.update(("accept_radius", "loop"))
        return out

    def __eq__(self, other) -> bool:
        """Equal parameters of the run (unused environment parameters aside)."""
        if not isinstance(other, RunSpec):
            return NotImplemented
        return self.canonical_json() == other.canonical_json()

    def __hash__(self) -> int:
        return hash(self._id)

    @classmethod
    def parameter_names(cls) -> tuple[str, ...]:
        """The names of the parameters (the dataclass fields)."""
        return tuple(f.name for f in fields(cls) if f.init)

    def to_dict(self) -> dict:
        """The parameters as a JSON-friendly dict (a SnakeDesign as ``{"snake_design": ...}``;
        environment parameters the run does not use as None)."""
        from ..config.flat import jsonable

        out: dict[str, object] = {}
        unused = self._unused()
        for name in self.parameter_names():
            value = None if name in unused else getattr(self, name)
            if name == "leaves":
                out[name] = jsonable(self.used_leaves())
                continue
            if isinstance(value, SnakeDesign):
                value = design_json(value)
            elif isinstance(value, tuple):
                value = list(value)
            out[name] = value
        return out

    def canonical_json(self) -> str:
        """Canonical JSON of the parameters (sorted keys, shortest float repr): hashed by run_id."""
        data = {"schema": _SCHEMA, **self.to_dict()}
        if not data["leaves"]:
            del data["leaves"]  # a run of the flat fields only: its run_id of schema 3
        return json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False)

    @property
    def run_id(self) -> str:
        """Stable id: the first 16 hex digits of sha1 of :meth:`canonical_json`.

        Identical on every process and machine for equal parameters (numbers
        are normalised to float first, so ``k_p=5`` and ``k_p=5.0`` agree).
        """
        return self._id

    @property
    def n_links(self) -> int:
        """Number of links N of the design."""
        return self.snake_design().n_links

    def snake_design(self) -> SnakeDesign:
        """The :class:`snake_pin.SnakeDesign` of this run (with ``robot.c_t``/``robot.c_n``
        of ``leaves`` applied)."""
        d = self.design
        design = d if isinstance(d, SnakeDesign) else get_design(d)
        friction = {k[len("robot.") :]: v for k, v in self.leaves if k in _ROBOT_FRICTION}
        return design.replace(**friction) if friction else design

    def _environment_params(self) -> dict:
        return {f.name: getattr(self, f.name) for f in plant.ENVIRONMENT_FIELDS}

    def plant_environment(self):
        """The plant's :class:`snake_pin.environments.Environment`."""
        return plant.make_environment(
            self.environment, self._environment_params(), self.snake_design()
        )

    def model_environment_object(self):
        """The environment of the controller's model: ``model_environment`` (or the plant's
        kind) with its friction scaled by ``model_c_t_scale`` and ``model_c_n_scale``."""
        return plant.make_environment(
            self.model_environment or self.environment,
            self._environment_params(),
            self.snake_design(),
            self.model_c_t_scale,
            self.model_c_n_scale,
        )

    def model_snake_design(self):
        """The design of the controller's model (masses and inertias times model_mass_scale)."""
        return plant.model_design(self.snake_design(), self.model_mass_scale)

    @property
    def exact_model(self) -> bool:
        """True when the controller's model is the plant (no model error)."""
        return (
            self.model_environment is None
            and self.model_c_t_scale == 1.0
            and self.model_c_n_scale == 1.0
            and self.model_mass_scale == 1.0
        )

    @property
    def settle(self) -> float:
        """The settle time actually used [s] (``settle_time`` or t_final / 2)."""
        return self.t_final / 2 if self.settle_time is None else self.settle_time

    # ---- construction

    @classmethod
    def from_dict(cls, values: Mapping, base: RunSpec | None = None) -> RunSpec:
        """Build a spec from parameter values, the others from ``base`` (default: defaults).

        Accepts the configuration's dotted keys (``controller.gait.alpha``; see
        :mod:`snake_control.experiments.keys`), the row columns (``start.p0_x``,
        ``start.p0_y``, ``start.q0`` as JSON text, a design as JSON text or a dict), the
        degree aliases (``controller.gait.alpha_deg``, ...) and, from Python, the field
        names themselves with their aliases (``alpha``, ``p0_x``, ``alpha_deg``).
        The row key ``run_id`` and any outcome/status column are not accepted;
        pass only parameters.

        Raises:
            ExperimentError: An unknown parameter name (named in the message),
                a parameter given twice, or an invalid value.
        """
        if not isinstance(values, Mapping):
            raise ExperimentError(f"expected a mapping of parameters, got {shown(values)}")
        values = keys.spec_names(values, strict=False, where="the parameters")
        leaf_changes = {k: values.pop(k) for k in list(values) if k in keys.LEAF_KEYS}
        changes, p0_parts = cls._field_changes(values)
        if p0_parts:
            if "p0" in changes:
                raise ExperimentError("p0 given twice (as p0 and p0_x/p0_y)", "p0")
            start = (base or cls()).p0
            changes["p0"] = (p0_parts.get("p0_x", start[0]), p0_parts.get("p0_y", start[1]))
        if leaf_changes:
            changes["leaves"] = _merged(changes.get("leaves", base), leaf_changes)
        if base is None:
            return cls(**changes)
        if not isinstance(base, RunSpec):
            raise ExperimentError(f"base must be a RunSpec, got {type(base).__name__}")
        return dataclasses.replace(base, **changes)

    @classmethod
    def _field_changes(cls, values: Mapping) -> tuple[dict, dict]:
        """:meth:`from_dict`'s values by field name (degree aliases in radians, ``q0`` JSON
        text decoded), and the ``p0_x``/``p0_y`` parts apart; ExperimentError for a name
        that is not a string, unknown, or given twice."""
        names = set(cls.parameter_names())
        changes: dict = {}

        def put(name, value, given):
            if name in changes:
                raise ExperimentError(f"parameter {name!r} given twice (as {shown(given)})", name)
            changes[name] = value

        p0_parts = {}
        for key, value in values.items():
            if not isinstance(key, str):
                raise ExperimentError(f"parameter names must be strings, got {shown(key)}")
            if key in names:
                if key == "q0" and isinstance(value, str):
                    value = json_value("q0", value)
                put(key, value, key)
            elif key in ANGLE_ALIASES:
                target = ANGLE_ALIASES[key]
                put(target, math.radians(number(key, value)), key)
            elif key in ("p0_x", "p0_y"):
                p0_parts[key] = value
            else:
                raise ExperimentError(
                    f"unknown parameter {shown(key)}; valid: "
                    f"{', '.join(sorted(names | set(ANGLE_ALIASES) | {'p0_x', 'p0_y'}))}",
                    key,
                )
        return changes, p0_parts

    def replace(self, **changes) -> RunSpec:
        """A copy with some parameters changed (same names as :meth:`from_dict`)."""
        return type(self).from_dict(changes, base=self)

    def _flat_config(self):
        """The RunConfig of the flat fields (the leaves of ``leaves`` the paper's)."""
        from ..config import PAPER
        from ..config.flat import from_old

        measured = ("settle_time", "path_tolerance", "leaves")
        return from_old({k: v for k, v in self.to_dict().items() if k not in measured}, PAPER)

    def to_config(self):
        """The :class:`snake_control.config.RunConfig` of this run: each flat parameter at
        its dotted key (:data:`snake_control.config.OLD_KEYS`), then the leaves of
        :meth:`used_leaves` (``RunConfig.replace``), the others the paper's. The
        measurement parameters of a row (``settle_time``, ``path_tolerance``) are not part
        of the run; parameters the run does not use are left out (None)."""
        return self._flat_config().replace(self.used_leaves())

    # ---- rows

    def initial_state(self, snake: Snake) -> tuple[np.ndarray, np.ndarray]:
        """(x0, xdot0) for ``snake``: q0 (or zeros), theta_n0, p0; zero velocities."""
        q0 = np.zeros(snake.n_joints) if self.q0 is None else np.array(self.q0)
        x0 = snake.layout.join(q0, self.theta_n0, np.array(self.p0))
        return x0, np.zeros(snake.layout.size)

    def row_parameters(self) -> dict:
        """The parameter columns of a row (:data:`PARAMETER_COLUMNS`, dotted keys)."""
        d = self.design
        unused = self._unused()
        special = {
            "robot.design": d if isinstance(d, str)
            else json.dumps(design_json(d), sort_keys=True, separators=(",", ":")),
            "start.p0_x": self.p0[0],
            "start.p0_y": self.p0[1],
            "start.q0": None if self.q0 is None else json.dumps(list(self.q0)),
        }  # fmt: skip
        out: dict[str, object] = {}
        leaves = self._leaf_columns()
        for column in PARAMETER_COLUMNS:
            name = keys.SPEC_KEYS.get(column)
            if column in leaves:
                out[column] = leaves[column]
            elif column in special:
                out[column] = special[column]
            elif name is None or name in unused:
                out[column] = None
            else:
                out[column] = getattr(self, name)
        return out

    def _leaf_columns(self) -> dict:
        """The row's columns of :data:`keys.LEAF_KEYS`: the value the run uses (its
        default if not set; JSON text for :data:`keys.JSON_KEYS`), None if unused."""
        from ..config import PAPER
        from ..config.flat import jsonable

        given, default = dict(self.leaves), PAPER.to_flat()
        out: dict = {}
        for key in keys.LEAF_KEYS:
            value = given.get(key, default[key]) if self.leaf_used(key) else None
            if isinstance(value, bool):
                value = float(value)  # a float column, 0/1 (as ``controller.guidance.loop``)
            if key in keys.JSON_KEYS and value is not None:
                value = json.dumps(jsonable({key: value})[key], separators=(",", ":"))
            out[key] = value
        return out


def _pairs(leaves) -> list[tuple]:
    """The (key, value) pairs of ``RunSpec.leaves`` given as a mapping or as pairs."""
    if isinstance(leaves, Mapping):
        return list(leaves.items())
    if isinstance(leaves, (str, bytes)) or not isinstance(leaves, (tuple, list)):
        raise ExperimentError(f"leaves must be a mapping of dotted keys, got {shown(leaves)}",
                              "leaves")  # fmt: skip
    out = []
    for pair in leaves:
        if not isinstance(pair, (tuple, list)) or len(pair) != 2:
            raise ExperimentError(f"leaves: expected (key, value) pairs, got {shown(pair)}",
                                  "leaves")  # fmt: skip
        out.append(tuple(pair))
    return out


def _merged(leaves, changes: Mapping) -> dict:
    """``leaves`` (a mapping, pairs, or the base RunSpec or None of :meth:`RunSpec.from_dict`
    whose leaves they are) with ``changes``; a change to None removes a leaf."""
    if leaves is None or isinstance(leaves, RunSpec):
        leaves = () if leaves is None else leaves.leaves
    out = dict(_pairs(leaves))
    for key, value in changes.items():
        out.pop(key, None)
        if value is not None:
            out[key] = value
    return out


def as_spec(spec) -> RunSpec:
    """``spec`` itself, or the :class:`RunSpec` of a mapping of parameters."""
    if isinstance(spec, RunSpec):
        return spec
    if isinstance(spec, Mapping):
        return RunSpec.from_dict(spec)
    raise ExperimentError(f"expected a RunSpec or a mapping of parameters, got {shown(spec)}")


def as_base(base) -> RunSpec:
    """The base spec of a grid: the defaults for None, else a RunSpec or a mapping."""
    if base is None:
        return RunSpec()
    if isinstance(base, RunSpec):
        return base
    if isinstance(base, Mapping):
        return RunSpec.from_dict(base)
    raise ExperimentError(f"base must be a RunSpec, a mapping or None, got {shown(base)}")
