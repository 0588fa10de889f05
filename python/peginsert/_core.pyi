"""Type stubs of the Rust extension ``peginsert._core`` (hand-written; checked by
``python -m mypy.stubtest peginsert._core``). The public API is the ``peginsert`` package."""

from typing import Any, Final

import numpy as np
from numpy.typing import ArrayLike, NDArray
from typing_extensions import Self, disjoint_base

__all__ = [
    "__version__",
    "STATUS_NAMES",
    "MAX_RATE_DT",
    "MIN_ABS_SIN_ELBOW",
    "LANES",
    "MAX_DECAY_DT",
    "SCENARIO_COLUMNS",
    "SCENARIO_UNITS",
    "PEAK_KINDS",
    "OUTPUT_FIELDS",
    "MIN_THRESHOLD_TO_NOISE",
    "MAX_ABS_DZ",
    "MAX_SENSOR_PERIOD",
    "SENSOR_MEASURES",
    "Scara",
    "simulate_response",
    "simulate_insertion",
    "reaction_times",
    "resolved_force_scales",
    "scenario_columns",
    "scenario_rules",
    "validate_scenarios",
    "column_allowed",
    "rule_allowed",
    "check_sensor",
    "simd_isa",
    "select_simd_isa",
]

__version__: Final[str]
STATUS_NAMES: Final[list[str]]
MAX_RATE_DT: Final[float]
MIN_ABS_SIN_ELBOW: Final[float]
LANES: Final[int]
MAX_DECAY_DT: Final[float]
SCENARIO_COLUMNS: Final[list[str]]
SCENARIO_UNITS: Final[list[str]]
PEAK_KINDS: Final[list[str]]
#: ``simulate_insertion``'s per-case outputs in order: ``(name, per-case shape, dtype)``, the
#: shape one of ``"sample_vector"`` (S, 3), ``"sample"`` (S,), ``"phase_kinds"`` (P, K),
#: ``"scalar"`` ().
OUTPUT_FIELDS: Final[tuple[tuple[str, str, str], ...]]
MIN_THRESHOLD_TO_NOISE: Final[float]
MAX_ABS_DZ: Final[float]
MAX_SENSOR_PERIOD: Final[float]
SENSOR_MEASURES: Final[list[str]]

_F64 = NDArray[np.float64]
_Pair = tuple[float, float]
_Triple = tuple[float, float, float]

