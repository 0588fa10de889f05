"""How a simulated case ended. A status is data, never an exception."""

from __future__ import annotations

import enum

__all__ = ["Status"]


class Status(enum.IntEnum):
    """Outcome of one simulated case; the codes are those of the Rust core."""

    OK = 0
    """Integrated to the end."""
    DIVERGED = 1
    """The state became non-finite or a joint left half a turn around its setpoint; the samples
    from then on are NaN."""
    DT_TOO_COARSE = 2
    """The step does not resolve the fastest linearised mode (``|lambda|_max * dt > 0.5``);
    the case was not run and its samples are NaN."""
    JOINT_LIMIT = 3
    """A joint left its range; the samples from then on are NaN."""
    OVER_LIMIT = 4
    """A force peak passed the batch's abort level (``abort_above``, set by searches that only
    need a verdict): the run stopped there, its peaks so far are kept, its samples from then on
    are NaN."""
    TOLERANCE_UNMET = 5
    """The error-controlled step could not meet its tolerance above its smallest step (or within
    its budget of steps): the run stopped there; its samples from then on are NaN."""

    @property
    def label(self) -> str:
        """Lower-case name, as the core and the JSON output spell it."""
        return self.name.lower()
