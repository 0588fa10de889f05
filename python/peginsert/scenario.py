"""A planning scenario: the robot, the parts, the misalignment, the limits and the motion, with
its TOML form and the embedded default (``peginsert/data/default_scenario.toml``).

Every field is SI (m, rad, N, N m, s). Reading a file checks every key: an unknown or missing
key, or a value of the wrong type, raises :class:`~peginsert.ConfigError` naming the dotted key
(``peg.chamfer_width``) and the file; a value out of range raises
:class:`~peginsert.ParameterError` naming it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from importlib import resources
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from peginsert import _core
from peginsert._toml import read_toml, tomllib
from peginsert.contact import ContactModel
from peginsert.controller import CONTROLLER_KINDS, Controller, Timing
from peginsert.errors import ConfigError, ParameterError
from peginsert.files import write_text_atomic
from peginsert.geometry import Hole, Misalignment, Peg, chamfer_depth, crossing_depth
from peginsert.insertion import PEAK_KINDS, scenario_rows
from peginsert.integrator import INTEGRATORS, ErrorControl
from peginsert.robot import Scara
from peginsert.scenario_columns import check_column, column
from peginsert.sensor import SENSOR_KINDS, WristSensor

__all__ = [
    "FORCE_LIMIT_KINDS",
    "GUARD_WITHOUT_SENSOR",
    "MAX_GUARD_DESCENT_S",
    "Scenario",
    "read_controller_table",
    "read_sensor_table",
]

#: What a force limit may bound: the resultant contact force, its axial or lateral part, or the
#: largest normal force of any one contact (all N).
FORCE_LIMIT_KINDS: tuple[str, ...] = ("resultant", "axial", "lateral", "normal")


#: The finest step a scenario may ask for (s): finer, one verification takes over 1e8 steps.
MIN_DT = 1e-7
#: The largest lateral misalignment |dx|, |dy| (m): more than 50 mm is not a peg-in-hole
#: misalignment but a wrong position (the core's column table).
MAX_ABS_OFFSET = column("dx").upper
#: The largest part dimension (m): a peg or hole width, a chamfer width (the core's column table).
MAX_PART_SIZE = column("peg_width").upper
#: The longest guarded descent over the standoff (s): a slower guard speed is refused. Every
#: touch-triggered case simulates its descent, so a guard speed of 1 um/s over the 0.5 mm
#: standoff would simulate 500 s per case (a plan of hours); a cell's cycle never waits that long.
MAX_GUARD_DESCENT_S = 10.0
#: What a guard speed is allowed to be where no sensor uses it (a plan or study without one).
GUARD_WITHOUT_SENSOR = (
    "absent without a sensor: it is the speed of the touch-triggered descent, and a plan or study without "
    "a [sensor] table has none (add the sensor, or remove the key)"
)
#: The insertion pose keeps |sin theta2| at least this far from the elbow singularity (the core's).
MIN_ABS_SIN_ELBOW: float = float(_core.MIN_ABS_SIN_ELBOW)


@dataclass(frozen=True)
class Scenario:
    """Everything a plan needs.

    Attributes
    ----------
    peg, hole : Peg, Hole
        The parts.
    misalignment : Misalignment
        Where the peg actually is relative to the hole when it arrives: ``(dx, dy)`` of its axis
        in the hole frame (m), its yaw (rad), and ``dz``, the hole's top face above (+) or below
        where the robot believes it (m).
    force_limit : float
        The contact force not to exceed (N).
    robot : Scara
        The robot (default: the embedded Adept One).
    insertion_pose : (theta1, theta2, theta4), default (0, 90 deg, -90 deg)
        The servo setpoint at which the controller believes the tool is centred and aligned over
        the hole (rad).
    friction : float, default 0.1
        Coulomb coefficient between peg and hole.
    contact : ContactModel
        Penalty contact parameters and the wrist sensor's height.
    force_limit_kind : str, default "resultant"
        What ``force_limit`` bounds: one of :data:`FORCE_LIMIT_KINDS`.
    moment_limit : float or None, default None
        A limit on the moment at the wrist sensor (N m), or None to only report it.
    start_height : float, default 0.025
        Height of the tip above the hole's top face where the motion starts (m).
    standoff : float, default 0.0005
        How far above the hole's top face (the earliest any contact can happen) the approach
        stops (m).
    insertion_depth : float, default 0.010
        Final depth of the tip below the hole's top face (m).
    settle_time : float, default 0.05
        Simulated time after the command stops (s).
    dt : float, default 1e-4
        RK4 step of the simulations (s): the fixed step, or the error-controlled step's first and
        the base of its samples.
    error_control : ErrorControl or None, default None
        With tolerances, the simulations take error-controlled steps (``[simulation] integrator
        = "rk4-adaptive"``, ``rtol``, ``atol``, ``force_tol``); None: the fixed step
        (``integrator = "rk4"``).
    sensor : WristSensor or None, default None
        The wrist force sensor (the ``[sensor]`` table, ``kind = "wrist"``): with one, the
        planner plans touch-triggered motions; None (``kind = "none"`` or no table): unguarded
        motions only.
    controller : Controller, default Controller() (Adept V+)
        When and how the robot reacts to the sensor's touch signal (the ``[controller]`` table;
        absent, the library robot's own controller, V+ for every robot of the library and for
        any other robot).
    guard_speed : float or None, default None
        Speed of the guarded descent of touch-triggered motions (m/s, ``[motion] guard_speed``);
        None: the planner's (the largest whose stop after a detected touch takes 70 % of the force
        limit). A speed whose stop alone would exceed the limit makes the scenario infeasible.
    """

    peg: Peg
    hole: Hole
    misalignment: Misalignment
    force_limit: float
    robot: Scara = field(default_factory=Scara.adept_one)
    insertion_pose: tuple[float, float, float] = (0.0, math.pi / 2, -math.pi / 2)
    friction: float = 0.1
    contact: ContactModel = field(default_factory=ContactModel)
    force_limit_kind: str = "resultant"
    moment_limit: float | None = None
    start_height: float = 0.025
    standoff: float = 0.0005
    insertion_depth: float = 0.010
    settle_time: float = 0.05
    dt: float = 1e-4
    error_control: ErrorControl | None = None
    sensor: WristSensor | None = None
    guard_speed: float | None = None
    controller: Controller = field(default_factory=Controller)

    def __post_init__(self) -> None:
        for name, kind, where in (
            ("robot", Scara, "peginsert.Scara"),
            ("peg", Peg, "peginsert.Peg"),
            ("hole", Hole, "peginsert.Hole"),
            ("misalignment", Misalignment, "peginsert.Misalignment"),
            ("contact", ContactModel, "peginsert.contact.ContactModel"),
        ):
            if not isinstance(getattr(self, name), kind):
                raise ParameterError(name, type(getattr(self, name)).__name__, f"a {where}")
        pose = tuple(float(v) for v in self.insertion_pose)
        if len(pose) != 3:
            raise ParameterError("insertion_pose", self.insertion_pose, "3 joint angles (rad)")
        self.robot.check_pose(pose, "insertion_pose")
        if not abs(math.sin(pose[1])) >= MIN_ABS_SIN_ELBOW:
            raise ParameterError(
                "insertion_pose[1]",
                pose[1],
                f"away from the elbow singularity: |sin theta2| >= {MIN_ABS_SIN_ELBOW:g} (rad; the arm cannot comply there)",
            )
        object.__setattr__(self, "insertion_pose", pose)
        if self.misalignment.shape != ():
            raise ParameterError("misalignment", self.misalignment.shape, "a single misalignment (shape ())")
        check_column("friction", self.friction)
        _check("force_limit", self.force_limit, 0.0, math.inf, "finite and > 0 (N)")
        if self.force_limit_kind not in FORCE_LIMIT_KINDS:
            raise ParameterError("force_limit_kind", self.force_limit_kind, f"one of {', '.join(FORCE_LIMIT_KINDS)}")
        if self.moment_limit is not None:
            _check("moment_limit", self.moment_limit, 0.0, math.inf, "> 0 (N m)")
        _check("start_height", self.start_height, 0.0, 1.0, "in (0, 1] (m)")
        _check("standoff", self.standoff, 0.0, self.start_height, f"in (0, start_height = {self.start_height}) (m)")
        if not float(self.standoff) < float(self.start_height):
            raise ParameterError("standoff", self.standoff, f"in (0, start_height = {self.start_height}) (m)")
        _check("insertion_depth", self.insertion_depth, 0.0, 1.0, "in (0, 1] (m)")
        _check("settle_time", self.settle_time, 0.0, 60.0, "in [0, 60] (s)", closed=True)
        _check(
            "dt",
            self.dt,
            MIN_DT,
            0.01,
            f"in [{MIN_DT:g}, 0.01] (s): finer, a verification takes over 1e8 steps",
            closed=True,
        )
        for name, value in (
            ("peg.width", self.peg.width),
            ("hole.width", self.hole.width),
            ("peg.chamfer_width", self.peg.chamfer_width),
            ("hole.chamfer_width", self.hole.chamfer_width),
        ):
            part = column(name.replace(".", "_"))  # the parts' other limits: Peg and Hole
            if not part.contains(value):
                raise ParameterError(name, value, f"{part.allowed_for(value)}: parts up to a metre")
        if self.peg.width >= self.hole.width:
            raise ParameterError("hole.width", self.hole.width, f"> peg.width = {self.peg.width} (m): the peg must fit")
        if self.guard_speed is not None:
            slowest = float(self.standoff) / MAX_GUARD_DESCENT_S
            _check(
                "guard_speed",
                self.guard_speed,
                0.0,
                self.robot.quill_full_speed,
                f"in [{slowest:g}, {self.robot.quill_full_speed:g}] (m/s): at most the robot's full quill speed",
            )
            if not float(self.guard_speed) >= slowest:
                raise ParameterError(
                    "guard_speed",
                    float(self.guard_speed),
                    f"in [{slowest:g}, {self.robot.quill_full_speed:g}] (m/s): the guarded descent over the "
                    f"{1e3 * float(self.standoff):g} mm standoff takes at most {MAX_GUARD_DESCENT_S:g} s "
                    f"(MAX_GUARD_DESCENT_S); at {float(self.guard_speed):g} m/s it would take "
                    f"{float(self.standoff) / float(self.guard_speed):.3g} s of simulated motion in every case",
                )
            object.__setattr__(self, "guard_speed", float(self.guard_speed))
        for name in ("dz", "dx", "dy", "dyaw"):
            check_column(name, float(getattr(self.misalignment, name)), field=f"misalignment.{name}")
        bore = crossing_depth(self.peg, self.hole)
        dz = float(self.misalignment.dz)
        if not float(self.insertion_depth) > bore - dz:
            raise ParameterError(
                "insertion_depth",
                self.insertion_depth,
                f"> {bore - dz:.6g} (m): the depth below the top face where the chamfer crossing ends "
                f"({bore:.6g} m) less misalignment.dz = {dz:g} m (the real top face's height above where the "
                "robot believes it): the peg must enter the bore",
            )
        if not float(self.standoff) + dz < float(self.start_height):
            raise ParameterError(
                "misalignment.dz",
                dz,
                f"< start_height - standoff = {float(self.start_height) - float(self.standoff):g} (m): the "
                "approach stops standoff above the real top face, which must lie below the start",
            )
        if self.error_control is not None and not isinstance(self.error_control, ErrorControl):
            raise ParameterError(
                "error_control", type(self.error_control).__name__, "a peginsert.integrator.ErrorControl or None"
            )
        if self.sensor is not None:
            if not isinstance(self.sensor, WristSensor):
                raise ParameterError("sensor", type(self.sensor).__name__, "a peginsert.sensor.WristSensor or None")
            self.sensor.check_step(self.dt)
        if not isinstance(self.controller, Controller):
            raise ParameterError("controller", type(self.controller).__name__, "a peginsert.controller.Controller")
        for name in ("friction", "force_limit", "start_height", "standoff", "insertion_depth", "settle_time", "dt"):
            object.__setattr__(self, name, float(getattr(self, name)))

    # -- derived -------------------------------------------------------------------------------

    @property
    def q0(self) -> NDArray[np.float64]:
        """The insertion pose as an array (rad)."""
        return np.asarray(self.insertion_pose, dtype=np.float64)

    @property
    def integrator(self) -> str:
        """``"rk4"`` (the fixed step) or ``"rk4-adaptive"``."""
        return INTEGRATORS[0] if self.error_control is None else INTEGRATORS[1]

    @property
    def step_tolerances(self) -> tuple[float, float, float] | None:
        """The error-controlled step's ``(rtol, atol, force_tol)`` the core takes, or None."""
        return None if self.error_control is None else self.error_control.as_core()

    def simulation_table(self) -> dict[str, Any]:
        """The ``[simulation]`` table: ``dt``, ``integrator`` and, for ``"rk4-adaptive"``, the
        tolerances (what a study records beside its rows)."""
        return {"dt": self.dt, "integrator": self.integrator} | (
            {} if self.error_control is None else self.error_control.to_dict()
        )

    @property
    def timing(self) -> Timing | None:
        """When and how a touch-triggered command reacts, the sensor's and the controller's
        (None without a sensor)."""
        return None if self.sensor is None else self.controller.timing(self.sensor)

    @property
    def standoff_depth(self) -> float:
        """The command's depth at the stand-off (m, negative: above): ``standoff`` above the
        hole's real top face, which is ``misalignment.dz`` above the command's zero."""
        return -(self.standoff + float(self.misalignment.dz))

    @property
    def contact_depth(self) -> float:
        """The command's depth at which the tip first touches the chamfer (m): the geometric
        :func:`~peginsert.geometry.chamfer_depth` less the hole's height error ``dz``."""
        return float(chamfer_depth(self.peg, self.hole, self.misalignment)) - float(self.misalignment.dz)

    @property
    def crossing_end(self) -> float:
        """The command's depth at which the chamfer crossing ends (m):
        :func:`~peginsert.geometry.crossing_depth` less ``dz``."""
        return crossing_depth(self.peg, self.hole) - float(self.misalignment.dz)

    @property
    def force_limit_index(self) -> int:
        """Index of :attr:`force_limit_kind` in :data:`~peginsert.insertion.PEAK_KINDS`."""
        return PEAK_KINDS.index(self.force_limit_kind)

    def row(self, mis: Misalignment | None = None) -> NDArray[np.float64]:
        """This scenario as a core scenario row, shape (15,) (optionally another misalignment)."""
        return scenario_rows(
            self.peg,
            self.hole,
            self.misalignment if mis is None else mis,
            friction=self.friction,
            contact_stiffness=self.contact.stiffness,
            contact_damping=self.contact.damping,
        )

    def replace(self, **changes: Any) -> Scenario:
        """A copy with some fields changed."""
        return replace(self, **changes)

    # -- TOML ----------------------------------------------------------------------------------

    @classmethod
    def default(cls) -> Scenario:
        """The embedded default scenario (``peginsert/data/default_scenario.toml``): the Adept
        One inserting a 20 mm square peg with a 1 mm x 45 deg chamfer into a hole with 0.025 mm
        clearance per side."""
        text = resources.files("peginsert").joinpath("data/default_scenario.toml").read_text(encoding="utf-8")
        return cls.from_mapping(tomllib.loads(text), source="peginsert/data/default_scenario.toml")

    @classmethod
    def from_toml(cls, path: str | PathLike[str]) -> Scenario:
        """Read a scenario file (see :meth:`to_toml` for the layout)."""
        data, source = read_toml(path, "scenario")
        return cls.from_mapping(data, source=source, base=Path(path).parent)

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], *, source: str | None = None, base: Path | None = None) -> Scenario:
        """Build a scenario from a parsed TOML document."""
        r = _Reader(data, source)
        r.only(
            {
                "robot",
                "pose",
                "peg",
                "hole",
                "misalignment",
                "contact",
                "limits",
                "motion",
                "simulation",
                "sensor",
                "controller",
            }
        )
        robot = _read_robot(data.get("robot", "adept_one"), source, base)
        pose = r.table("pose", {"insertion_pose"})
        peg = r.table("peg", {"width", "chamfer_width", "chamfer_angle"}, required={"width"})
        hole = r.table("hole", {"width", "chamfer_width", "chamfer_angle"}, required={"width"})
        mis = r.table("misalignment", {"dx", "dy", "dyaw", "dz"})
        contact = r.table("contact", {"friction", "stiffness", "damping", "friction_velocity", "sensor_height"})
        limits = r.table("limits", {"force", "force_kind", "moment"}, required={"force"})
        motion = r.table("motion", {"start_height", "standoff", "insertion_depth", "settle_time", "guard_speed"})
        sim = r.table("simulation", _SIMULATION_KEYS)
        sensor = r.table("sensor", {"kind", *WristSensor.__dataclass_fields__})
        controller = r.table("controller", {"kind", "signal_cycle"})
        defaults = cls.__dataclass_fields__
        try:
            kwargs: dict[str, Any] = {"robot": robot}
            if "insertion_pose" in pose:
                kwargs["insertion_pose"] = r.numbers("pose.insertion_pose", pose["insertion_pose"], 3)
            kwargs["peg"] = Peg(**{k: r.number(f"peg.{k}", v) for k, v in peg.items()})
            kwargs["hole"] = Hole(**{k: r.number(f"hole.{k}", v) for k, v in hole.items()})
            kwargs["misalignment"] = Misalignment(
                **{k: r.number(f"misalignment.{k}", mis.get(k, 0.0)) for k in ("dx", "dy", "dyaw", "dz")}
            )
            if "friction" in contact:
                kwargs["friction"] = r.number("contact.friction", contact["friction"])
            kwargs["contact"] = ContactModel(
                **{k: r.number(f"contact.{k}", v) for k, v in contact.items() if k != "friction"}
            )
            kwargs["force_limit"] = r.number("limits.force", limits["force"])
            if "force_kind" in limits:
                kwargs["force_limit_kind"] = r.string("limits.force_kind", limits["force_kind"])
            if "moment" in limits:
                kwargs["moment_limit"] = r.number("limits.moment", limits["moment"])
            for k, v in motion.items():
                kwargs[k] = r.number(f"motion.{k}", v)
            kwargs |= _read_simulation(r, sim)
            kwargs["sensor"] = _read_sensor(r, sensor)
            kwargs["controller"] = _read_controller(r, controller, data.get("robot", "adept_one"))
            assert set(kwargs) <= set(defaults)
            return cls(**kwargs)
        except ParameterError as e:  # a ConfigError (a key or a type) passes as raised
            # Named as the user wrote it: the TOML key, in the file (the same class; a sensor
            # the controller cannot run, a ConfigError).
            cls_e = ConfigError if e.field.startswith(("sensor.", "controller.")) else type(e)
            raise cls_e(_toml_key(e.field), e.value, e.allowed, source) from None

    def to_toml(
        self,
        path: str | PathLike[str] | None = None,
        *,
        commented: Mapping[str, tuple[str, Mapping[str, Any]]] | None = None,
    ) -> str:
        """The scenario as TOML text (written to ``path`` too when given); the robot is inlined
        as a ``[robot]`` table so that the file stands alone. Every key carries a comment with
        its unit, and short arrays are on one line (:mod:`peginsert.config_text`).
        ``commented`` (``{table: (note, {key: value})}``) adds keys the scenario does not set,
        commented out (``peginsert plan --write-config`` shows every optional key so)."""
        from peginsert.config_text import SCENARIO_KEYS, toml_text

        mis = self.misalignment
        data: dict[str, Any] = {
            "robot": {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.robot.to_dict().items()},
            "pose": {"insertion_pose": list(self.insertion_pose)},
            "peg": {
                "width": self.peg.width,
                "chamfer_width": self.peg.chamfer_width,
                "chamfer_angle": self.peg.chamfer_angle,
            },
            "hole": {
                "width": self.hole.width,
                "chamfer_width": self.hole.chamfer_width,
                "chamfer_angle": self.hole.chamfer_angle,
            },
            "misalignment": {"dx": float(mis.dx), "dy": float(mis.dy), "dyaw": float(mis.dyaw), "dz": float(mis.dz)},
            "contact": {"friction": self.friction, **self.contact.to_dict()},
            "limits": {"force": self.force_limit, "force_kind": self.force_limit_kind}
            | ({} if self.moment_limit is None else {"moment": self.moment_limit}),
            "motion": {
                "start_height": self.start_height,
                "standoff": self.standoff,
                "insertion_depth": self.insertion_depth,
                "settle_time": self.settle_time,
            }
            | ({} if self.guard_speed is None else {"guard_speed": self.guard_speed}),
            "simulation": self.simulation_table(),
        }
        if self.sensor is not None:
            data["sensor"] = self.sensor.to_dict()
        data["controller"] = self.controller.to_dict()
        data["robot"]["joint_limits"] = [list(p) for p in self.robot.joint_limits]
        header = (
            "# peginsert scenario. SI units: m, rad, N, N m, s. Depth is measured down from the hole's top face.\n"
            "# [pose] insertion_pose: joint angles (theta1, theta2, theta4) where the controller believes the\n"
            "# tool is centred over the hole. [misalignment]: where the peg really is relative to the hole\n"
            "# (dx, dy of its axis in the hole frame, dyaw its yaw; dz: the hole's top face above (+) where the\n"
            "# robot believes it). [limits] force_kind: one of\n"
            f"# {', '.join(FORCE_LIMIT_KINDS)}. The robot's masses, inertias and gains are illustrative unless you\n"
            "# replace them with identified values.\n"
            f"# Ranges: |dx|, |dy| <= {MAX_ABS_OFFSET:g} m, |dyaw| < pi/4 rad, |dz| <= {float(_core.MAX_ABS_DZ):g} m; part\n"
            f"# widths up to {MAX_PART_SIZE:g} m, the hole wider than the peg; insertion_depth past the chamfer, at most 1 m;\n"
            f"# insertion_pose theta2 with |sin theta2| >= {MIN_ABS_SIN_ELBOW:g}; simulation.dt in [{MIN_DT:g}, 0.01] s\n"
            "# (a plan of fine steps says how long it will take); contact.stiffness: see docs/method.md,\n"
            '# "Choosing the contact stiffness"; every value is checked, and an error names its key.\n'
        )
        text = toml_text(data, SCENARIO_KEYS, header=header, commented=commented)
        if path is not None:
            write_text_atomic(path, text)
        return text


