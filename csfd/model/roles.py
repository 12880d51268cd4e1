"""The four roles of the CS Freiburg team (paper section 5)."""

from __future__ import annotations

import enum


class Role(enum.StrEnum):
    """A role a player pursues. The values are the names used on the wire and in etc/."""

    GOALKEEPER = "goalkeeper"  # fixed to the robot with the goalkeeper hardware
    ACTIVE = "active"  # in charge of the ball
    STRATEGIC = "strategic"  # secures the defence, well back in our own half
    SUPPORT = "support"  # complements the defence, or presents itself for a pass


# The roles the three mechanically identical field players switch between.
FIELD_ROLES: tuple[Role, ...] = (Role.ACTIVE, Role.STRATEGIC, Role.SUPPORT)


def parse_role(name: object) -> Role | None:
    """The role called `name`, or None for anything else (None, unknown names, other types)."""
    if isinstance(name, str):
        try:
            return Role(name)
        except ValueError:
            return None
    return None
