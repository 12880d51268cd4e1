"""The goalkeeper with the ball it perceives itself, as in the daemons' matches: each control
period its cameras' percept model (csfd.sim.camera_model, the goalie's mounts from etc/) gives
the sightings, the daemon's ball filter (csfd.modeling.ball.step) the ball, and the keeper's
step and the motion stage (csfd.sim.skill_driver.Driver) drive it in the physics. The pose is
the ground truth's (localization is not what is tested). No teammate reports the ball.

On the line the keeper faces along it, so its front camera looks along the goal line; the
goalie's field camera looks at the field. With the front camera alone it learns of the shot
late or never and concedes it; with the goalie's cameras it stops it."""

from __future__ import annotations

import dataclasses
import math

import pytest

from csfd.behaviour import goalkeeper
from csfd.behaviour.goalkeeper import KeeperState
from csfd.behaviour.skills import SkillContext
from csfd.config import load_config
from csfd.model.geometry import Point, Pose2D
from csfd.model.sensing import BallSighting
from csfd.modeling import ball
from csfd.sim.camera_model import CameraModel
from csfd.sim.skill_driver import Driver, load_behaviour_config, world_model_for
from csfd.sim.world import World
from planners.registry import make_planner
from tests.conftest import ETC
from tests.sim.common import FIELD, MATCH, physics_world

GOALIE = load_config(ETC, "goalie")
BEHAVIOUR = load_behaviour_config(ETC)
CTX = SkillContext(FIELD, BEHAVIOUR.skills)
PERIOD_S = MATCH.control_period_s
HL = FIELD.half_length_m
# The ball lies still this long before it is shot (the keeper may look and place itself),
# and then has this long to go in.
HOLD_S = 1.5
FLIGHT_S = 4.0


def cameras(names: tuple[str, ...]) -> list[CameraModel]:
    area = GOALIE.vision.colours["orange"].min_area_px
    return [
        CameraModel(GOALIE.vision.cameras[n].mount, FIELD, ball_min_area_px=area, seed=i)
        for i, n in enumerate(names)
    ]


@dataclasses.dataclass(slots=True)
class Keeper:
    """Goalkeeper us-1 with its own cameras, its ball filter and its motion stage."""

    eyes: list[CameraModel]
    drive: Driver
    track: ball.BallTrack = dataclasses.field(default_factory=ball.BallTrack)
    state: KeeperState = KeeperState()
    frame: int = 0
    seen: int = 0  # cycles with a sighting

    def cycle(self, w: World) -> None:
        snap = w.snapshot()
        now = snap.time_s
        truth = world_model_for(snap, "us-1", FIELD)
        sightings = []
        for i, eye in enumerate(self.eyes):
            p = eye.percepts(snap, "us-1", camera=str(i), frame_index=self.frame, stamp_s=now)
            if p.ball is not None and p.ball.position is not None:
                sightings.append(BallSighting(p.ball.position, p.ball.distance_m or 0.0, now))
        self.frame += 1
        self.seen += bool(sightings)
        self.track, own = ball.step(self.track, sightings, truth.pose, now)
        wm = dataclasses.replace(truth, ball=own)
        out, self.state = goalkeeper.step(wm, CTX, BEHAVIOUR.keeper, self.state, now)
        cmd = self.drive.command(out.command, wm)
        w.set_command("us-1", cmd.v_m_s, cmd.omega_rad_s)


def conceded(start: Point, target_y: float, camera_names: tuple[str, ...]) -> tuple[bool, int]:
    """A ball lying at `start` for HOLD_S, then rolling at SHOT_M_S at our goal line's
    `target_y`: whether it went in, and in how many control periods the keeper saw it."""
    w = physics_world()
    line = goalkeeper.line_x_m(CTX, BEHAVIOUR.keeper)
    w.add_robot("us-1", Pose2D(line, 0.0, math.pi / 2), team="us")
    w.ball = start
    heading = start.bearing_to(Point(-HL, target_y))
    keeper = Keeper(cameras(camera_names), Driver(make_planner(FIELD, GOALIE.planner), FIELD,
                                                  GOALIE.planner.motion))  # fmt: skip
    substeps = round(PERIOD_S / MATCH.physics.substep_s)
    for k in range(round((HOLD_S + FLIGHT_S) / PERIOD_S)):
        if k == round(HOLD_S / PERIOD_S):
            assert w.physics is not None
            w.physics.ball.velocity = (SHOT_M_S * math.cos(heading), SHOT_M_S * math.sin(heading))
        keeper.cycle(w)
        for _ in range(substeps):
            w.step(MATCH.physics.substep_s)
            if w.ball.x_m < -HL and abs(w.ball.y_m) < FIELD.goal_width_m / 2.0:
                return True, keeper.seen
    return False, keeper.seen


# Shots on target from farther than 2 m, as fast as the opponents' in the fast matches
# (1-3 m/s), aimed past a keeper standing at the goal centre.
SHOT_M_S = 2.0
SHOTS = [
    (Point(-1.5, 1.0), 0.6),
    (Point(-1.5, -1.0), -0.6),
    (Point(-2.0, 0.0), 0.7),
]


def test_the_goalie_has_a_camera_besides_the_front_one() -> None:
    assert set(GOALIE.vision.cameras) == {"front", "field"}


@pytest.mark.parametrize(("start", "target_y"), SHOTS)
def test_the_keeper_facing_along_its_line_sees_the_shot_only_with_its_field_camera(
    start: Point, target_y: float
) -> None:
    # The front camera alone looks along the goal line: the keeper sees the ball late or
    # never, and the shot goes in ...
    goal, seen_front = conceded(start, target_y, ("front",))
    assert goal
    # ... the goalie's cameras see it coming, and the keeper stops it.
    goal, seen = conceded(start, target_y, tuple(GOALIE.vision.cameras))
    assert not goal
    assert seen > seen_front
