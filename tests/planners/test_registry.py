"""The planner contract: planners made by name from `[planner]`, every one returning a `Plan`."""

from __future__ import annotations

import math
import sys
import tomllib
from dataclasses import fields, replace

import pytest

from csfd.config import build_section
from csfd.errors import ConfigError
from csfd.model.geometry import Point, Pose2D
from planners.base import Plan, Planner
from planners.errors import InvalidSnapshot, TargetOutsideField, UnknownPlanner
from planners.geometry import discs_array, points_array, polyline_clearance
from planners.params import PlannerConfig
from planners.potential_field.planner import PotentialFieldPlanner, PotentialFieldSearch
from planners.registry import PLANNER_NAMES, make_planner
from planners.snapshot import Obstacle, PlanningSnapshot
from planners.visibility import VisibilityGraphPlanner, VisibilitySearch
from tests import processes
from tests.conftest import ETC, REPO
from tests.planners.helpers import FIELD, PLANNER

ROBOT = Pose2D(-3.0, 0.3, 0.0)
TARGET = Point(3.0, -0.2)
PLAYERS = (Obstacle(0.0, 0.0, 0.25), Obstacle(1.5, 1.2, 0.25), Obstacle(-1.2, -1.0, 0.3))


def test_the_names_are_the_registry_s_and_the_config_s_choices() -> None:
    assert PLANNER_NAMES == ("potential_field", "visibility")
    algorithm = next(f for f in fields(PlannerConfig) if f.name == "algorithm")
    assert algorithm.metadata["choices"] == PLANNER_NAMES


@pytest.mark.parametrize(
    ("name", "kind", "record"),
    [
        ("potential_field", PotentialFieldPlanner, PotentialFieldSearch),
        ("visibility", VisibilityGraphPlanner, VisibilitySearch),
    ],
)
def test_each_planner_returns_a_collision_free_plan_from_the_robot_to_the_target(
    name: str, kind: type[object], record: type[object]
) -> None:
    planner: Planner = make_planner(FIELD, replace(PLANNER, algorithm=name))
    assert isinstance(planner, kind)
    planner.warm_up()
    snap = PlanningSnapshot(FIELD, ROBOT, PLAYERS)
    p = planner.plan(snap, TARGET)
    assert isinstance(p, Plan)
    assert isinstance(p.search, record)
    assert p.waypoints[0] == ROBOT.point
    assert p.waypoints[-1] == TARGET == p.target == p.requested_target
    assert p.reached_target
    assert not p.target_adjusted
    assert not p.start_in_collision
    pts = points_array(p.waypoints)
    seg = polyline_clearance(pts, discs_array(PLAYERS, FIELD.robot_radius_m), FIELD)
    assert p.min_clearance_m == pytest.approx(float(seg.min()))
    assert p.min_clearance_m > 0.0
    steps = float(sum(math.dist(a, b) for a, b in zip(pts, pts[1:], strict=False)))
    if name == "potential_field":
        assert p.length_m == pytest.approx(steps)
    else:
        # Exact arcs are a little longer than the chords that draw them.
        assert steps <= p.length_m <= steps * 1.001
    # The counters a report prints are plain scalars.
    assert all(isinstance(v, int | float | bool) for v in p.search.counters().values())


def test_the_configured_name_chooses_and_the_potential_field_keeps_its_tables() -> None:
    assert isinstance(
        make_planner(FIELD, replace(PLANNER, algorithm="visibility")), VisibilityGraphPlanner
    )
    first = make_planner(FIELD, PLANNER)
    assert PLANNER.algorithm == "potential_field"
    assert make_planner(FIELD, PLANNER) is first


def test_an_unknown_name_is_one_clear_error() -> None:
    with pytest.raises(
        UnknownPlanner,
        match=r"unknown planner 'astar': expected one of "
        r"'potential_field', 'visibility'",
    ):
        make_planner(FIELD, PLANNER, "astar")


def test_the_config_refuses_an_unknown_name_when_it_loads() -> None:
    with (ETC / "defaults.toml").open("rb") as f:
        section = tomllib.load(f)["planner"]
    with pytest.raises(ConfigError, match="'potential_field', 'visibility'.*'astar'"):
        build_section(PlannerConfig, {**section, "algorithm": "astar"}, "test.toml")


def test_loading_the_names_does_not_load_the_planners() -> None:
    # The config reads the names from the registry; numba and scipy stay unloaded until a
    # planner is made.
    code = (
        "import sys, planners.params, planners.registry; "
        "heavy = ('numba', 'scipy', 'planners.potential_field'); "
        "print(sorted(m for m in heavy if m in sys.modules))"
    )
    out = processes.run([sys.executable, "-c", code], timeout_s=120.0, cwd=REPO)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


@pytest.mark.parametrize("name", PLANNER_NAMES)
def test_a_planner_refuses_a_snapshot_of_another_field(name: str) -> None:
    planner = make_planner(FIELD, PLANNER, name)
    other = replace(FIELD, length_m=FIELD.length_m + 1.0)
    with pytest.raises(InvalidSnapshot, match="field"):
        planner.plan(PlanningSnapshot(other, ROBOT, ()), TARGET)


@pytest.mark.parametrize("name", PLANNER_NAMES)
@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_a_target_that_is_not_a_number_is_refused_alike(name: str, bad: float) -> None:
    planner = make_planner(FIELD, PLANNER, name)
    snap = PlanningSnapshot(FIELD, ROBOT, PLAYERS)
    for target in (Point(bad, 0.0), Point(0.0, bad)):
        with pytest.raises(TargetOutsideField):
            planner.plan(snap, target)
