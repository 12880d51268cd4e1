"""Utilities from the paper's criteria, with the weights from etc/ (paper 5.2)."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

from hypothesis import given
from hypothesis import strategies as st

from csfd.config import load_config
from csfd.coordination.params import CoordinationConfig
from csfd.coordination.utility import blocking_count, criteria, utility, with_hysteresis
from csfd.model.geometry import Point, Pose2D
from csfd.model.roles import FIELD_ROLES, Role
from tests.conftest import ETC

TARGET = Point(2.0, 0.0)
BALL = Point(3.0, 0.0)


def u(cfg: CoordinationConfig, me: Pose2D, objects: tuple[Point, ...] = ()) -> float:
    c = criteria(me, TARGET, BALL, objects, cfg.block_radius_m)
    return utility(c, Role.ACTIVE, cfg)


def test_closer_is_better(cfg: CoordinationConfig) -> None:
    assert u(cfg, Pose2D(1.0, 0.0, 0.0)) > u(cfg, Pose2D(-1.0, 0.0, 0.0))


def test_facing_the_target_is_better_than_turning_to_it(cfg: CoordinationConfig) -> None:
    assert u(cfg, Pose2D(0.0, 0.0, 0.0)) > u(cfg, Pose2D(0.0, 0.0, math.pi / 2))


def test_arriving_facing_the_ball_is_better(cfg: CoordinationConfig) -> None:
    # Same distance and same turn towards the target; from below, the robot arrives at an
    # angle to the ball and must turn there.
    straight = criteria(Pose2D(0.0, 0.0, 0.0), TARGET, BALL, (), cfg.block_radius_m)
    skew = criteria(Pose2D(2.0, -2.0, math.pi / 2), TARGET, BALL, (), cfg.block_radius_m)
    assert straight.turn_at_target_rad == 0.0
    assert math.isclose(skew.turn_at_target_rad, math.pi / 2)
    assert utility(straight, Role.STRATEGIC, cfg) > utility(skew, Role.STRATEGIC, cfg)


def test_objects_in_between_cost_blocking_seconds(cfg: CoordinationConfig) -> None:
    me = Pose2D(0.0, 0.0, 0.0)
    free = u(cfg, me)
    blocked = u(cfg, me, (Point(1.0, 0.2),))
    assert math.isclose(free - blocked, cfg.active.blocking * cfg.blocking_s)
    # Beside the robot or behind it, or far off the line, nothing is in between.
    assert blocking_count(me.point, TARGET, (Point(-0.5, 0.0), Point(1.0, 1.5)), 0.5) == 0


def test_weights_come_from_etc(tmp_path: Path) -> None:
    etc = tmp_path / "etc"
    shutil.copytree(ETC, etc)
    text = (etc / "defaults.toml").read_text()
    marker = "[coordination.active]          # utility weights of the active role\ndistance = 1.0"
    assert marker in text
    (etc / "defaults.toml").write_text(text.replace(marker, marker[:-3] + "3.0"))
    heavy = load_config(etc, "alpha").coordination
    shipped = load_config(ETC, "alpha").coordination
    assert heavy.active.distance == 3.0
    me = Pose2D(0.0, 0.0, 0.0)
    c = criteria(me, TARGET, BALL, (), heavy.block_radius_m)
    assert math.isclose(
        utility(c, Role.ACTIVE, heavy) - utility(c, Role.ACTIVE, shipped),
        -2.0 * c.distance_m / shipped.nominal_speed_m_s,
    )


def test_every_field_role_has_weights(cfg: CoordinationConfig) -> None:
    for role in FIELD_ROLES:
        assert cfg.weights(role).distance > 0.0


@given(st.floats(-100.0, 0.0))
def test_hysteresis_favours_the_current_role(cfg: CoordinationConfig, value: float) -> None:
    assert with_hysteresis(value, cfg) > value
