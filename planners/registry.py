"""The planners by name: the one place that maps `[planner] algorithm` to a planner.

The names are those of planners.names, which planners.params declares as the choices of
`algorithm`, so an unknown name is refused when the config loads; `make_planner(field,
config)` builds the configured planner. The planner modules are imported when a planner is
made, not when the names are read: loading the configuration does not load numba or scipy.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from planners.errors import UnknownPlanner
from planners.names import PLANNER_NAMES, POTENTIAL_FIELD, VISIBILITY

__all__ = ["PLANNERS", "PLANNER_NAMES", "PlannerEntry", "entry", "make_planner"]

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
    PlannerEntry(POTENTIAL_FIELD, "potential field (CS Freiburg 2001)", _potential_field),
    PlannerEntry(VISIBILITY, "extended visibility graph (CS Freiburg 1998)", _visibility),
)
PLANNERS = {e.name: e for e in _ENTRIES}
if tuple(PLANNERS) != PLANNER_NAMES:  # pragma: no cover - one side edited without the other
    raise ImportError(f"planners.registry has {tuple(PLANNERS)}, planners.names {PLANNER_NAMES}")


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
