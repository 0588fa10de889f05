"""Commanded quill motion: piecewise-quadratic depth profiles with named phases.

Depth is the peg tip's depth below the hole's top face (m), positive into the hole. A profile
is a list of segments; segment ``k`` starts at time ``t_k`` with depth ``z_k``, speed ``v_k``
and constant acceleration ``a_k``, so trapezoidal moves are exact and a sampled plan is a chain
of linear pieces. This is what the Rust verifier follows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from peginsert.errors import ParameterError

__all__ = ["CommandProfile"]

#: Segments shorter than this (s) are rounding leftovers and are dropped.
_MIN_SEGMENT = 1e-12


@dataclass(frozen=True)
class CommandProfile:
    """A depth command ``z(t)`` and its phases.

    Attributes
    ----------
    knots : ndarray, shape (K, 4)
        Segment starts ``(t, z, v, a)`` (s, m, m/s, m/s^2); ``t[0] = 0``, times increasing,
        position continuous. The last segment runs on.
    phase_names : tuple of str
        Names of the phases, in order.
    phase_ends : tuple of float
        End time of every phase but the last (s), increasing; ``len(phase_names) - 1`` of them.
    """

    knots: NDArray[np.float64]
    phase_names: tuple[str, ...] = ("motion",)
    phase_ends: tuple[float, ...] = field(default=())

    def __post_init__(self) -> None:
        k = np.array(self.knots, dtype=np.float64)
        if k.ndim != 2 or k.shape[1] != 4 or k.shape[0] < 1:
            raise ParameterError("knots", k.shape, "shape (K, 4) with K >= 1")
        # Drop segments shorter than _MIN_SEGMENT (rounding leftovers of joined moves): each
        # knot closer than that to the next one gives way to it.
        keep = np.append(np.diff(k[:, 0]) > _MIN_SEGMENT, True)
        if not keep.all():
            t0 = k[0, 0]
            k = k[keep]
            k[0, 0] = t0
        k.setflags(write=False)
        object.__setattr__(self, "knots", k)
        if len(self.phase_ends) != len(self.phase_names) - 1:
            raise ParameterError(
                "phase_ends", self.phase_ends, f"{len(self.phase_names) - 1} times, one per phase but the last"
            )

    # -- construction --------------------------------------------------------------------------

    @classmethod
    def move(cls, z0: float, z1: float, v_max: float, a_max: float, *, name: str = "move") -> CommandProfile:
        """A rest-to-rest trapezoidal (or triangular) move from depth ``z0`` to ``z1`` with speed
        at most ``v_max`` (m/s) and acceleration ``a_max`` (m/s^2); one phase."""
        return cls(_trapezoid(z0, z1, v_max, a_max, v_start=0.0), (name,))

    @classmethod
    def cruise(
        cls, z0: float, z1: float, v: float, a_max: float, *, v_start: float = 0.0, name: str = "move"
    ) -> CommandProfile:
        """From depth ``z0`` at speed ``v_start`` to rest at ``z1``: accelerate (at ``a_max``) to
        ``v``, cruise, decelerate. ``v_start <= v``, and slow enough to stop in the distance,
        ``v_start**2 <= 2 a_max (z1 - z0)``."""
        return cls(_trapezoid(z0, z1, v, a_max, v_start=v_start), (name,))

    @classmethod
    def moves(
        cls,
        z0: float,
        v0: float,
        targets: ArrayLike,
        speeds: ArrayLike,
        stops: ArrayLike,
        a: float,
        *,
        v_after: float | None = None,
        names: tuple[str, ...] | None = None,
    ) -> CommandProfile:
        """Straight-line moves as a controller runs them (docs/method.md, "The controller's
        moves"): from depth ``z0`` at speed ``v0``, move ``k`` goes to ``targets[k]`` (m,
        increasing) at most at ``speeds[k]`` (m/s, > 0), changing speed at the acceleration
        ``a`` (m/s^2) and never faster than a move's speed inside it: a slowing down ends where
        the slower move begins, a speeding up begins there. ``stops[k]``: the move ends at rest
        (a ``BREAK`` after it); otherwise the path is continuous into the next move. The last
        move ends at rest if it stops, else at ``min(speeds[-1], v_after)`` (default: its own
        speed) and runs on at that speed.

        ``names`` gives each move's phase (consecutive equal names are one phase; default: one
        phase, ``"move"``). The same moves give the same knots, bit for bit.
        """
        z_t = np.asarray(targets, dtype=np.float64).ravel()
        v_c = np.asarray(speeds, dtype=np.float64).ravel()
        stop = np.asarray(stops, dtype=bool).ravel()
        k = z_t.size
        if k == 0 or v_c.shape != (k,) or stop.shape != (k,):
            raise ParameterError("targets", z_t.shape, "one or more moves, with as many speeds and stops")
        lengths = np.diff(np.concatenate([[z0], z_t]))
        if not (np.all(np.isfinite(lengths)) and np.all(lengths > 0)):
            raise ParameterError("targets", z_t.tolist(), f"increasing depths below z0 = {z0!r} (m): moves go down")
        if not (np.all(np.isfinite(v_c)) and np.all(v_c > 0)):
            raise ParameterError("speeds", v_c.tolist(), "finite and > 0 (m/s)")
        if not (math.isfinite(a) and a > 0):
            raise ParameterError("a", a, "finite and > 0 (m/s^2)")
        if not (math.isfinite(v0) and v0 >= 0):
            raise ParameterError("v0", v0, "finite and >= 0 (m/s)")
        # Speeds at the boundaries: at rest after a stop, else the slower of the two moves'.
        after = v_c[-1] if v_after is None else min(v_c[-1], float(v_after))
        u = np.empty(k + 1)
        u[0] = v0
        u[1:k] = np.where(stop[:-1], 0.0, np.minimum(v_c[:-1], v_c[1:]))
        u[k] = 0.0 if stop[-1] else after
        for i in range(k - 1, 0, -1):  # room to slow down for what follows
            u[i] = min(u[i], math.sqrt(u[i + 1] ** 2 + 2 * a * lengths[i]))
        if v0 * v0 > u[1] ** 2 + 2 * a * lengths[0] * (1 + 1e-12):
            raise ParameterError(
                "v0", v0, f"<= {math.sqrt(u[1] ** 2 + 2 * a * lengths[0])!r} (m/s): room to slow down in the first move"
            )
        for i in range(1, k + 1):  # within reach of the speed before
            u[i] = min(u[i], math.sqrt(u[i - 1] ** 2 + 2 * a * lengths[i - 1]))
        rows: list[list[float]] = []
        move_ends: list[float] = []
        t, z = 0.0, float(z0)
        for i in range(k):
            s, e, c, length = float(u[i]), float(u[i + 1]), float(v_c[i]), float(lengths[i])
            for dur, acc, speed in _piece(s, e, c, length, a):
                rows.append([t, z, speed, acc])
                t += dur
                z += speed * dur + 0.5 * acc * dur * dur
            z = float(z_t[i])  # the move ends on its target, whatever the rounding of its pieces
            move_ends.append(t)
        rows.append([t, float(z_t[-1]), float(u[k]), 0.0])
        knots = np.array(rows)
        if names is None:
            return cls(knots, ("move",))
        if len(names) != k:
            raise ParameterError("names", names, f"{k} phase names, one per move")
        phase_names = [names[0]]
        phase_ends: list[float] = []
        for i in range(1, k):
            if names[i] != phase_names[-1]:
                phase_names.append(names[i])
                phase_ends.append(move_ends[i - 1])
        return cls(knots, tuple(phase_names), tuple(phase_ends))

    @classmethod
    def from_samples(cls, t: ArrayLike, z: ArrayLike, *, name: str = "motion") -> CommandProfile:
        """Piecewise-linear through samples ``(t[i], z[i])``, ``t[0] = 0``, then holding
        ``z[-1]``."""
        t_a = np.asarray(t, dtype=np.float64)
        z_a = np.asarray(z, dtype=np.float64)
        if t_a.ndim != 1 or t_a.shape != z_a.shape or t_a.size < 2:
            raise ParameterError("t", t_a.shape, "1-D, same shape as z, at least 2 samples")
        v = np.diff(z_a) / np.diff(t_a)
        knots = np.column_stack([t_a, z_a, np.append(v, 0.0), np.zeros_like(t_a)])
        return cls(knots, (name,))

    @classmethod
    def hold(cls, z: float, *, name: str = "hold") -> CommandProfile:
        """Stay at depth ``z``."""
        return cls(np.array([[0.0, z, 0.0, 0.0]]), (name,))

    def then(self, other: CommandProfile, *, after: float | None = None) -> CommandProfile:
        """This profile until ``after`` (default: its last knot), then ``other`` shifted to start
        there. ``other`` must start where this one is at that time."""
        t_join = self.end_time if after is None else float(after)
        mine = self.knots[self.knots[:, 0] < t_join]
        theirs = other.knots.copy()
        theirs[:, 0] += t_join
        z_here, _ = self.at(t_join)
        if abs(z_here - theirs[0, 1]) > 1e-9:
            raise ParameterError("other.knots[0][1] (z)", float(theirs[0, 1]), f"{z_here} (m): where this profile is")
        theirs[0, 1] = z_here
        own_ends = tuple(e for e in self.phase_ends if e < t_join)
        names = self.phase_names[: len(own_ends) + 1] + other.phase_names
        ends = own_ends + (t_join,) + tuple(e + t_join for e in other.phase_ends)
        return CommandProfile(np.vstack([mine, theirs]), names, ends)

    # -- evaluation ----------------------------------------------------------------------------

    @property
    def end_time(self) -> float:
        """Time of the last knot (s): after it the last segment runs on."""
        return float(self.knots[-1, 0])

    def at(self, t: float) -> tuple[float, float]:
        """``(z, v)`` at time ``t`` (s)."""
        z, v = self.sample(np.array([t], dtype=np.float64))
        return float(z[0]), float(v[0])

    def sample(self, t: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(z(t), v(t))`` at the times ``t``, vectorised."""
        t_a = np.asarray(t, dtype=np.float64)
        k = np.clip(np.searchsorted(self.knots[:, 0], t_a, side="right") - 1, 0, None)
        t0, z0, v0, a0 = (self.knots[k, j] for j in range(4))
        tau = t_a - t0
        return z0 + v0 * tau + 0.5 * a0 * tau * tau, v0 + a0 * tau

    def max_speed(self, t0: float, t1: float) -> float:
        """The largest commanded speed over ``[t0, t1]`` (m/s): the speed is piecewise linear, so
        it peaks at a knot or at an end (taking each side of a knot where it jumps)."""
        if t1 <= t0:
            return 0.0
        t_k = self.knots[:, 0]
        inner = t_k[(t_k > t0) & (t_k < t1)]
        right = np.concatenate([[t0], inner])
        left = np.concatenate([inner, [t1]])
        return float(max(np.max(np.abs(self.speed_at(right, "right"))), np.max(np.abs(self.speed_at(left, "left")))))

    def speed_at(self, t: ArrayLike, side: str = "right") -> NDArray[np.float64]:
        """The commanded speed at times ``t`` (m/s), on the segment starting there
        (``side="right"``) or ending there (``"left"``): they differ where the speed jumps."""
        t = np.asarray(t, dtype=np.float64)
        k = np.clip(np.searchsorted(self.knots[:, 0], t, side="right" if side == "right" else "left") - 1, 0, None)
        return np.asarray(self.knots[k, 2] + self.knots[k, 3] * (t - self.knots[k, 0]), dtype=np.float64)

    def phase_at(self, t: float) -> str:
        """The name of the phase running at time ``t``."""
        return self.phase_names[int(np.searchsorted(np.asarray(self.phase_ends), t, side="right"))]

    def phase_spans(self, end: float | None = None) -> list[tuple[str, float, float]]:
        """``(name, start, end)`` of every phase; the last ends at ``end`` (default: the last
        knot)."""
        stop = self.end_time if end is None else end
        starts = (0.0,) + self.phase_ends
        stops = self.phase_ends + (stop,)
        return list(zip(self.phase_names, starts, stops))

    def time_to_reach(self, depth: float) -> float:
        """First time the command reaches ``depth`` (s); ``inf`` if it never does."""
        z = self.knots[:, 1]
        reached = np.flatnonzero(z >= depth - 1e-12)
        if reached.size == 0:
            t_end, z_end, v_end, a_end = self.knots[-1]
            return _solve_reach(z_end, v_end, a_end, depth, t_end)
        k = int(reached[0])
        if k == 0:
            return 0.0
        if z[k] == depth:  # a move's end: its knot holds the time exactly
            return float(self.knots[k, 0])
        t0, z0, v0, a0 = self.knots[k - 1]
        return _solve_reach(z0, v0, a0, depth, t0)

    def window(self, t_from: float) -> CommandProfile:
        """The profile from time ``t_from`` on, re-based to start at t = 0 (phases kept)."""
        z, v = self.at(t_from)
        k = int(np.searchsorted(self.knots[:, 0], t_from, side="right")) - 1
        a = float(self.knots[max(k, 0), 3])
        rest = self.knots[self.knots[:, 0] > t_from].copy()
        rest[:, 0] -= t_from
        knots = np.vstack([[0.0, z, v, a], rest])
        cut = [i for i, e in enumerate(self.phase_ends) if e > t_from]
        first = cut[0] if cut else len(self.phase_ends)
        return CommandProfile(knots, self.phase_names[first:], tuple(self.phase_ends[i] - t_from for i in cut))

    def as_core(self) -> tuple[NDArray[np.float64], list[float]]:
        """The ``(knots, phase_ends)`` pair the Rust core takes."""
        return self.knots, list(self.phase_ends)


