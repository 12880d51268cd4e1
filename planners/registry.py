"""The planners by name: the one place that maps `[planner] algorithm` to a planner.

`PLANNER_NAMES` is what the configuration accepts (planners.params declares it as the
choices of `algorithm`, so an unknown name is refused when the config loads);
`make_planner(field, config)` builds the configured planner. The planner modules are imported
when a planner is made, not when the names are read: loading the configuration does not load
numba or scipy.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from planners.errors import UnknownPlanner

if TYPE_CHECKING:
    from csfd.model.field import FieldGeometry
    from planners.base import Planner
    from planners.params import PlannerConfig


def _potential_field(field: FieldGeometry, config: PlannerConfig) -> Planner:
    from planners.potential_field.planner import planner_for

    return planner_for(field, config.potential)


def _visibility(field: FieldGeometry, config: PlannerConfig) -> Planner:
    from planners.visibility import VisibilityGraphPlanner

    return VisibilityGraphPlanner(field, config.visibility)


@dataclass(frozen=True, slots=True)
class PlannerEntry:
    name: str
    # How reports and figures call it.
    label: str
    make: Callable[[FieldGeometry, PlannerConfig], Planner]


_ENTRIES = (
    PlannerEntry("potential_field", "potential field (CS Freiburg 2001)", _potential_field),
    PlannerEntry("visibility", "extended visibility graph (CS Freiburg 1998)", _visibility),
)
PLANNERS = {e.name: e for e in _ENTRIES}
PLANNER_NAMES = tuple(PLANNERS)


def entry(name: str) -> PlannerEntry:
    """The registry's entry for `name`, or UnknownPlanner naming the known ones."""
    found = PLANNERS.get(name)
    if found is None:
        raise UnknownPlanner(
            f"unknown planner {name!r}: expected one of {', '.join(map(repr, PLANNER_NAMES))}"
        )
    return found


def make_planner(field: FieldGeometry, config: PlannerConfig, name: str | None = None) -> Planner:
    """The planner `name` (default: the configured `config.algorithm`) for this field.

    Potential-field planners are cached per (field, parameters), so making one every cycle
    costs nothing and keeps its precomputed tables.
    """
    return entry(config.algorithm if name is None else name).make(field, config)