#: Where each scenario field is written in a scenario TOML (the others keep their names).
_TOML_KEYS = {
    "friction": "contact.friction",
    "force_limit": "limits.force",
    "force_limit_kind": "limits.force_kind",
    "moment_limit": "limits.moment",
    "insertion_pose": "pose.insertion_pose",
    "start_height": "motion.start_height",
    "standoff": "motion.standoff",
    "insertion_depth": "motion.insertion_depth",
    "settle_time": "motion.settle_time",
    "guard_speed": "motion.guard_speed",
    "dt": "simulation.dt",
    "error_control": "simulation",
    "mis": "misalignment",
}


def _toml_key(field: str) -> str:
    """An error's field as the TOML key the user wrote (``force_limit`` -> ``limits.force``,
    ``mis.dx`` -> ``misalignment.dx``), its index or sub-key kept."""
    cut = min((i for i in (field.find("["), field.find(".")) if i >= 0), default=len(field))
    head, rest = field[:cut], field[cut:]
    return _TOML_KEYS.get(head, head) + rest


def _check(name: str, value: Any, lo: float, hi: float, allowed: str, *, closed: bool = False) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
        raise ParameterError(name, value, allowed)
    v = float(value)
    ok = math.isfinite(v) and v <= hi and (v >= lo if closed else v > lo)
    if not ok:
        raise ParameterError(name, v, allowed)


