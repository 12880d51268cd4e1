"""WorldModel values for the behaviour tests: a robot, a ball, other players, by hand."""

from __future__ import annotations

import math
from pathlib import Path

from csfd.behaviour.params import BehaviourConfig
from csfd.behaviour.skills import SkillContext
from csfd.config import load_config
from csfd.model.geometry import Point, Pose2D
from csfd.model.roles import Role
from csfd.model.world import (
    BallEstimate,
    ObstacleEstimate,
    PoseEstimate,
    TeammateState,
    WorldModel,
)
from tests.conftest import ETC

FIELD = load_config(ETC, "alpha").field
BEHAVIOUR_TOML = Path(ETC) / "behaviour.toml"
CONFIG: BehaviourConfig = load_config(ETC, "alpha").behaviour
CTX = SkillContext(FIELD, CONFIG.skills)
R, BR = FIELD.robot_radius_m, FIELD.ball_radius_m
NOW_S = 100.0


def world(
    pose: Pose2D,
    ball: Point | None = None,
    *,
    ball_v: tuple[float, float] = (0.0, 0.0),
    ball_age_s: float = 0.0,
    opponents: tuple[Point, ...] = (),
    mates: tuple[tuple[str, Pose2D, Role], ...] = (),
    sigma_theta_rad: float = 0.01,
) -> WorldModel:
    est = None
    if ball is not None:
        est = BallEstimate(ball, ball_v[0], ball_v[1], 0.02, NOW_S - ball_age_s)
    return WorldModel(
        "me",
        PoseEstimate(pose, 0.02, sigma_theta_rad, NOW_S),
        est,
        tuple(
            TeammateState(n, PoseEstimate(p, 0.02, 0.01, NOW_S), r.value, False, NOW_S)
            for n, p, r in mates
        ),
        tuple(ObstacleEstimate(o, R, 0.03, NOW_S) for o in opponents),
        NOW_S,
    )


def held(pose: Pose2D) -> Point:
    """The ball in the flippers of a robot at `pose`."""
    d = R + BR + 0.01
    return Point(pose.x_m + d * math.cos(pose.theta_rad), pose.y_m + d * math.sin(pose.theta_rad))