def _piece(s: float, e: float, c: float, length: float, a: float) -> list[tuple[float, float, float]]:
    """One move of :meth:`CommandProfile.moves` as ``(duration, acceleration, start speed)``
    pieces: from speed ``s`` to ``e`` over ``length`` (m) with cruise speed ``c`` (m/s, ``e <=
    c``), changing speed at ``a``. Above ``c`` at its start (a move slower than the speed it
    starts with), it slows to ``c`` first; too short to reach ``c``, it peaks below it."""
    out: list[tuple[float, float, float]] = []

    def add(dur: float, acc: float, speed: float) -> None:
        if dur > 0:
            out.append((dur, acc, speed))

    if s > c:
        d1, d2 = (s * s - c * c) / (2 * a), (c * c - e * e) / (2 * a)
        add((s - c) / a, -a, s)
        add(max(length - d1 - d2, 0.0) / c, 0.0, c)
        add((c - e) / a, -a, c)
        return out
    d_acc, d_dec = (c * c - s * s) / (2 * a), (c * c - e * e) / (2 * a)
    if d_acc + d_dec <= length:
        add((c - s) / a, a, s)
        add((length - d_acc - d_dec) / c, 0.0, c)
        add((c - e) / a, -a, c)
        return out
    peak = max(math.sqrt(0.5 * (2 * a * length + s * s + e * e)), s, e)
    add((peak - s) / a, a, s)
    add((peak - e) / a, -a, peak)
    return out