#: The keys of a ``[simulation]`` table.
_SIMULATION_KEYS = {"dt", "integrator", *ErrorControl.__dataclass_fields__}


def read_simulation_table(table: Any, source: str | None) -> dict[str, Any]:
    """A ``[simulation]`` table (of a scenario or a study file) as :class:`Scenario` fields:
    ``dt`` when given and ``error_control`` (None for ``integrator = "rk4"``, the default).
    Errors are :class:`~peginsert.ConfigError` naming the key and ``source``."""
    r = _Reader({"simulation": table}, source)
    return _read_simulation(r, r.table("simulation", _SIMULATION_KEYS))


def _read_simulation(r: _Reader, sim: Mapping[str, Any]) -> dict[str, Any]:
    """The ``[simulation]`` table's fields (see :func:`read_simulation_table`)."""
    out: dict[str, Any] = {"error_control": _read_integrator(r, sim)}
    if "dt" in sim:
        out["dt"] = r.number("simulation.dt", sim["dt"])
    return out


def _read_integrator(r: _Reader, sim: Mapping[str, Any]) -> ErrorControl | None:
    """``[simulation] integrator``: ``"rk4"`` (default; no tolerances) or ``"rk4-adaptive"``
    with ``rtol``, ``atol``, ``force_tol`` (their defaults where absent)."""
    name = r.string("simulation.integrator", sim.get("integrator", INTEGRATORS[0]))
    if name not in INTEGRATORS:
        raise ConfigError("simulation.integrator", name, f"one of {', '.join(INTEGRATORS)}", r.source)
    given = {k: v for k, v in sim.items() if k in ErrorControl.__dataclass_fields__}
    if name == INTEGRATORS[0]:
        if given:
            key = sorted(given)[0]
            raise ConfigError(
                f"simulation.{key}", given[key], f'no tolerance with integrator = "{INTEGRATORS[0]}"', r.source
            )
        return None
    try:
        return ErrorControl(**{k: r.number(f"simulation.{k}", v) for k, v in given.items()})
    except ParameterError as e:
        raise ConfigError(e.field, e.value, e.allowed, r.source) from None


