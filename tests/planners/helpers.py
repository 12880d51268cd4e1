"""Shared test values: the [planner] and [field] defaults of etc/defaults.toml."""

from __future__ import annotations

import tomllib
from dataclasses import replace

from csfd.config import build_section
from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point
from planners.base import Plan
from planners.params import PlannerConfig, PotentialFieldParams
from planners.potential_field.planner import planner_for
from planners.snapshot import PlanningSnapshot
from tests.conftest import ETC


def _defaults() -> tuple[PlannerConfig, FieldGeometry]:
    with (ETC / "defaults.toml").open("rb") as f:
        data = tomllib.load(f)
    planner = build_section(PlannerConfig, data["planner"], "defaults.toml")
    field = build_section(FieldGeometry, data["field"], "defaults.toml")
    return planner, field


PLANNER, FIELD_9X5 = _defaults()
# The paper's benchmark area.
FIELD = replace(FIELD_9X5, length_m=8.1)
PF = PLANNER.potential


def pf_plan(snapshot: PlanningSnapshot, target: Point, params: PotentialFieldParams = PF) -> Plan:
    """A potential-field plan with the cached planner of the snapshot's field."""
    return planner_for(snapshot.field, params).plan(snapshot, target)