def _solve_reach(z0: float, v0: float, a0: float, depth: float, t0: float) -> float:
    dz = depth - z0
    if abs(a0) < 1e-15:
        return t0 + dz / v0 if v0 > 0 else math.inf
    disc = v0 * v0 + 2 * a0 * dz
    if disc < 0:
        if disc < -1e-9 * (v0 * v0 + abs(2 * a0 * dz)):
            return math.inf
        disc = 0.0  # braking to rest on the depth: rounding only
    tau = (-v0 + math.sqrt(disc)) / a0
    return t0 + tau if tau >= 0 else math.inf


def _trapezoid(z0: float, z1: float, v: float, a: float, *, v_start: float) -> NDArray[np.float64]:
    """Knots of a move from z0 (speed v_start) to rest at z1 >= z0: accelerate to v, cruise,
    brake; triangular when the distance is too short to reach v."""
    for name, value in (("v_max", v), ("a_max", a)):
        if not (math.isfinite(value) and value > 0):
            raise ParameterError(name, value, "finite and > 0")
    if not (0.0 <= v_start <= v):
        raise ParameterError("v_start", v_start, f"in [0, v = {v}] (m/s)")
    d = z1 - z0
    if not (math.isfinite(d) and d >= 0):
        raise ParameterError("z1", z1, f">= z0 = {z0} (m): moves go down")
    # Braking from v_start at a takes v_start^2/2a: a shorter move cannot end at rest.
    if v_start * v_start > 2 * a * d * (1 + 1e-9):
        raise ParameterError(
            "v_start", v_start, f"<= sqrt(2 a_max (z1 - z0)) = {math.sqrt(2 * a * d)!r} (m/s): room to stop"
        )
    if d == 0:
        return np.array([[0.0, z0, 0.0, 0.0]])
    d_acc = (v * v - v_start * v_start) / (2 * a)
    d_dec = v * v / (2 * a)
    if d_acc + d_dec > d:
        # Triangular: peak speed v_peak with (v_peak^2 - v_start^2)/2a + v_peak^2/2a = d (at
        # least v_start: with just room to stop, all braking).
        v = max(math.sqrt(a * d + 0.5 * v_start * v_start), v_start)
        d_acc = (v * v - v_start * v_start) / (2 * a)
        d_dec = v * v / (2 * a)
    t_acc = (v - v_start) / a
    t_cruise = max((d - d_acc - d_dec) / v, 0.0)
    t_dec = v / a
    rows = [[0.0, z0, v_start, a]]
    if t_cruise > 0:
        rows.append([t_acc, z0 + d_acc, v, 0.0])
    rows.append([t_acc + t_cruise, z1 - d_dec, v, -a])
    rows.append([t_acc + t_cruise + t_dec, z1, 0.0, 0.0])
    knots = np.array(rows)
    if t_acc == 0:
        knots = knots[1:]
        knots[0, 0] = 0.0
    return knots
