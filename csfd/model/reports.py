"""What a field player tells its teammates about roles every cycle (one value, three seams:
coordination computes it, teamnet carries it, coordination reads the teammates' ones)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class UtilityReport:
    """A robot's role utilities, the role it holds and the role it wants.

    `utilities` maps each field role name to its utility (negated seconds, raw: without
    hysteresis; higher is better); `role_held` is the role the robot pursues, `role_wanted`
    the role the optimal assignment gives it (equal to role_held unless it wants to change;
    None is read as "keep role_held", teamnet's nil); `stamp_s` is when it was computed, on
    the clock of whoever holds the value (a received report is stamped on arrival). The
    goalkeeper publishes empty utilities and role "goalkeeper".
    """

    robot: str
    utilities: Mapping[str, float]
    role_held: str | None
    role_wanted: str | None
    stamp_s: float
