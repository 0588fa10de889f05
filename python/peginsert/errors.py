"""The exceptions peginsert raises: one root, field-carrying subclasses.

Errors are for malformed input. What a simulation finds (a diverged run, a peg that is not
captured, a force over the limit) is never raised: it is a status in the result.
"""

from __future__ import annotations

__all__ = ["ConfigError", "ParameterError", "PeginsertError", "ShapeError", "SingularPoseError"]


class PeginsertError(Exception):
    """Root of every exception peginsert raises."""


class _FieldError(PeginsertError, ValueError):
    """The fields and message machinery shared by :class:`ParameterError` and
    :class:`ConfigError` (not raised itself)."""

    def __init__(self, field: str, value: object, allowed: str, source: str | None = None) -> None:
        self.field = field
        self.value = value
        self.allowed = allowed
        self.source = source
        super().__init__(self._where() + self._message())

    def _where(self) -> str:
        return f"{self.source}: " if self.source else ""

    def _message(self) -> str:
        return f"{self.field} = {self.value!r} is out of range: allowed {self.allowed}"

    def __reduce__(self) -> tuple[object, ...]:
        return (type(self), (self.field, self.value, self.allowed, self.source))


class ParameterError(_FieldError):
    """A parameter is non-finite or out of its allowed range.

    Attributes
    ----------
    field : str
        The parameter's name, with an index where it is one entry of a tuple
        (``"masses[1]"``) or one case of a batch (``"q0s[12][1] (theta2)"``).
    value : object
        The offending value.
    allowed : str
        The allowed range in words, with units (``"finite and > 0 (kg)"``).
    source : str or None
        The file the value was read from (then ``field`` is its key there), or None.
    """


class ShapeError(ParameterError):
    """An array argument has the wrong shape or dtype; ``value`` is what was given and
    ``allowed`` what is required."""

    def _message(self) -> str:
        return f"{self.field} has shape {self.value}: expected {self.allowed}"


class SingularPoseError(ParameterError):
    """The pose is at or too near the elbow singularity (``sin(theta2) = 0``) for an operation
    that inverts the hand-frame Jacobian."""

    def _message(self) -> str:
        return f"{self.field} = {self.value!r} rad is too close to the elbow singularity: allowed {self.allowed}"


class ConfigError(_FieldError):
    """A configuration file or mapping is malformed: an unknown key, a missing one, or a value
    of the wrong type. A sibling of :class:`ParameterError`, not a kind of it: catch
    :class:`PeginsertError` (or ``ValueError``) for both.

    Attributes
    ----------
    field : str
        The dotted key (``"robot.masses"``).
    value : object
        The offending value (None for a missing key).
    allowed : str
        What the key takes, in words (``"a number"``).
    source : str or None
        The file, or None.
    """

    def _message(self) -> str:
        return f"{self.field} = {self.value!r} is invalid: expected {self.allowed}"