def read_sensor_table(table: Any, source: str | None) -> WristSensor | None:
    """A ``[sensor]`` table (of a scenario or a study file): absent or ``kind = "none"``: no
    sensor; ``kind = "wrist"``: a :class:`WristSensor` from the other keys (their defaults where
    absent). Errors are :class:`~peginsert.ConfigError` naming the key and ``source``."""
    r = _Reader({"sensor": table}, source)
    return _read_sensor(r, r.table("sensor", {"kind", *WristSensor.__dataclass_fields__}))


def _read_sensor(r: _Reader, table: Mapping[str, Any]) -> WristSensor | None:
    """The ``[sensor]`` table's sensor (see :func:`read_sensor_table`)."""
    kind = r.string("sensor.kind", table.get("kind", "none"))
    if kind not in SENSOR_KINDS:
        raise ConfigError("sensor.kind", kind, f"one of {', '.join(SENSOR_KINDS)}", r.source)
    rest = {k: v for k, v in table.items() if k != "kind"}
    if kind == "none":
        if rest:
            key = sorted(rest)[0]
            raise ConfigError(f"sensor.{key}", rest[key], 'no other key with kind = "none"', r.source)
        return None
    values: dict[str, Any] = {}
    for k, v in rest.items():
        values[k] = r.string(f"sensor.{k}", v) if k == "measure" else r.number(f"sensor.{k}", v)
    try:
        return WristSensor(**values)
    except ParameterError as e:
        raise ConfigError(e.field, e.value, e.allowed, r.source) from None


