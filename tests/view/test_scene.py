"""csfd.view.scene: records -> entities -> a foxglove.SceneUpdate read back on the wire."""

from __future__ import annotations

import math

import pytest

from csfd.config import load_config
from csfd.model.geometry import Point, Pose2D
from csfd.view import scene as sc
from csfd.view.foxglove_scene import to_scene_update
from tests.conftest import ETC
from tests.view import protowire as pw

FG = load_config(ETC, "alpha").field


def test_ellipse_axes_of_a_diagonal_and_a_rotated_covariance() -> None:
    assert sc.ellipse_axes((0.04, 0.0, 0.01)) == pytest.approx((0.2, 0.1, 0.0))
    # 0.2 m and 0.1 m sigmas, major axis at 45 degrees: xx = yy = (a2 + b2) / 2, xy = (a2 - b2) / 2
    a2, b2 = 0.04, 0.01
    major, minor, angle = sc.ellipse_axes(((a2 + b2) / 2, (a2 - b2) / 2, (a2 + b2) / 2))
    assert (major, minor, angle) == pytest.approx((0.2, 0.1, math.pi / 4))
    assert sc.ellipse_axes((0.0, 0.0, 0.0)) == (0.0, 0.0, 0.0)


def test_the_ellipse_points_lie_at_two_sigma_along_the_axes() -> None:
    points = sc.ellipse_points((1.0, -1.0), (0.04, 0.0, 0.01))
    xs = [x for x, _ in points]
    ys = [y for _, y in points]
    assert max(xs) == pytest.approx(1.0 + 2 * 0.2)
    assert min(ys) == pytest.approx(-1.0 - 2 * 0.1, abs=1e-3)


def test_the_field_has_its_lines_walls_and_the_opponent_goal_at_plus_x() -> None:
    entities = {e.id: e for e in sc.field_entities(FG, "yellow")}
    assert set(entities) == {"field/floor", "field/walls", "field/lines", "field/goal/own",
                             "field/goal/opponent"}  # fmt: skip
    (opponent,) = entities["field/goal/opponent"].boxes
    (own,) = entities["field/goal/own"].boxes
    assert opponent.centre[0] > FG.half_length_m
    assert opponent.colour == sc.GOAL_COLOURS["yellow"]
    assert own.centre[0] < -FG.half_length_m
    assert own.colour == sc.GOAL_COLOURS["blue"]
    walls = entities["field/walls"].lines[0].points
    assert max(abs(x) for x, _ in walls) == FG.half_length_m


def frame() -> sc.TeamFrame:
    alpha = sc.RobotRecord(
        "alpha", Pose2D(1.0, 0.5, 0.3), (0.01, 0.0, 0.01), role="active", skill="dribble",
        ball=Point(2.0, 0.0), target=Pose2D(3.0, 0.0, 0.0),
        opponents=(Point(2.5, 1.0), Point(3.5, -1.0)),
    )  # fmt: skip
    bravo = sc.RobotRecord("bravo", Pose2D(-1.0, 0.5, 0.0), (0.04, 0.0, 0.04))
    truth = sc.TruthRecord(
        12.0,
        (sc.TruthBody("alpha", "us", Pose2D(1.05, 0.5, 0.3), 0.25),
         sc.TruthBody("them-1", "them", Pose2D(2.5, 1.0, 3.1), 0.25)),
        Point(2.02, 0.01),
    )  # fmt: skip
    return sc.TeamFrame((alpha, bravo), Point(2.01, 0.0), 0.05, truth)


def test_a_scene_update_carries_every_entity_on_the_wire() -> None:
    """What a Foxglove client receives: every entity, in the field frame, the labels with the
    role and the skill (a robot without them shows '-')."""
    s = sc.scene(frame(), FG)
    got = pw.entities(to_scene_update(s, 12_000_000_000).encode())
    assert set(got) == {e.id for e in s.entities}
    assert {"robot/alpha", "robot/bravo", "ball/alpha", "ball/fused", "target/alpha",
            "opponents/alpha", "truth/robot/alpha", "truth/robot/them-1",
            "truth/ball"} <= set(got)  # fmt: skip
    assert not {"ball/bravo", "target/bravo"} & set(got)
    assert all(pw.text(e, pw.ENTITY_FRAME_ID) == "field" for e in got.values())
    assert pw.texts(got["robot/alpha"]) == ["alpha\nactive / dribble"]
    assert pw.texts(got["robot/bravo"]) == ["bravo\n- / -"]
    assert len(got["robot/alpha"][pw.ENTITY_CYLINDERS]) == 1  # the robot
    assert len(got["robot/alpha"][pw.ENTITY_ARROWS]) == 1  # its heading
    assert len(got["robot/alpha"][pw.ENTITY_LINES]) == 1  # its ellipse
    assert len(got["ball/fused"][pw.ENTITY_SPHERES]) == 1
    assert len(got["opponents/alpha"][pw.ENTITY_LINES]) == 2  # a ring per opponent it sees
    assert "opponents/bravo" not in got


def test_deletions_name_what_is_gone_but_never_the_field() -> None:
    before = [e.id for e in sc.scene(frame(), FG).entities]
    now = sc.scene(sc.TeamFrame(frame().robots[1:]), FG).entities
    gone = sc.gone(before, now)
    assert {"robot/alpha", "ball/fused", "truth/ball"} <= set(gone)
    assert not any(i.startswith("field/") for i in gone)
    update = to_scene_update(sc.Scene(now, gone), 0).encode()
    assert pw.deletions(update) == list(gone)


def test_the_scoreboard_says_the_phase_the_half_the_time_and_the_score() -> None:
    line = sc.match_line("kickoff_prepare", 2, 312.4, 1, 3)
    assert line == "kickoff prepare, half 2, 312 s: us 1 - 3 them"
    got = pw.entities(to_scene_update(sc.scene(sc.TeamFrame(match=line), FG), 0).encode())
    assert pw.texts(got["match/state"]) == [line]
    assert "match/state" not in {e.id for e in sc.scene(sc.TeamFrame(), FG).entities}