@disjoint_base
class Scara:
    """A planar SCARA with joint-servo compliance and a position-servoed quill; immutable.

    Joints ``(theta1, theta2, theta4)`` about vertical axes, angles in rad positive
    counter-clockwise seen from above; SI units throughout.

    Parameters
    ----------
    link_lengths : (a1, a2)
        Shoulder-to-elbow and elbow-to-wrist lengths (m), > 0.
    masses : (m1, m2, m4)
        Link 1, link 2, and quill + gripper + peg on the wrist axis (kg), > 0.
    com_distances : (r1, r2)
        COM of link 1 from joint 1 and of link 2 from joint 2 (m), >= 0.
    inertias : (I1, I2, I4)
        Link inertias about their COMs and the wrist spin inertia (kg m^2), > 0.
    servo_stiffness, servo_damping : (3,) per joint
        Servo Kp (N m/rad, > 0) and Kd (N m s/rad, >= 0).
    servo_integral : (3,), default (0, 0, 0)
        Servo Ki (N m/(rad s), >= 0).
    coulomb_friction, viscous_friction : (3,), default (0, 0, 0)
        Joint friction (N m; N m s/rad), >= 0.
    friction_velocity : float, default 0.01
        Regularisation rate of the Coulomb friction (rad/s), > 0.
    joint_limits : ((lo, hi),) * 3, default (-pi, pi) each
        Joint ranges (rad).
    quill_mass, quill_stiffness, quill_damping : float, default 2.0, 2e6, 2800.0
        The quill axis (kg, N/m, N s/m).
    quill_full_speed : float, default 0.5
        The quill speed that "100 %" means (m/s).
    quill_acceleration : float, default 10.0
        The quill acceleration of trapezoidal moves (m/s^2).
    name : str, default "custom"
        A label for reports.

    Every parameter must also lie in its physical range (``link_lengths`` 1e-3 to 10 m,
    ``masses`` 1e-3 to 1e4 kg, ``inertias`` 1e-6 to 1e4 kg m^2, ``servo_stiffness`` 1e-3 to 1e9
    N m/rad, ...; docs/method.md, "The arm"): outside, a ``ParameterError`` names it.
    """

    def __new__(
        cls,
        *,
        link_lengths: _Pair,
        masses: _Triple,
        com_distances: _Pair,
        inertias: _Triple,
        servo_stiffness: _Triple,
        servo_damping: _Triple,
        servo_integral: _Triple = ...,
        coulomb_friction: _Triple = ...,
        viscous_friction: _Triple = ...,
        friction_velocity: float = 0.01,
        joint_limits: tuple[_Pair, _Pair, _Pair] = ...,
        quill_mass: float = 2.0,
        quill_stiffness: float = 2.0e6,
        quill_damping: float = 2800.0,
        quill_full_speed: float = 0.5,
        quill_acceleration: float = 10.0,
        name: str = ...,
    ) -> Self: ...
    @property
    def name(self) -> str: ...
    @property
    def link_lengths(self) -> _Pair: ...
    @property
    def masses(self) -> _Triple: ...
    @property
    def com_distances(self) -> _Pair: ...
    @property
    def inertias(self) -> _Triple: ...
    @property
    def servo_stiffness(self) -> _Triple: ...
    @property
    def servo_damping(self) -> _Triple: ...
    @property
    def servo_integral(self) -> _Triple: ...
    @property
    def coulomb_friction(self) -> _Triple: ...
    @property
    def viscous_friction(self) -> _Triple: ...
    @property
    def friction_velocity(self) -> float: ...
    @property
    def joint_limits(self) -> tuple[_Pair, _Pair, _Pair]: ...
    @property
    def quill_mass(self) -> float: ...
    @property
    def quill_stiffness(self) -> float: ...
    @property
    def quill_damping(self) -> float: ...
    @property
    def quill_full_speed(self) -> float: ...
    @property
    def quill_acceleration(self) -> float: ...
    def to_dict(self) -> dict[str, Any]:
        """Every constructor argument, by name."""
    def __eq__(self, other: object, /) -> bool: ...
    def __hash__(self) -> int: ...
    def check_pose(self, q: ArrayLike, field: str = "q") -> None:
        """Raise ParameterError unless ``q`` (3,) is finite and inside the joint limits."""
    def forward_kinematics(self, q: ArrayLike) -> _F64:
        """Tool pose ``(x, y, phi)`` in the base frame (m, m, rad), shape (3,)."""
    def jacobian_hand(self, q: ArrayLike) -> _F64:
        """Hand-frame Jacobian ``J_H(q)``, shape (3, 3): rows ``(x_H, y_H, phi)``, columns
        ``(theta1, theta2, theta4)``; independent of theta1, ``det = a1 a2 sin(theta2)``."""
    def jacobian_base(self, q: ArrayLike) -> _F64:
        """Base-frame Jacobian ``J_0(q)``, shape (3, 3), rows ``(x, y, phi)``."""
    def mass_matrix(self, q: ArrayLike) -> _F64:
        """Mass matrix ``M(q)`` (kg m^2), shape (3, 3), symmetric positive definite."""
    def bias_torques(self, q: ArrayLike, qd: ArrayLike) -> _F64:
        """Velocity-dependent torques ``V(q, qd)`` (N m), shape (3,)."""
    def coriolis_matrix(self, q: ArrayLike, qd: ArrayLike) -> _F64:
        """``C(q, qd)`` with ``C qd = V`` and ``dM/dt - 2C`` skew-symmetric, shape (3, 3)."""
    def joint_acceleration(
        self, q: ArrayLike, qd: ArrayLike, q0: ArrayLike, tau_ext: ArrayLike, integral: ArrayLike | None = None
    ) -> _F64:
        """``M^-1 (tau_ext - V + K)`` (rad/s^2), shape (3,), with the servo ``K`` holding
        ``q0`` (integral state ``integral``, default zero) and joint friction."""
    def compliance_hand(self, q: ArrayLike) -> _F64:
        """Tool compliance ``J_H Kp^-1 J_H^T`` in the hand frame, shape (3, 3)."""
    def stiffness_hand(self, q: ArrayLike) -> _F64:
        """Tool stiffness, the inverse of :meth:`compliance_hand`, shape (3, 3) (N/m, N m/rad);
        raises SingularPoseError when ``|sin(theta2)| < MIN_ABS_SIN_ELBOW``."""
    def natural_frequencies(self, q: ArrayLike) -> _F64:
        """Undamped natural frequencies (Hz, ascending), shape (3,)."""
    def natural_modes(self, q: ArrayLike) -> tuple[_F64, _F64]:
        """``(frequencies_hz, damping_ratios)``, each shape (3,)."""
    def fastest_rate(self, q: ArrayLike) -> float:
        """Largest ``|lambda|`` of the state matrix linearised at rest at ``q`` (rad/s)."""