def read_controller_table(table: Any, source: str | None) -> Controller:
    """A ``[controller]`` table (of a scenario or a study file): ``kind`` (``"vplus"``, the
    default, or ``"realtime"``) and, for V+, ``signal_cycle``. Errors are
    :class:`~peginsert.ConfigError` naming the key and ``source``."""
    r = _Reader({"controller": table}, source)
    return _read_controller(r, r.table("controller", {"kind", "signal_cycle"}) or {"kind": "vplus"}, None)


def _read_controller(r: _Reader, table: Mapping[str, Any], robot: Any) -> Controller:
    """The ``[controller]`` table's controller; absent, the library robot's own (V+ for any other
    robot)."""
    if not table:
        from peginsert.robots import library

        for entry in library():
            if isinstance(robot, str) and entry.name == robot:
                return Controller(entry.controller)
        return Controller()
    kind = r.string("controller.kind", table.get("kind", CONTROLLER_KINDS[0]))
    values: dict[str, Any] = {"kind": kind}
    if "signal_cycle" in table:
        values["signal_cycle"] = r.number("controller.signal_cycle", table["signal_cycle"])
    try:
        return Controller(**values)
    except ParameterError as e:
        raise ConfigError(e.field, e.value, e.allowed, r.source) from None


def _read_robot(value: Any, source: str | None, base: Path | None) -> Scara:
    if isinstance(value, str) and not value.strip():
        raise ConfigError(
            "robot",
            value,
            "a robot name (peginsert robots lists them), a robot TOML file, a [robot] table or "
            '{ urdf = "arm.urdf", servo = "gains.toml" }',
            source,
        )
    if isinstance(value, str):
        from peginsert.robots import load_robot, robot_names

        if value in robot_names():  # a robot of the library (peginsert robots lists them)
            return load_robot(value, source=source)
        path = Path(value)
        if base is not None and not path.is_absolute():
            path = base / path
        if not path.exists():
            return load_robot(value, source=source)  # refused, listing the library's names
        return Scara.from_toml(path)
    if isinstance(value, Mapping) and "urdf" in value:  # robot = { urdf = "arm.urdf", servo = "gains.toml" }
        from peginsert.urdf import robot_from_scenario_table

        return robot_from_scenario_table(value, source, base)
    if isinstance(value, Mapping):
        try:
            return Scara.from_mapping(value, source=source, prefix="robot.")
        except ParameterError as e:
            if e.source is not None:
                raise
            # Out of range: name the field as the scenario file spells it ("robot.masses[0]").
            raise type(e)(f"robot.{e.field}", e.value, e.allowed, source) from None
    raise ConfigError("robot", value, '"adept_one", a robot TOML file, or a [robot] table', source)


