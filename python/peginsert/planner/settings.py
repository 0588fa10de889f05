"""The planner's tunables, in one documented object: the speed searches, the judgement of a
verified run, the step-response designs, and the touch-triggered design. The planner, the robust
study search and the study's evaluator all read :data:`SETTINGS`; nothing else holds a copy."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["SETTINGS", "PlannerSettings"]


@dataclass(frozen=True)
class PlannerSettings:
    """How the planner searches and judges.

    Attributes
    ----------
    search_width : int, default 16
        Speeds tried per round of a multi-section speed search (two blocks of SIMD lanes).
    search_rounds : int, default 3
        Rounds of that search.
    slowest_fraction : float, default 1e-3
        The slowest speed a search considers, as a fraction of full speed (0.1 %).
    gentle_fraction : float, default 2e-3
        The gentle bore speed used while a crossing speed is searched (fraction of full speed).
    search_depth_into_bore : float, default 2e-3
        A search simulates each candidate until its command is this far into the bore (m),
        where these motions peak; the motion it picks is then verified whole.
    depth_tolerance : float, default 5e-5
        How close (m) to its commanded depth a verified run must end: shallower is ``stalled``.
    lead_ramp : float, default 2e-3
        Time over which the quill's lead on a step-response crossing builds up after contact (s).
    hold : float, default 0.03
        How long a crossing-only check holds at the crossing depth (s).
    designs : tuple of float
        Step wrenches tried, as fractions of the way from the floor wrench to the one the limit
        allows by the quasi-static estimate (beyond 1: more than the estimate allows).
    crossing_designs : tuple of float
        Also tried: fractions of the way to the largest wrench whose response still brings the
        peg into the bore.
    crossing_steps : int, default 12
        Bisection steps for that largest crossing wrench.
    touch_margin : float, default 5e-5
        Margin (m) of a touch-triggered plan's stand-off above the earliest contact, and of its
        no-touch depth below the deepest crossing end.
    guard_force_fraction : float, default 0.7
        A guard speed is at most the one whose stop alone, ``k_s (v (T_s + T_l) + v^2/2a)``
        plus the threshold, takes this fraction of the force limit.
    calibration_speed : float, default 1e-3
        Post-touch speed of the calibration run that measures each part's force along its
        crossing (m/s): slow, so that the force is nearly the quasi-static one.
    margin_grid : int, default 80
        Points of the post-touch descent on which the force margin is tabulated.
    slowest_crossing : float, default 5e-4
        The slowest speed of a margin-shaped crossing (m/s), where the margin is used up.
    gain_bounds : (float, float), default (2e-6, 1e-3)
        Range of the margin gain searched (m/s of descent per N of margin).
    search_steps : int, default 7
        Bisection steps of each one-parameter search of a touch-triggered or robust design.
    segment_crossing_fractions : tuple of float, default (1, 0.5, 0.25)
        The constant-speed-segment plan tries the bore at its fastest safe crossing speed times
        each of these, until the bore reaches full speed or a slower crossing no longer
        shortens the cycle, and keeps the quickest.
    step_halvings : int, default 6
        How many times a verifying simulation halves the scenario's step for a case whose forces
        the step does not resolve (``planner.resolved``); beyond, the case is ``dt_too_coarse``.
    constant_depth_into_bore : float, default 5e-4
        The robust safe constant speed is judged until its command is this far below the
        deepest crossing end (m): its peaks come as the peg leaves the chamfer, and the slow
        slide down an aligned bore after that adds no force in this model (a test checks the
        verdicts against whole runs).
    margin_max_factor : float, default 16
        The margins on the contact stiffness and friction (``planner.margins``) are scanned up
        to this multiple of the assumed value.
    margin_warn_factor : float, default 1.5
        A plan whose margin on either is below this factor says so in its verdict line.
    margin_friction_floor : float, default 0.05
        The friction scan's base when the scenario assumes no friction at all.
    converge_band : float, default 0.02
        A verified motion whose peak comes within this fraction of the force limit (either
        side) is verified again at half the step, a quarter, ... until its verdict no longer
        changes (:func:`~peginsert.planner.verify.verify_motion`): a verdict at the limit that
        the step does not resolve is not given.
    converge_halvings : int, default 4
        At most this many halvings (a sixteenth of the scenario's step).
    crossing_pieces : int, default 8
        A varying crossing is run as this many straight-line moves at constant speeds (what a
        controller program executes): the unguarded plan's at the mean speed of its designed
        profile over each piece, the touch-triggered plan's at the slowest speed its force
        margin allows over each piece.
    """

    search_width: int = 16
    search_rounds: int = 3
    slowest_fraction: float = 1e-3
    gentle_fraction: float = 2e-3
    search_depth_into_bore: float = 2e-3
    depth_tolerance: float = 5e-5
    lead_ramp: float = 2e-3
    hold: float = 0.03
    designs: tuple[float, ...] = (0.3, 0.5, 0.7, 0.85, 1.0, 1.25, 1.6, 2.0)
    crossing_designs: tuple[float, ...] = (0.25, 0.5, 0.75, 1.0)
    crossing_steps: int = 12
    touch_margin: float = 5e-5
    guard_force_fraction: float = 0.7
    calibration_speed: float = 1e-3
    margin_grid: int = 80
    slowest_crossing: float = 5e-4
    gain_bounds: tuple[float, float] = (2e-6, 1e-3)
    search_steps: int = 7
    constant_depth_into_bore: float = 5e-4
    segment_crossing_fractions: tuple[float, ...] = (1.0, 0.5, 0.25)
    step_halvings: int = 6
    margin_max_factor: float = 16.0
    margin_warn_factor: float = 1.5
    margin_friction_floor: float = 0.05
    converge_band: float = 0.02
    converge_halvings: int = 4
    crossing_pieces: int = 8


#: The settings every planning and study search uses.
SETTINGS = PlannerSettings()
