"""How fast a guarded descent may meet the part: the force of its stop after a touch
(docs/method.md, "The guard speed").

The worst touch is the quill landing at the guard speed ``v`` on a flat face, carried by
``STOP_CONTACTS`` contacts. The force on the part is bounded by the sum of two responses of the
quill along its axis (a linear system while in contact, so they superpose):

- the **impact**: the quill's mass ``m`` meeting the contacts' stiffness ``K = 4 k_c`` and damping
  ``C = 4 c_c`` at speed ``v``, against its own servo (``k_q``, ``c_q``). The free response from
  ``y(0) = 0, y'(0) = v`` presses with ``K y + C y' <= v G e^{-sigma t}``, where ``sigma = (C +
  c_q)/(2m)``, ``omega_d^2 = (K + k_q)/m - sigma^2`` and ``G = sqrt(((K - C sigma)/omega_d)^2 +
  C^2)`` (``G = C + K/sigma`` if the contact is overdamped);
- the **push**: the command runs on at ``v`` for up to a sample period plus the longest delay to
  the reaction, ``T = T_s + D``, then brakes in ``v^2/(2a)``, each metre pressing with the
  series stiffness ``k_s = 1/(1/k_q + 1/K)``: ``k_s v t`` at ``t <= T``, ``k_s (v T + v^2/(2a))``
  at the end.

So ``F(t) <= threshold + v G e^{-sigma t} + k_s z(t)``. While the command runs on the bound is
convex in ``t``, and after the stop it only falls, so its largest value is at the impact
(``t = 0``) or at the stop: ``threshold + max(v G, v G e^{-sigma T} + k_s (v T + v^2/(2a)))``. The
threshold is added once: the push is counted from when the force passes it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from peginsert.scenario import Scenario

__all__ = ["STOP_CONTACTS", "GuardStop", "guard_speed_limit", "guard_stop", "series_stiffness", "stop_force"]

#: Contacts assumed to carry a stop on a flat face.
STOP_CONTACTS = 4


def series_stiffness(s: Scenario, contact_stiffness: float | None = None) -> float:
    """The stiffness a stop on a flat face meets along the quill (N/m): the quill servo in series
    with the contacts, ``1 / (1/k_quill + 1/(4 k_contact))``; ``contact_stiffness`` (N/m, per
    contact) defaults to the scenario's."""
    k_c = s.contact.stiffness if contact_stiffness is None else contact_stiffness
    return 1.0 / (1.0 / s.robot.quill_stiffness + 1.0 / (STOP_CONTACTS * k_c))


@dataclass(frozen=True)
class GuardStop:
    """The stop of a guarded descent at ``speed`` on a flat face, by the bound of this module.

    Attributes
    ----------
    speed : float
        The guard speed (m/s).
    force : float
        The bound on the contact force (N): threshold, impact and push at their worst together.
    impact : float
        The impact's peak, ``v G`` (N).
    reach : float
        How far the command runs on after the force passes the threshold (m):
        ``v (T_s + D) + v^2/(2a)``.
    contact_stiffness : float
        The contact stiffness assumed (N/m per contact): the stiffest the plan meets.
    """

    speed: float
    force: float
    impact: float
    reach: float
    contact_stiffness: float


def guard_stop(s: Scenario, v: float, contact_stiffness: float | None = None) -> GuardStop:
    """The stop of a guarded descent at ``v`` (m/s) under the scenario's sensor and controller,
    on contacts of ``contact_stiffness`` (N/m; default the scenario's) and its contact damping."""
    sensor, timing = s.sensor, s.timing
    assert sensor is not None and timing is not None, "a guarded stop needs the scenario's sensor"
    k_c = s.contact.stiffness if contact_stiffness is None else float(contact_stiffness)
    m, k_q, c_q = s.robot.quill_mass, s.robot.quill_stiffness, s.robot.quill_damping
    big_k, big_c = STOP_CONTACTS * k_c, STOP_CONTACTS * s.contact.damping
    sigma = (big_c + c_q) / (2.0 * m)
    w2 = (big_k + k_q) / m - sigma * sigma
    gain = math.hypot((big_k - big_c * sigma) / math.sqrt(w2), big_c) if w2 > 0 else big_c + big_k / sigma
    k_s = series_stiffness(s, k_c)
    t_run = sensor.sample_period + timing.max_delay
    brake = v * v / (2.0 * s.robot.quill_acceleration)
    at_stop = v * (gain * math.exp(-sigma * t_run) + k_s * t_run) + k_s * brake
    force = sensor.threshold_n + max(v * gain, at_stop)
    return GuardStop(v, force, v * gain, v * t_run + brake, k_c)


def stop_force(s: Scenario, v: float, contact_stiffness: float | None = None) -> float:
    """The bound on the contact force of a guarded stop at ``v`` (m/s) (N): :func:`guard_stop`'s."""
    return guard_stop(s, v, contact_stiffness).force


def guard_speed_limit(s: Scenario, force: float, contact_stiffness: float | None = None) -> float:
    """The largest guard speed (m/s) whose :func:`stop_force` is at most ``force`` (N), to 1e-12
    relative; 0 if the threshold alone exceeds it. The bound grows with the speed, so a bisection
    finds it."""
    assert s.sensor is not None
    if force <= s.sensor.threshold_n:
        return 0.0
    lo, hi = 0.0, 1.0
    while stop_force(s, hi, contact_stiffness) <= force:
        lo, hi = hi, 2.0 * hi
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if stop_force(s, mid, contact_stiffness) <= force:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-12 * hi:
            break
    return lo
