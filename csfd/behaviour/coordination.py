"""The goal of one cycle: the team coordination's role target, or a commanded destination."""

from __future__ import annotations

from collections.abc import Mapping

from csfd.coordination.assignment import CoordinationState, Decision, decide
from csfd.coordination.params import CoordinationConfig
from csfd.model.control import Goal
from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point, Pose2D
from csfd.model.reports import UtilityReport
from csfd.model.world import WorldModel

# `--goto`: arrived when this close to the commanded position.
GOTO_ARRIVED_M = 0.05


def step(
    world: WorldModel,
    reports: Mapping[str, UtilityReport],
    state: CoordinationState,
    config: CoordinationConfig,
    field: FieldGeometry,
    now_s: float,
) -> tuple[Goal, Decision, CoordinationState]:
    """The role's target from the team coordination; the decision carries the utility report
    to publish."""
    decision, state = decide(world, reports, state, config, field, now_s)
    return Goal(decision.target, decision.at_target, decision.role), decision, state


def goto(world: WorldModel, destination: Point) -> Goal:
    """A commanded destination instead of the role's position (csfd run --goto); the robot
    keeps its heading there."""
    pose = world.pose.pose
    target = Pose2D(destination.x_m, destination.y_m, pose.theta_rad)
    return Goal(target, pose.point.distance_to(destination) < GOTO_ARRIVED_M, None)
