"""One robot's control cycle: the data flow of DESIGN.md section 2, every 100 ms.

    odometry -> own pose        laser scan -> obstacles      camera -> ball
          \\________________________|__________________________/
                             local world model  <- teammates' observations (teamnet)
                                    |
             team coordination: role, target pose, utility report (-> teamnet)
                                    |
               path planner (potential field, replanned every cycle)
                                    |
         path follower (speed by clearance) -> P2OS velocity command

Every input carries its stamp and is used only while younger than its limit; an input
that is missing or stale is left out, never taken as current. The robot's pose is dead
reckoning from the P2OS odometry anchored at the configured start pose (self-localization by
laser scan matching is not built yet), so its uncertainty grows with the distance driven.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from csfd.config import Config
from csfd.coordination.assignment import CoordinationState, Decision, UtilityReport, decide
from csfd.loop import Cycle
from csfd.model.geometry import Point, Pose2D, wrap_angle
from csfd.model.roles import Role
from csfd.model.world import (
    BallEstimate,
    Observation,
    ObstacleEstimate,
    PoseEstimate,
    TeammateState,
    WorldModel,
)
from csfd.perception.obstacles import ObstacleMemory, detect_obstacles
from csfd.vision.task import CameraTask
from drivers.errors import DeviceUnavailable
from drivers.lms200.client import Lms200Client
from drivers.p2os.client import Odometry, PioneerClient
from planners.errors import PlannerError
from planners.follow import follow_path
from planners.potential_field import planner_for
from planners.snapshot import Obstacle, PlanningSnapshot, snapshot_from_world
from planners.visibility import plan_visibility

_LOGGER = logging.getLogger(__name__)

# Inputs older than these are missing (DESIGN.md 2): a SIP comes every 100 ms, a scan every
# 27 ms, camera percepts at up to 30 Hz; allow a few lost ones before calling them stale.
ODOMETRY_MAX_AGE_S = 0.35
SCAN_MAX_AGE_S = 0.2
BALL_MAX_AGE_S = 0.5
# Dead-reckoning drift: sigma grows by this share of the distance driven (Pioneer wheels on
# carpet, a few per cent), from the start pose's sigma.
ODOMETRY_DRIFT_PER_M = 0.03
START_SIGMA_XY_M = 0.05
START_SIGMA_THETA_RAD = 0.05
# The ball's uncertainty: a few cm, growing with distance (vision.md's error budget: about
# 2 % of the distance), plus our own pose's.
BALL_SIGMA_M = 0.03
BALL_SIGMA_PER_M = 0.02
# An odometry jump this large between two SIPs is a reset (the base was reconnected or
# power-cycled): keep the last field pose and re-anchor there.
ODOMETRY_RESET_JUMP_M = 0.5
# A laser obstacle this close to a teammate's reported pose is that teammate.
TEAMMATE_MATCH_M = 0.5
# `--goto`: arrived when this close to the commanded position.
GOTO_ARRIVED_M = 0.05
# Once arrived, the robot holds its place until its target moves farther than this: turning
# to face the ball changes the angle to a target a few cm away, and with it the coordination's
# angle-dependent tolerance, which must not send it driving in circles.
HOLD_RADIUS_M = 0.3
# At the target: turn to face the ball at this gain (rad/s per rad), within the tolerance.
FACE_GAIN_PER_S = 2.0
FACE_TOLERANCE_RAD = 0.15


class BallSource(Protocol):
    """Where the ball is, as this robot's own camera sees it (field frame)."""

    def ball(self, pose: PoseEstimate, now_s: float) -> BallEstimate | None: ...


