"""Touch-triggered commands: a guarded move that reacts to the wrist sensor.

A :class:`TouchTriggered` command follows its ``profile`` (the full-speed approach, the guarded
descent at a constant speed, and, if no touch is detected, the rest of the motion) until the
sensor detects a touch between ``arm_from`` and ``arm_until``. When the controller reacts
(:func:`peginsert.controller.reaction_times`), at ``t_r``, it switches to

- the post-touch ``crossing``, anchored there, ``z(t) = z_profile(t_r) + z_crossing(t - t_r)``,
  until ``t_r + crossing.end_time``; it starts at depth 0 with the guard's speed, so the command
  stays continuous (its first piece is the change of speed, at the quill's acceleration limit;
  under a V+ controller, the stop to rest);
- then the finish: a move at ``finish_speed`` from there to rest at the absolute depth
  ``target`` (planned when the reaction comes, as a controller plans a move to a location).

The crossing's phases, ``bore`` (the finish) and ``settle`` replace the last phases of
``profile``. The Rust core runs the switch per case (``rust/core/src/command.rs``);
:meth:`TouchTriggered.reacted` gives the plain profile a case follows once its reaction time is
known.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from peginsert.errors import ParameterError
from peginsert.profile import CommandProfile

__all__ = ["Command", "TouchTriggered"]

#: The phases of the finish: the move to the final depth, then at rest.
FINISH_PHASES = ("bore", "settle")


@dataclass(frozen=True)
class TouchTriggered:
    """A guarded move and the post-touch command it switches to.

    Attributes
    ----------
    profile : CommandProfile
        Followed until the reaction; all of it if no touch is detected.
    crossing : CommandProfile
        The command from the reaction on, relative to it (time from the reaction, s; depth below
        the command's depth then, m), until its last knot; ``crossing.knots[0]`` has depth 0 and
        the guard's speed.
    arm_from, arm_until : float
        Profile times between which a detected touch triggers the reaction (s).
    finish_speed : float
        Cruise speed of the move to the final depth after the crossing (m/s).
    acceleration : float
        Its acceleration (m/s^2): the quill's.
    target : float
        The final depth (m).
    """

    profile: CommandProfile
    crossing: CommandProfile
    arm_from: float
    arm_until: float
    finish_speed: float
    acceleration: float
    target: float

    def __post_init__(self) -> None:
        for name in ("arm_from", "arm_until", "finish_speed", "acceleration", "target"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating)) or not math.isfinite(v):
                raise ParameterError(name, v, "finite")
            object.__setattr__(self, name, float(v))
        if not 0.0 <= self.arm_from <= self.arm_until:
            raise ParameterError("arm_until", self.arm_until, f">= arm_from = {self.arm_from} >= 0 (s)")
        for name in ("finish_speed", "acceleration"):
            if not getattr(self, name) > 0:
                raise ParameterError(name, getattr(self, name), "> 0")
        if float(self.crossing.knots[0, 1]) != 0.0:
            raise ParameterError(
                "crossing.knots[0][1] (z)", float(self.crossing.knots[0, 1]), "0 (m): relative to the reaction"
            )
        names = self.profile.phase_names
        tail = self.crossing.phase_names + FINISH_PHASES
        if len(tail) >= len(names) or names[-len(tail) :] != tail:
            raise ParameterError(
                "crossing.phase_names",
                self.crossing.phase_names,
                f"the phases before {FINISH_PHASES} at the end of {names}",
            )

    @property
    def phase_names(self) -> tuple[str, ...]:
        """The phases, as the profile names them."""
        return self.profile.phase_names

    @property
    def guard_speed(self) -> float:
        """The commanded speed over the armed window (m/s)."""
        return float(self.profile.at(self.arm_from)[1])

    def finish(self, react_at: float) -> CommandProfile:
        """The move to the final depth after a reaction at ``react_at`` (s), in absolute times
        and depths, one phase ``bore``."""
        z_react, _ = self.profile.at(react_at)
        dz, v0 = self.crossing.at(self.crossing.end_time)
        z0, v0, a = z_react + dz, max(v0, 0.0), self.acceleration
        d = self.target - z0
        # As the core plans it (rust/core/src/profile.rs, trapezoid): with no room to stop at the
        # acceleration, brake harder; never pass the target.
        if not d > 0:
            knots = np.array([[0.0, z0, 0.0, 0.0]])
        elif v0 * v0 >= 2 * a * d:
            brake = v0 * v0 / (2 * d)
            knots = np.array([[0.0, z0, v0, -brake], [v0 / brake, self.target, 0.0, 0.0]])
        else:
            knots = CommandProfile.cruise(z0, self.target, max(self.finish_speed, v0), a, v_start=v0).knots.copy()
        knots[:, 0] += react_at + self.crossing.end_time
        return CommandProfile(knots, ("bore",))

    def finish_ends(self, react_at: NDArray[np.float64]) -> NDArray[np.float64]:
        """When the finish comes to rest after reactions at ``react_at`` (s, an array), as
        :meth:`finish` gives it, vectorised."""
        z0, v0, t0 = self._finish_start(react_at)
        ends = t0 + _trapezoid_times(self.target - z0, v0, max(self.finish_speed, v0), self.acceleration)[3]
        return np.asarray(ends, dtype=np.float64)

    def depth_at(self, t: float | NDArray[np.float64], react_at: NDArray[np.float64]) -> NDArray[np.float64]:
        """The commanded depth at profile time ``t`` (s; one time, or one per case) of cases
        reacting at ``react_at`` (s; NaN: no reaction), vectorised (m)."""
        react_at = np.asarray(react_at, dtype=np.float64)
        times = np.broadcast_to(np.asarray(t, dtype=np.float64), react_at.shape)
        z = np.array(self.profile.sample(times.ravel())[0], dtype=np.float64).reshape(react_at.shape)
        done = np.isfinite(react_at) & (react_at <= times)
        if not done.any():
            return z
        r = react_at[done]
        t = times[done]
        anchor, _ = self.profile.sample(r)
        tau = t - r
        crossing, _ = self.crossing.sample(np.minimum(tau, self.crossing.end_time))
        z0, v0, t0 = self._finish_start(r)
        d = self.target - z0
        t_acc, t_cruise, peak, t_end, brake = _trapezoid_times(
            d, v0, max(self.finish_speed, v0), self.acceleration, full=True
        )
        u = np.clip(t - t0, 0.0, None)
        a = self.acceleration
        acc = np.minimum(u, t_acc)
        cru = np.clip(u - t_acc, 0.0, t_cruise)
        dec = np.clip(u - t_acc - t_cruise, 0.0, np.maximum(t_end - t_acc - t_cruise, 0.0))
        a_dec = np.where(brake, np.divide(v0 * v0, 2 * np.where(d > 0, d, 1.0)), a)
        v_dec0 = np.where(brake, v0, peak)
        moved = v0 * acc + 0.5 * a * acc * acc + peak * cru + v_dec0 * dec - 0.5 * a_dec * dec * dec
        moved = np.where(d > 0, np.minimum(moved, d), 0.0)
        z[done] = np.where(tau < self.crossing.end_time, anchor + crossing, z0 + moved)
        return z

    def _finish_start(self, react_at: NDArray[np.float64]) -> tuple[NDArray[np.float64], float, NDArray[np.float64]]:
        anchor, _ = self.profile.sample(react_at)
        dz, v0 = self.crossing.at(self.crossing.end_time)
        return anchor + dz, max(v0, 0.0), react_at + self.crossing.end_time

    def latest_end(self, max_delay: float) -> float:
        """The latest time the command can come to rest (s): the profile's end, or a reaction
        ``max_delay`` (s) after a touch at the end of the armed window (the deepest touch)
        followed by the crossing and the finish."""
        late = self.arm_until + max_delay
        return max(self.profile.end_time, self.finish(late).end_time)

    def reacted(self, react_at: float) -> CommandProfile:
        """The plain profile a case follows when its reaction comes at ``react_at`` (s): the
        profile until then, the crossing, the finish; ``NaN`` (no touch detected) gives the
        profile itself. Its phase ends are the kernel's for that case."""
        if not math.isfinite(react_at):
            return self.profile
        z, _ = self.profile.at(react_at)
        shifted = self.crossing.knots.copy()
        shifted[:, 0] += react_at
        shifted[:, 1] += z
        finish = self.finish(react_at)
        before = self.profile.knots[self.profile.knots[:, 0] < react_at]
        n_after = len(self.crossing.phase_names) + len(FINISH_PHASES)
        first = len(self.phase_names) - n_after
        own = tuple(e for e in self.profile.phase_ends[:first] if e < react_at)
        ends = (
            own
            + (react_at,) * (first - len(own))
            + tuple(e + react_at for e in self.crossing.phase_ends)
            + (react_at + self.crossing.end_time, finish.end_time)
        )
        knots = np.vstack([before, shifted[shifted[:, 0] < finish.knots[0, 0]], finish.knots])
        return CommandProfile(knots, self.phase_names, ends)

    def window(self, t_from: float) -> TouchTriggered:
        """The command from profile time ``t_from`` on, re-based to start at t = 0."""
        return TouchTriggered(
            self.profile.window(t_from),
            self.crossing,
            self.arm_from - t_from,
            self.arm_until - t_from,
            self.finish_speed,
            self.acceleration,
            self.target,
        )

    def as_core(
        self,
    ) -> tuple[
        tuple[NDArray[np.float64], list[float]],
        tuple[float, float, tuple[NDArray[np.float64], list[float]], tuple[float, float, float, float]],
    ]:
        """The ``(profile, (arm_from, arm_until, crossing, finish))`` pair the Rust core takes."""
        finish = (self.crossing.end_time, self.finish_speed, self.acceleration, self.target)
        return self.profile.as_core(), (self.arm_from, self.arm_until, self.crossing.as_core(), finish)


def _trapezoid_times(d: NDArray[np.float64], v0: float, v: float, a: float, *, full: bool = False) -> Any:
    """Durations of the finish moves over distances ``d`` (m, an array) from speed ``v0``, as
    the core plans them: ``(t_acc, t_cruise, peak speed, t_end, braking only)``; without
    ``full``, index 3 is the time to rest."""
    d = np.asarray(d, dtype=np.float64)
    pos = np.where(d > 0, d, 1.0)
    brake = (d > 0) & (v0 * v0 >= 2 * a * pos)
    tri = (v * v - v0 * v0) / (2 * a) + v * v / (2 * a) > pos
    peak = np.where(tri, np.maximum(np.sqrt(a * pos + 0.5 * v0 * v0), v0), v)
    d_acc = (peak * peak - v0 * v0) / (2 * a)
    d_dec = peak * peak / (2 * a)
    t_acc = (peak - v0) / a
    t_cruise = np.maximum((pos - d_acc - d_dec) / peak, 0.0)
    t_end = t_acc + t_cruise + peak / a
    t_acc = np.where(brake, 0.0, t_acc)
    t_cruise = np.where(brake, 0.0, t_cruise)
    t_end = np.where(brake, 2 * pos / max(v0, 1e-300), t_end)
    t_end = np.where(d > 0, t_end, 0.0)
    return (t_acc, t_cruise, peak, t_end, brake) if full else (t_acc, t_cruise, peak, t_end)


#: What the verifier follows: a plain profile, or a touch-triggered command.
Command = CommandProfile | TouchTriggered
