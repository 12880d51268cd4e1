"""csfd.view.state: teamnet's data and the truth lines -> the scene's records."""

from __future__ import annotations

import pytest

from csfd.model.geometry import Point, Pose2D
from csfd.model.reports import UtilityReport
from csfd.model.world import BallEstimate, Observation, ObstacleEstimate, PoseEstimate
from csfd.view.errors import ViewError
from csfd.view.state import fused_ball, position_covariance, robot_record, truth_record

COV = (0.04, 0.01, 0.0, 0.01, 0.02, 0.0, 0.0, 0.0, 0.01)


OBSTACLES = (
    ObstacleEstimate(Point(3.0, 0.0), 0.25, 0.1, 0.0, None),
    ObstacleEstimate(Point(-1.0, 0.0), 0.25, 0.1, 0.0, "bravo"),  # a teammate: not shown
)


def obs(cov: tuple[float, ...] = (), ball: BallEstimate | None = None) -> Observation:
    return Observation("alpha", PoseEstimate(Pose2D(1.0, 2.0, 0.5), 0.3, 0.1, 0.0, cov), ball,
                       OBSTACLES, 0.0)  # fmt: skip


def test_the_ellipse_is_the_observations_covariance_or_a_circle_of_its_sigma() -> None:
    assert position_covariance(obs(COV).pose) == (0.04, 0.01, 0.02)
    assert position_covariance(obs().pose) == pytest.approx((0.09, 0.0, 0.09))


def test_role_from_the_utilities_else_the_status_and_target_path_skill_from_the_status() -> None:
    status = {"control": {"role": "support", "skill": "dribble",
                          "target": {"x_m": 3.0, "y_m": 0.0, "theta_rad": 0.0},
                          "path": [{"x_m": 2.0, "y_m": 1.0}, [2.5, 0.5], "junk"]}}  # fmt: skip
    util = UtilityReport("alpha", {}, "active", None, 0.0)
    r = robot_record("alpha", obs(), util, status)
    assert (r.role, r.skill) == ("active", "dribble")
    assert r.target == Pose2D(3.0, 0.0, 0.0)
    assert r.path == (Point(2.0, 1.0), Point(2.5, 0.5))  # the junk entry is left out
    assert r.opponents == (Point(3.0, 0.0),)
    bare = robot_record("alpha", obs(), None, status)
    assert bare.role == "support"
    daemon_status = {"control": {"skill": {"name": "KeepGoal", "mode": "skills"}}}
    named = robot_record("alpha", obs(), None, daemon_status)
    assert named.skill == "KeepGoal"  # the daemon's status: {"name", "mode", ...}
    nothing = robot_record("alpha", obs(), None, None)
    assert (nothing.role, nothing.skill, nothing.target, nothing.path) == (None, None, None, ())


def test_the_fused_ball_weighs_by_inverse_variance() -> None:
    fused = fused_ball([(Point(0.0, 0.0), 0.1), (Point(1.0, 0.0), 0.2)])
    assert fused is not None
    at, sigma = fused
    assert at.x_m == pytest.approx(0.2)  # weights 100 and 25
    assert sigma == pytest.approx(1.0 / 125**0.5)
    assert fused_ball([]) is None


def test_a_truth_line_and_a_bad_one() -> None:
    t = truth_record({"t_s": 1.0, "robots": [["alpha", "us", 1.0, 2.0, 0.5, 0.25]],
                      "ball": [0.1, 0.2]})  # fmt: skip
    assert t.robots[0].pose == Pose2D(1.0, 2.0, 0.5)
    assert t.ball == Point(0.1, 0.2)
    with pytest.raises(ViewError, match="not a ground-truth line"):
        truth_record({"t_s": 1.0, "robots": [["alpha", "us", 1.0]]})
