"""The contact model of the verifying simulation: penalty stiffness and damping per contact,
regularised Coulomb friction, and where the wrist force sensor sits (docs/method.md, "Contact").

The friction *coefficient* and the contact's stiffness and damping are given per case, in the
scenario rows (a tolerance study may sample them: ``friction``, ``contact_stiffness``,
``contact_damping``); the values here are the scenario's nominal ones, which
:meth:`~peginsert.Scenario.row` writes into the rows. The friction regularisation and the
sensor height are shared by all cases.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

from peginsert.errors import ParameterError
from peginsert.scenario_columns import check_column

__all__ = ["MIN_FRICTION_VELOCITY", "ContactModel"]

#: The slowest friction regularisation speed (m/s): below it, no practical step resolves the
#: friction's viscous coefficient ``mu N / eps``.
MIN_FRICTION_VELOCITY = 1e-6


@dataclass(frozen=True)
class ContactModel:
    """Penalty contact between peg corners and the hole's faces.

    Attributes
    ----------
    stiffness : float, default 1e7
        Penalty stiffness per corner contact (N/m): 10 N/um, stiff next to the 25 um clearance
        of a precision fit yet resolved by RK4 at dt = 1e-4 s.
    damping : float, default 1500
        Penalty damping per contact (N s/m): about 11 % of critical against the arm's lateral
        mass, a coefficient of restitution near 0.7 as for steel on steel.
    friction_velocity : float, default 2e-3
        Slip speed (m/s) below which Coulomb friction is regularised,
        ``-mu N v / sqrt(v^2 + eps^2)``: fully developed above a few mm/s.
    sensor_height : float, default 0.1
        Height of the wrist force/torque sensor above the peg's tip (m); the moments it reads
        are ``M + (0, 0, -h) x F`` (the paper's eq 11 with its sign corrected).
    """

    stiffness: float = 1.0e7
    damping: float = 1500.0
    friction_velocity: float = 2.0e-3
    sensor_height: float = 0.1

    def __post_init__(self) -> None:
        # The stiffness and damping are scenario-row columns: the core's table checks them.
        for name in ("stiffness", "damping"):
            object.__setattr__(self, name, check_column(f"contact_{name}", getattr(self, name), f"contact.{name}"))
        for name, positive in (("friction_velocity", True), ("sensor_height", False)):
            v = getattr(self, name)
            if (
                isinstance(v, bool)
                or not isinstance(v, (int, float))
                or not math.isfinite(v)
                or v < 0
                or (positive and v == 0)
            ):
                raise ParameterError(f"contact.{name}", v, "finite and > 0" if positive else "finite and >= 0")
            object.__setattr__(self, name, float(v))
        if not self.friction_velocity >= MIN_FRICTION_VELOCITY:
            # A slower regularisation is a viscous coefficient mu N / eps no step resolves.
            raise ParameterError(
                "contact.friction_velocity", self.friction_velocity, f"finite and >= {MIN_FRICTION_VELOCITY:g} (m/s)"
            )

    def to_dict(self) -> dict[str, Any]:
        """The fields by name."""
        return asdict(self)