class _Reader:
    """Key and type checks for a scenario document, errors naming the dotted key."""

    def __init__(self, data: Mapping[str, Any], source: str | None) -> None:
        if not isinstance(data, Mapping):
            raise ConfigError("<document>", data, "a TOML table", source)
        self.data = data
        self.source = source

    def only(self, allowed: set[str]) -> None:
        unknown = sorted(set(self.data) - allowed)
        if unknown:
            raise ConfigError(
                unknown[0], self.data[unknown[0]], f"one of the sections {', '.join(sorted(allowed))}", self.source
            )

    def table(self, name: str, allowed: set[str], *, required: set[str] = frozenset()) -> dict[str, Any]:  # type: ignore[assignment]
        value = self.data.get(name, {})
        if not isinstance(value, Mapping):
            raise ConfigError(name, value, "a table", self.source)
        unknown = sorted(set(value) - allowed)
        if unknown:
            raise ConfigError(
                f"{name}.{unknown[0]}", value[unknown[0]], f"one of {', '.join(sorted(allowed))}", self.source
            )
        missing = sorted(required - set(value))
        if missing:
            raise ConfigError(f"{name}.{missing[0]}", None, "a value (this key is required)", self.source)
        return dict(value)

    def number(self, key: str, value: Any) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(key, value, "a number", self.source)
        return float(value)

    def numbers(self, key: str, value: Any, n: int) -> tuple[float, ...]:
        if not isinstance(value, list) or len(value) != n:
            raise ConfigError(key, value, f"a list of {n} numbers", self.source)
        return tuple(self.number(f"{key}[{i}]", v) for i, v in enumerate(value))

    def string(self, key: str, value: Any) -> str:
        if not isinstance(value, str):
            raise ConfigError(key, value, "a string", self.source)
        return value