def simulate_response(
    robot: Scara,
    q0s: NDArray[np.float64],
    wrenches: NDArray[np.float64],
    *,
    duration: float,
    dt: float,
    wrench_frame: str,
    sample_every: int,
    tolerances: tuple[float, float, float] | None = None,
    threads: int | None = None,
) -> tuple[_F64, _F64, _F64, _F64, _F64, NDArray[np.uint8], NDArray[np.uint32], NDArray[np.uint32]]:
    """Batched step response: ``(t, q, qd, deflection, deflection_rate, status, steps, rejected)``;
    ``tolerances`` ``(rtol, atol, force_tol)`` takes error-controlled steps."""

_Profile = tuple[NDArray[np.float64], list[float]]
_Reaction = tuple[float, float, _Profile, tuple[float, float, float, float]]

def simulate_insertion(
    robot: Scara,
    q0: ArrayLike,
    scenarios: NDArray[np.float64],
    commands_: list[tuple[_Profile, _Reaction | None]],
    command_ids: NDArray[np.int64],
    case_keys: NDArray[np.uint64],
    *,
    friction_velocity: float,
    sensor_height: float,
    force_scale: float,
    duration: float,
    dt: float,
    sensor_: tuple[float, float, float, str, float, float] | None = None,
    abort: tuple[int, float] | None = None,
    tolerances: tuple[float, float, float] | None = None,
    sample_every: int | None = None,
    threads: int | None = None,
    reacted_end: tuple[str, float] | None = None,
) -> dict[str, NDArray[Any]]:
    """Batched closed-loop insertion with contact. ``scenarios`` has shape (N, 15), columns
    ``SCENARIO_COLUMNS`` (each row carries its contact stiffness and damping); ``commands_`` are ``(profile, reaction)`` with a profile
    ``(knots (K, 4) of (t, z, v, a), phase_ends)`` and a reaction ``None`` or
    ``(arm_from, arm_until, crossing profile, (finish start, speed, acceleration, target))``;
    ``command_ids`` (N,) picks one per case and ``case_keys`` (N,) keys its sensor noise;
    ``sensor_`` is ``(sample_period, noise_n, threshold_n, measure, latency, signal_cycle)``; ``abort`` is
    ``(PEAK_KINDS index, level)``; ``tolerances`` ``(rtol, atol, force_tol)`` takes
    error-controlled steps; ``reacted_end`` ``("finish" | "crossing", seconds)`` stops a case
    that reacted that long after its finish comes to rest or its crossing ends (None: at the
    grid's end). Returns ``t``, ``force_hand``, ``moment_hand``, ``sensor_moment``,
    ``pose_hole`` (N, S, 3), ``depth``, ``depth_cmd``, ``penetration`` (N, S), ``peaks``
    (N, P, len(PEAK_KINDS)), ``final_depth``, ``first_contact``, ``detect_time``, ``steps``,
    ``rejected``, ``status`` (N,); the per-sample arrays have S = 0 when ``sample_every`` is
    None. The shapes are those of ``OUTPUT_FIELDS``; a request whose outputs cannot be
    allocated (their size overflows, or exceeds the machine's memory) raises MemoryError before
    anything is allocated."""