class CameraBall:
    """The ball from the robot's cameras: the freshest sighting with a field position.

    Percepts are in the robot frame of the moment the frame was taken; they are put into the
    field with the current pose (a frame is at most `stale_after_s` old, and the robot moves
    little meanwhile near the ball, where it matters).
    """

    def __init__(self, cameras: Sequence[CameraTask]) -> None:
        self.cameras = cameras

    def ball(self, pose: PoseEstimate, now_s: float) -> BallEstimate | None:
        best: tuple[float, Point, float] | None = None
        for camera in self.cameras:
            percepts = camera.fresh(now_s)
            if percepts is None or percepts.ball is None or percepts.ball.position is None:
                continue
            seen = percepts.ball
            assert seen.position is not None
            if best is None or percepts.stamp_s > best[0]:
                best = (percepts.stamp_s, seen.position, seen.distance_m or 0.0)
        if best is None:
            return None
        stamp, local, distance = best
        sigma = BALL_SIGMA_M + BALL_SIGMA_PER_M * distance + pose.sigma_xy_m
        return BallEstimate(pose.pose.to_field(local), 0.0, 0.0, sigma, stamp)


class TeamLink(Protocol):
    """What the control cycle needs of teamnet."""

    def teammates(self, now_s: float) -> Sequence[tuple[TeammateState, BallEstimate | None]]:
        """Fresh teammates: their state and the ball as they see it."""
        ...

    def utility_reports(self, now_s: float) -> Mapping[str, UtilityReport]: ...

    def publish(self, observation: Observation, decision: Decision | None) -> None:
        """Send the observation, and the utility report when coordination ran."""
        ...


@dataclass(frozen=True, slots=True)
class CycleOutcome:
    """What the last cycle did, for the status snapshot."""

    pose: Pose2D | None
    role: str | None
    target: Pose2D | None
    waypoints: int
    obstacles: tuple[Point, ...]
    ball: Point | None
    v_m_s: float
    omega_rad_s: float
    note: str


class DeadReckoning:
    """The field pose from odometry, anchored at a known start pose."""

    def __init__(self, start: Pose2D) -> None:
        self._anchor_field = start
        self._anchor_odo: Pose2D | None = None
        self._last_odo: Pose2D | None = None
        self._last_field = start
        self._driven_m = 0.0
        self.resets = 0

    def update(self, odo: Odometry) -> PoseEstimate:
        here = Pose2D(odo.x_m, odo.y_m, odo.theta_rad)
        if self._anchor_odo is None or (
            self._last_odo is not None
            and self._last_odo.point.distance_to(here.point) > ODOMETRY_RESET_JUMP_M
        ):
            if self._anchor_odo is not None:
                self.resets += 1
            self._anchor_field, self._anchor_odo = self._last_field, here
        if self._last_odo is not None:
            self._driven_m += self._last_odo.point.distance_to(here.point)
        self._last_odo = here
        # The motion since the anchor, in the anchor's odometry frame, applied to the field.
        rel = Pose2D(*_relative(self._anchor_odo, here))
        self._last_field = self._anchor_field.compose(rel)
        drift = ODOMETRY_DRIFT_PER_M * self._driven_m
        return PoseEstimate(
            self._last_field, START_SIGMA_XY_M + drift, START_SIGMA_THETA_RAD + drift, odo.stamp_s
        )


def _relative(a: Pose2D, b: Pose2D) -> tuple[float, float, float]:
    local = a.to_local(b.point)
    return local.x_m, local.y_m, wrap_angle(b.theta_rad - a.theta_rad)


class Robot:
    """The per-cycle steps of one robot, given its devices and (optionally) its team link."""

    def __init__(
        self,
        config: Config,
        pioneer: PioneerClient,
        laser: Lms200Client | None,
        *,
        camera: BallSource | None = None,
        team: TeamLink | None = None,
        goto: Point | None = None,
    ) -> None:
        self.config = config
        self.pioneer = pioneer
        self.laser = laser
        self.camera = camera
        self.team = team
        self.goto = goto
        start = config.robot.sim_start
        self.odometry = DeadReckoning(Pose2D(start.x_m, start.y_m, start.theta_rad))
        goalkeeper = Role.GOALKEEPER in config.robot.roles
        self.coordination = CoordinationState.initial(config.robot.name, goalkeeper)
        m = config.laser.mount
        self._mount = Pose2D(m.x_m, m.y_m, m.theta_rad)
        self._previous_path: tuple[Point, ...] = ()
        self._obstacles = ObstacleMemory()
        # Where the robot arrived; it stays there, facing the ball, until the target moves on.
        self._holding: Point | None = None
        self.last = CycleOutcome(None, None, None, 0, (), None, 0.0, 0.0, "starting")
        self.counters = {"cycles": 0, "planner_failures": 0, "refused_commands": 0,
                         "stale_odometry": 0, "odometry_resets": 0}  # fmt: skip
        self._warm_up_planner()

    def _warm_up_planner(self) -> None:
        """Build the per-object tables and load the compiled search before the loop runs
        (the first plan of a process takes a few hundred ms), so no early cycle overruns."""
        cfg = self.config
        if cfg.planner.algorithm != "potential_field":
            return
        pf = planner_for(cfg.field, cfg.planner.potential)
        pf.prepare(2 * cfg.field.robot_radius_m)
        here = Pose2D(-1.0, 0.0, 0.0)
        mate = Obstacle(0.0, 0.1, cfg.field.robot_radius_m)
        pf.plan(PlanningSnapshot(cfg.field, here, (mate,)), Point(1.0, 0.0))

    def status(self) -> dict[str, Any]:
        last = self.last
        return {
            "note": last.note,
            "pose": None if last.pose is None else _pose_dict(last.pose),
            "role": last.role,
            "target": None if last.target is None else _pose_dict(last.target),
            "waypoints": last.waypoints,
            "obstacles": [_point_dict(p) for p in last.obstacles],
            "ball": None if last.ball is None else _point_dict(last.ball),
            "command": {"v_m_s": last.v_m_s, "omega_rad_s": last.omega_rad_s},
            **self.counters,
            "odometry_resets": self.odometry.resets,
        }

    # -- the cycle -------------------------------------------------------------------------

    async def step(self, cycle: Cycle) -> None:
        now = cycle.start_s
        self.counters["cycles"] += 1
        odo = self.pioneer.latest
        if odo is None or now - odo.stamp_s > ODOMETRY_MAX_AGE_S:
            self.counters["stale_odometry"] += odo is not None
            self.last = CycleOutcome(None, None, None, 0, (), None, 0.0, 0.0,
                                     "waiting for odometry")  # fmt: skip
            return
        pose = self.odometry.update(odo)
        world = self._world_model(pose, now)
        decision: Decision | None = None
        if self.goto is None:
            reports = self.team.utility_reports(now) if self.team is not None else {}
            decision, self.coordination = decide(
                world, reports, self.coordination, self.config.coordination, self.config.field,
                now,
            )  # fmt: skip
            target, at_target, role = decision.target, decision.at_target, decision.role.value
        else:
            # A commanded destination instead of the role's position (csfd run --goto).
            target = Pose2D(self.goto.x_m, self.goto.y_m, pose.pose.theta_rad)
            at_target, role = pose.pose.point.distance_to(self.goto) < GOTO_ARRIVED_M, None
        v, w, waypoints, note = self._drive(world, target, at_target)
        self.last = CycleOutcome(
            pose.pose, role, target, waypoints, tuple(o.position for o in world.opponents),
            None if world.ball is None else world.ball.position, v, w, note,
        )  # fmt: skip
        if self.team is not None:
            obstacles = world.opponents
            self.team.publish(Observation(world.me, pose, world.ball, obstacles, now), decision)

    def _world_model(self, pose: PoseEstimate, now: float) -> WorldModel:
        teammates: list[TeammateState] = []
        their_balls: list[BallEstimate] = []
        if self.team is not None:
            for state, ball in self.team.teammates(now):
                teammates.append(state)
                if ball is not None and now - ball.stamp_s <= BALL_MAX_AGE_S:
                    their_balls.append(ball)
        ball = self.camera.ball(pose, now) if self.camera is not None else None
        if ball is not None and now - ball.stamp_s > BALL_MAX_AGE_S:
            ball = None
        if ball is None and their_balls:
            # Not seen ourselves: the most certain of the teammates' sightings.
            ball = min(their_balls, key=lambda b: b.sigma_m)
        return WorldModel(
            self.config.robot.name, pose, ball, tuple(teammates),
            self._laser_obstacles(pose, teammates, now), now,
        )  # fmt: skip

    def _laser_obstacles(
        self, pose: PoseEstimate, teammates: Sequence[TeammateState], now: float
    ) -> tuple[ObstacleEstimate, ...]:
        scan = self.laser.latest if self.laser is not None else None
        if scan is None or now - scan.stamp_s > SCAN_MAX_AGE_S:
            return ()
        found = detect_obstacles(
            pose.pose, self._mount, scan.range_m, scan.angle_rad, self.config.field, scan.stamp_s
        )
        found = self._obstacles.update(pose.pose.compose(self._mount), found, now)
        named = []
        for o in found:
            mate = min(teammates, key=lambda t: t.pose.pose.point.distance_to(o.position),
                       default=None)  # fmt: skip
            if mate is not None and mate.pose.pose.point.distance_to(o.position) < TEAMMATE_MATCH_M:
                o = ObstacleEstimate(o.position, o.radius_m, o.sigma_m, o.stamp_s, mate.name)
            named.append(o)
        return tuple(named)

    def _drive(
        self, world: WorldModel, target: Pose2D, at_target: bool
    ) -> tuple[float, float, int, str]:
        cfg = self.config
        pose = world.pose.pose
        note = "driving"
        if at_target:
            self._holding = target.point
        elif self._holding is not None and self._holding.distance_to(target.point) > HOLD_RADIUS_M:
            self._holding = None
        if self._holding is not None:
            # Arrived: face the ball (the target's heading), turning on the spot.
            err = wrap_angle(target.theta_rad - pose.theta_rad)
            v, w, n = 0.0, (0.0 if abs(err) < FACE_TOLERANCE_RAD else FACE_GAIN_PER_S * err), 0
            note = "at target"
        else:
            snapshot = snapshot_from_world(world, cfg.field, previous_path=self._previous_path)
            try:
                if cfg.planner.algorithm == "potential_field":
                    path = (
                        planner_for(cfg.field, cfg.planner.potential)
                        .plan(snapshot, target.point)
                        .waypoints
                    )
                else:
                    path = plan_visibility(snapshot, target.point, cfg.planner.visibility).waypoints
            except PlannerError as e:
                self.counters["planner_failures"] += 1
                self._previous_path = ()
                self._command(0.0, 0.0)
                return 0.0, 0.0, 0, f"no plan: {type(e).__name__}: {e}"
            self._previous_path = tuple(path)
            obstacles = snapshot.obstacles
            cmd = follow_path(pose, path, obstacles, cfg.field, cfg.planner.motion)
            v, w, n = cmd.v_m_s, cmd.omega_rad_s, len(path)
        self._command(v, w)
        return v, w, n, note

    def _command(self, v: float, w: float) -> None:
        try:
            self.pioneer.set_velocity(v, w)
        except DeviceUnavailable:
            # The base is away: the command is refused, not queued; the driver reconnects.
            self.counters["refused_commands"] += 1


def _pose_dict(p: Pose2D) -> dict[str, float]:
    return {"x_m": round(p.x_m, 3), "y_m": round(p.y_m, 3), "theta_rad": round(p.theta_rad, 3)}


def _point_dict(p: Point) -> dict[str, float]:
    return {"x_m": round(p.x_m, 3), "y_m": round(p.y_m, 3)}