def reaction_times(
    sensor_: tuple[float, float, float, str, float, float],
    detect_time: NDArray[np.float64],
    case_keys: NDArray[np.uint64],
    *,
    dt: float,
) -> NDArray[np.float64]:
    """When the controller reacts to touches detected at ``detect_time`` (s, shape (N,), NaN:
    none, giving NaN) in the cases keyed ``case_keys`` (N,), as ``simulate_insertion`` schedules
    them: ``latency`` later, or with a ``signal_cycle`` at the first tick of the case's cycle
    (its phase drawn from its key) at or after that. The sensor is checked against ``dt`` (s)."""

def resolved_force_scales(
    robot: Scara,
    q0: ArrayLike,
    scenarios: NDArray[np.float64],
    *,
    friction_velocity: float,
    dt: float,
) -> NDArray[np.float64]:
    """The largest total normal force (N), per scenario row (N, 15), at which the step ``dt``
    (s) resolves the row's fastest linearised mode at the pose ``q0``: the ``force_scale`` up to
    which ``simulate_insertion``'s step check passes; shape (N,). ``inf`` for a frictionless
    row, ``-inf`` where ``dt`` does not resolve the row even without a normal force."""

_Column = tuple[str, str, float, float, bool, bool, str]

def scenario_columns() -> tuple[_Column, ...]:
    """The scenario row's columns in order, ``(name, unit, lower, upper, lower_closed,
    upper_closed, doc)`` each: a value is allowed when finite and within the limits (``-inf`` /
    ``inf``: none on that side; ``*_closed``: the limit itself allowed)."""

def scenario_rules() -> tuple[tuple[str, float, str, str, str], ...]:
    """The rules between columns, ``(column, factor, of, words, doc)`` each: ``row[column] <
    factor * row[of]`` (column names; ``words`` is the limit as messages write it,
    ``"peg_width/2"``)."""

def validate_scenarios(scenarios: NDArray[np.float64]) -> None:
    """Checks scenario rows, shape (N, 15) float64, as ``simulate_insertion`` does; raises the
    ParameterError it would (``scenarios[i][j] (column)``) or a ShapeError."""

def column_allowed(name: str, value: float | None = None) -> str:
    """The core's words for the range of column ``name`` when it refuses ``value`` (``"finite
    (m)"`` for a NaN or an infinity); without a value, the range (``"in [-0.05, 0.05] (m)"``).
    Raises ParameterError for a name that is no column's."""

def rule_allowed(column: str, value: float, side: str = "column") -> str:
    """The core's words for the range of ``column``, limited by a rule, when the column limiting
    it holds ``value`` (``"in [0, peg_width/2 = 0.01) (m)"``); with ``side="of"``, the range of
    the limiting column when ``column`` holds ``value`` (``"> peg_chamfer_width / 0.5 = 0.002
    (m)"``)."""

def check_sensor(sensor_: tuple[float, float, float, str, float, float], *, dt: float | None = None) -> None:
    """Checks a sensor ``(sample_period, noise_n, threshold_n, measure, latency, signal_cycle)``
    as a simulation does, and against the step ``dt`` (s) when given; raises the core's
    ParameterError naming the field (``sensor.threshold_n``)."""

def simd_isa() -> str:
    """The SIMD instruction set the kernels run on."""

def select_simd_isa(name: str) -> str:
    """Select ``"auto"``, ``"avx512"``, ``"avx2"`` or ``"portable"``; returns the one in effect."""
