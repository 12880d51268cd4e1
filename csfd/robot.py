"""One robot's control cycle, every 100 ms: read the devices, run the stages' steps, command
the base, report. The steps are pure and live in their stages (docs/architecture.md):

    devices:   odometry         laser scan           cameras          teamnet
                  |                 |                   |                |
    modeling:  pose.step      -> obstacles.step      ball.step (own cameras)
               (laser localization; goal cues)
                  \\________________|___________________|________________/
                                world.step -> WorldModel (ours fused with the team's)
                                    |
    behaviour: coordination.step (or goto) -> Goal -> play.step (positioning, or the skills
               picked per role; haveBall from the ball sensor) -> MotionRequest
                                    |
    motion:    drive.step (planner, follower, blind guard, kicker guard) -> MotionCommand
                                    |
    edge:      base.set_velocity, flippers, kick; observation and utilities -> teamnet; status

Every input carries its stamp and is used only while younger than its limit (each step
owns its limit); an input that is missing or stale is left out, never taken as current.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any, Protocol

from csfd.behaviour import coordination, play, positioning, unstick
from csfd.behaviour import referee as referee_rules
from csfd.behaviour.selection import SelectionState
from csfd.config import Config
from csfd.coordination import positions as role_positions
from csfd.coordination.assignment import CoordinationState, Decision
from csfd.loop import Cycle
from csfd.model.control import Goal, MotionCommand, MotionRequest
from csfd.model.geometry import Point, Pose2D
from csfd.model.localization import GoalCue, LocalizationEstimate, LocalizationStatus
from csfd.model.referee import GamePhase, HeardReferee
from csfd.model.reports import UtilityReport
from csfd.model.roles import Role
from csfd.model.sensing import BallSighting, LaserScan, OdometryReading
from csfd.model.skill import Choice, SkillName
from csfd.model.world import Observation, TeammateState, WorldModel
from csfd.modeling import ball, have_ball, obstacles, tracking, world
from csfd.modeling import pose as pose_stage
from csfd.modeling.fusion import Flight
from csfd.motion import drive
from csfd.vision.pipeline import VisionPercepts
from drivers.errors import DeviceUnavailable
from drivers.lms200.client import Lms200Client
from drivers.p2os.client import PioneerClient
from planners.registry import make_planner

_LOGGER = logging.getLogger(__name__)

STARTING, WAITING_FOR_ODOMETRY = "starting", "waiting for odometry"
LISTENING = "listening to the team"
# Notes of the motion stage that an operator follows as states (csfd.motion.drive).
_AT_TARGET, _BLIND, _NO_PLAN = "at target", "laser blind", "no plan"


# The stages of the cycle that `StageTimes` tells apart (`csfd bench match` reports them).
STAGES = ("drivers", "camera", "teamnet", "localization", "world_model", "coordination",
          "behaviour", "planner", "other")  # fmt: skip


class StageTimes:
    """Wall time (perf_counter) spent in each stage of the cycle, summed since the start: two
    clock reads per stage, cheap enough to stay on. `lap(stage)` charges the time since the
    previous lap (or `start()`) to `stage`."""

    def __init__(self) -> None:
        self.total_s = dict.fromkeys(STAGES, 0.0)
        self._last = 0.0

    def start(self) -> None:
        self._last = time.perf_counter()

    def lap(self, stage: str) -> None:
        now = time.perf_counter()
        self.total_s[stage] += now - self._last
        self._last = now


class PerceptSource(Protocol):
    """A camera as the control cycle reads it (a CameraTask, or a fast match's model)."""

    def fresh(self, now_s: float) -> VisionPercepts | None: ...


class BallSource(Protocol):
    """Our own cameras' current ball sightings (robot frame)."""

    def sightings(self, now_s: float) -> Sequence[BallSighting]: ...

    def goal_cues(self, now_s: float) -> Sequence[GoalCue]:
        """The goals the cameras see now: which one and its bearing (the localizer's cue
        for the field's half)."""
        ...


class CameraBall:
    """The ball sightings of the robot's cameras that are fresh and have a position."""

    def __init__(self, cameras: Sequence[PerceptSource]) -> None:
        self.cameras = cameras

    def sightings(self, now_s: float) -> Sequence[BallSighting]:
        seen = []
        for camera in self.cameras:
            percepts = camera.fresh(now_s)
            b = percepts.ball if percepts is not None else None
            if percepts is None or b is None or b.position is None:
                continue
            seen.append(BallSighting(b.position, b.distance_m or 0.0, percepts.stamp_s))
        return seen

    def goal_cues(self, now_s: float) -> Sequence[GoalCue]:
        cues = []
        for camera in self.cameras:
            percepts = camera.fresh(now_s)
            if percepts is None:
                continue
            for g in percepts.goals:
                if g.bearing_rad is not None:
                    cues.append(GoalCue(g.kind == "opponent_goal", g.bearing_rad, percepts.stamp_s))
        return cues


class TeamLink(Protocol):
    """What the control cycle needs of teamnet."""

    def teammates(self, now_s: float) -> Sequence[tuple[TeammateState, Observation]]:
        """Fresh teammates: their state and their observation (what each sensed itself,
        stamps on our clock)."""
        ...

    def utility_reports(self, now_s: float) -> Mapping[str, UtilityReport]: ...

    def flights(self, now_s: float) -> Mapping[str, Flight]:
        """Each fresh teammate's measured message latency (absent: not measured yet)."""
        ...

    def may_claim(self, now_s: float) -> bool:
        """Whether this robot has heard its team long enough to act on a role (a robot that
        has just (re)started must not play a role its teammates hold)."""
        ...

    def publish(self, observation: Observation, decision: Decision | None) -> None:
        """Send the observation, and the utility report when coordination ran."""
        ...

    def heard_referee(self, now_s: float) -> HeardReferee | None:
        """The referee's latest decision for our team (`csf/<team>/referee`) and its age;
        None: never heard one."""
        ...

    def present(self) -> frozenset[str]:
        """Teammates on the team link now (presence tokens)."""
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


@dataclass(frozen=True, slots=True)
class CycleRecord:
    """One cycle's inputs and outcome for the game log (csfd.gamelog): references to the
    cycle's own frozen values, nothing copied; `model` and what follows it are None while
    waiting for odometry."""

    cycle: int
    t_s: float
    lateness_s: float
    odometry: OdometryReading | None
    scan: LaserScan | None
    sightings: tuple[BallSighting, ...]
    model: WorldModel | None
    goal: Goal | None
    request: MotionRequest | None
    decision: Decision | None
    command: MotionCommand
    path: tuple[Point, ...]
    skill: str | None = None  # the behaviour stage's skill, when it chose one


# Takes each cycle's record at the end of the cycle (the game log's recorder: it must only
# queue it, the loop thread waits for it).
RecordSink = Callable[[CycleRecord], None]


@dataclass(frozen=True, slots=True)
class Memory:
    """Everything the steps carry from one cycle to the next."""

    pose: pose_stage.PoseMemory
    obstacles: obstacles.ObstacleMemory
    coordination: CoordinationState
    hold: positioning.Hold
    motion: drive.Motion
    ball: ball.BallTrack = ball.BallTrack()
    players: tracking.Tracks = tracking.Tracks()
    selection: SelectionState = SelectionState()


class Robot:
    """The control cycle of one robot, given its devices and (optionally) its team link."""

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
        self.referee_order = referee_rules.NO_REFEREE  # no referee heard: play
        self.pioneer = pioneer
        self.laser = laser
        self.camera = camera
        self.team = team
        self.goto = goto
        start, m = config.robot.sim_start, config.laser.mount
        self._mount = Pose2D(m.x_m, m.y_m, m.theta_rad)
        self._localization_setup = pose_stage.setup_from_config(
            config.localization, config.field, self._mount
        )
        self.localization: LocalizationEstimate | None = None
        self.memory = Memory(
            pose_stage.PoseMemory.starting_at(
                Pose2D(start.x_m, start.y_m, start.theta_rad), config.localization
            ),
            obstacles.ObstacleMemory(),
            CoordinationState.initial(config.robot.name, Role.GOALKEEPER in config.robot.roles),
            positioning.Hold(),
            drive.Motion(),
        )
        # One planner for the daemon's life; warmed up (tables, compiled search) before the
        # loop runs, so that no early cycle overruns.
        self.planner = make_planner(config.field, config.planner)
        self.planner.warm_up()
        pose_stage.warm_up()
        world.warm_up()
        role_positions.warm_up()
        self.last = CycleOutcome(None, None, None, 0, (), None, 0.0, 0.0, STARTING)
        self.counters = {"cycles": 0, "planner_failures": 0, "refused_commands": 0,
                         "stale_odometry": 0, "odometry_resets": 0, "kicks": 0}  # fmt: skip
        # The behaviour stage's last choice, the ball sensor, each skill's starts and seconds.
        self.choice: Choice | None = None
        self.have_ball = False
        self.skills = play.SkillTally()
        self.stages = StageTimes()
        self.record: RecordSink | None = None  # the game log's, when it records
        self.team_view = world.TeamView()  # the last cycle's ball estimates and player tracks

    # -- the cycle -------------------------------------------------------------------------

    async def step(self, cycle: Cycle) -> None:
        now, cfg, mem = cycle.start_s, self.config, self.memory
        self.counters["cycles"] += 1
        laps = self.stages
        laps.start()
        # Read the devices.
        odo, scan = self._odometry(), self._scan()
        laps.lap("drivers")
        mates = self.team.teammates(now) if self.team is not None else ()
        laps.lap("teamnet")
        sightings = self.camera.sightings(now) if self.camera is not None else ()
        laps.lap("camera")
        # Modeling.
        cues = self.camera.goal_cues(now) if self.camera is not None else ()
        estimate, pose_memory = pose_stage.step(
            odo, scan, cues, mem.pose, self._localization_setup, now,
            own_half=_placed_for_kickoff(self.team, now),
        )  # fmt: skip
        self._localization_events(estimate)
        pose = None if estimate is None else estimate.as_pose_estimate()
        if pose is None:
            self.counters["stale_odometry"] += odo is not None
            self._command(MotionCommand(0.0, 0.0, 0, WAITING_FOR_ODOMETRY))
            outcome = CycleOutcome(None, None, None, 0, (), None, 0.0, 0.0, WAITING_FOR_ODOMETRY)
            for level, message in operator_events(self.last, outcome):
                _LOGGER.log(level, message)
            self.last = outcome
            if self.record is not None:
                waiting = MotionCommand(0.0, 0.0, 0, WAITING_FOR_ODOMETRY)
                self.record(CycleRecord(cycle.index, now, cycle.lateness_s, odo, scan,
                                        tuple(sightings), None, None, None, None, waiting,
                                        ()))  # fmt: skip
            return
        seen, obstacle_memory = obstacles.step(
            scan, pose, self._mount, mem.obstacles, cfg.field, now
        )
        laps.lap("localization")
        teammates = [state for state, _ in mates]
        # Our own ball (the camera's filter), then the team's: our ball fused with what each
        # teammate sensed itself, and the players tracked over everybody's laser.
        motion_now = (self.last.v_m_s, self.last.omega_rad_s)  # the last command
        ball_track, own_ball = ball.step(mem.ball, sightings, pose, now, motion=motion_now)
        detections = [o for o in seen if scan is not None and o.stamp_s == scan.stamp_s]
        model, self.team_view = world.step(
            cfg.robot.name, pose, own_ball, teammates, seen, now,
            reports=[obs for _, obs in mates], detections=detections, tracks=mem.players,
            flights=self.team.flights(now) if self.team is not None else None,
        )  # fmt: skip
        held = self.have_ball = self._ball_sensed(now)
        if held:  # the camera cannot see it there: the sensor places it
            model = replace(model, ball=have_ball.held_ball(pose, cfg.field, now))
        laps.lap("world_model")
        # Behaviour.
        decision, coordination_state = None, mem.coordination
        if self.goto is None:
            reports = self.team.utility_reports(now) if self.team is not None else {}
            goal, decision, coordination_state = coordination.step(
                model, reports, mem.coordination, cfg.coordination, cfg.field, now
            )
        else:
            goal = coordination.goto(model, self.goto)
        laps.lap("coordination")
        sip = self.pioneer.latest  # its stall flags: Unstick's cue
        stall = unstick.reading(None if sip is None else sip.stalled,
                                math.nan if sip is None else sip.stamp_s, now,
                                self.last.v_m_s, self.last.omega_rad_s)  # fmt: skip
        request, choice, played = play.step(
            goal, model, held, cfg.behaviour, cfg.field, play.Play(mem.hold, mem.selection), now,
            stall,
        )  # fmt: skip
        hold, self.choice = played.hold, choice
        self.skills.count(None if choice is None else choice.skill.value, cfg.loop.period_s)
        # The referee's word: halt, go to the kick-off pose, keep out of the centre circle.
        heard = self.team.heard_referee(now) if self.team is not None else None
        present = sorted(self.team.present()) if self.team is not None else ()
        order = self.referee_order = referee_rules.step(heard, model, cfg.team.members, present)
        ruled = referee_rules.override(order, goal, mem.hold, model, cfg.field)
        if ruled is not None and (choice is None or choice.skill is not SkillName.UNSTICK):
            goal, request, hold = ruled
        laps.lap("behaviour")
        # Motion.
        if order.halts:  # at once: no planning, the last path dropped by the next plan
            command, motion = MotionCommand(0.0, 0.0, 0, order.note), mem.motion
        elif self.goto is None and self.team is not None and not self.team.may_claim(now):
            # Just (re)started: listen to the team for a report period before acting on a
            # role, standing still (the reports meanwhile claim none, csfd.team).
            goal = Goal(pose.pose, True, None)
            command, motion = MotionCommand(0.0, 0.0, 0, LISTENING), mem.motion
        else:
            command, motion = drive.step(
                request, model, obstacles.scan_age_s(scan, now), mem.motion, self.planner,
                cfg.field, cfg.planner.motion, have_ball=held,
            )  # fmt: skip
        laps.lap("planner")
        self.memory = Memory(pose_memory, obstacle_memory, coordination_state, hold, motion,
                             ball_track, self.team_view.tracks, played.selection)  # fmt: skip
        # The edge: actuation, teamnet, status.
        self._command(command)
        laps.lap("drivers")
        if self.team is not None:
            observation = world.own_observation(
                model.me, pose, ball_track, detections, now
            )  # only what we sensed ourselves: no echoes
            self.team.publish(observation, decision)
        laps.lap("teamnet")
        self.counters["planner_failures"] += command.plan_failed
        outcome = _outcome(model, goal, command)
        for level, message in operator_events(self.last, outcome):
            _LOGGER.log(level, message)
        self.last = outcome
        if self.record is not None:
            skill = None if self.choice is None else self.choice.skill.value
            self.record(CycleRecord(cycle.index, now, cycle.lateness_s, odo, scan,
                                    tuple(sightings), model, goal, request, decision, command,
                                    motion.previous_path, skill))  # fmt: skip
        laps.lap("other")

    def _localization_events(self, estimate: LocalizationEstimate | None) -> None:
        """Keep the newest estimate for the status; log the localizer losing and finding
        itself, once each."""
        before = self.localization
        if estimate is None:
            return
        self.localization = estimate
        lost = (LocalizationStatus.LOST, LocalizationStatus.RELOCALIZING)
        was_lost = before is not None and before.status in lost
        if estimate.status in lost and not was_lost:
            _LOGGER.warning("localization lost: the walls in view contradict the pose")
        elif was_lost and estimate.status not in lost:
            p = estimate.pose
            _LOGGER.info("localization found again at (%+.2f, %+.2f, %+.0f deg)%s", p.x_m,
                         p.y_m, math.degrees(p.theta_rad),
                         "" if estimate.half_certain else ", half not yet certain")  # fmt: skip

    def _odometry(self) -> OdometryReading | None:
        sip = self.pioneer.latest
        if sip is None:
            return None
        pose = Pose2D(sip.x_m, sip.y_m, sip.theta_rad)
        return OdometryReading(pose, sip.stamp_s, stalled=sip.stalled)

    def _scan(self) -> LaserScan | None:
        scan = self.laser.latest if self.laser is not None else None
        return None if scan is None else LaserScan(scan.range_m, scan.angle_rad, scan.stamp_s)

    def _ball_sensed(self, now_s: float) -> bool:
        sip, c = self.pioneer.latest, self.config.pioneer
        digin = None if sip is None else sip.digin
        stamp = math.nan if sip is None else sip.stamp_s
        return have_ball.sensed(
            digin, stamp, now_s, c.ball_sensor_bit, active_low=c.ball_sensor_active_low
        )

    def _command(self, command: MotionCommand) -> None:
        self.pioneer.set_flippers(closed=command.flippers_closed)  # never refused
        try:
            self.pioneer.set_velocity(command.v_m_s, command.omega_rad_s)
            if command.kick:
                self.pioneer.kick()
                self.counters["kicks"] += 1
        except DeviceUnavailable:
            # The base is away: the command is refused, not queued; the driver reconnects.
            self.counters["refused_commands"] += 1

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
            "ball_model": self.team_view.status(),
            "command": {"v_m_s": last.v_m_s, "omega_rad_s": last.omega_rad_s},
            **self.counters,
            "odometry_resets": self.memory.pose.odometry_resets,
            "localization": _localization_dict(self.localization, self.memory.pose),
            "stage_s": {k: round(v, 6) for k, v in self.stages.total_s.items()},
            "skill": _skill_dict(self.choice, self.have_ball, self.config.behaviour.mode),
            "skills": self.skills.as_dict(),
            "referee": {
                "phase": None if (o := self.referee_order).phase is None else o.phase.value,
                "order": o.order.value,
                "note": o.note,
            },
        }


def operator_events(before: CycleOutcome, after: CycleOutcome) -> list[tuple[int, str]]:
    """The changes between two cycles that an operator follows, as (log level, message):
    a new role, arriving at the target, losing and regaining odometry, the laser or a plan.
    Steady states give nothing, so each change is one line."""
    events: list[tuple[int, str]] = []
    if after.role != before.role and after.role is not None:
        events.append((logging.INFO, f"role {before.role or 'none'} -> {after.role}"))

    def began(prefix: str) -> bool:
        return after.note.startswith(prefix) and not before.note.startswith(prefix)

    def ended(prefix: str) -> bool:
        return before.note.startswith(prefix) and not after.note.startswith(prefix)

    if began(_AT_TARGET) and after.target is not None:
        t = after.target
        events.append((logging.INFO, f"arrived at target ({t.x_m:+.2f}, {t.y_m:+.2f})"))
    for prefix, level, lost, back in (
        (WAITING_FOR_ODOMETRY, logging.WARNING, "no odometry: holding still", "odometry back"),
        (_BLIND, logging.WARNING, "laser blind: forward speed limited",
         "laser back: full speed allowed"),
        (_NO_PLAN, logging.WARNING, f"no path: {after.note}", "planning again"),
        (LISTENING, logging.INFO, "listening to the team before taking a role",
         "heard the team: taking a role"),
    ):  # fmt: skip
        if began(prefix) and before.note == STARTING:
            events.append((logging.INFO, f"{lost} (starting)"))
        elif began(prefix):
            events.append((level, lost))
        elif ended(prefix):
            events.append((logging.INFO, back))
    return events


def _outcome(model: WorldModel, goal: Goal, command: MotionCommand) -> CycleOutcome:
    return CycleOutcome(
        model.pose.pose, None if goal.role is None else goal.role.value, goal.target,
        command.waypoints, tuple(o.position for o in model.opponents),
        None if model.ball is None else model.ball.position, command.v_m_s,
        command.omega_rad_s, command.note,
    )  # fmt: skip


# A referee decision older than this says nothing about where the robot stands now (the
# referee repeats its decision every 0.5 s: two periods).
PLACED_HINT_MAX_AGE_S = 1.0


def _placed_for_kickoff(team: TeamLink | None, now_s: float) -> bool:
    """Whether the referee's kick-off whistle says the robot stands in its own half (every
    robot is placed there for a kick-off): the localizer's cue for the field's half."""
    heard = team.heard_referee(now_s) if team is not None else None
    return (
        heard is not None
        and heard.age_s <= PLACED_HINT_MAX_AGE_S
        and heard.decision.phase is GamePhase.READY
    )


def _localization_dict(
    e: LocalizationEstimate | None, memory: pose_stage.PoseMemory
) -> dict[str, Any] | None:
    """The localizer's state and the pose's uncertainty (1-sigma), for `csfd status`."""
    if e is None:
        return None
    dropped = 0 if memory.localizer is None else memory.localizer.dropped_scans
    return {
        "state": e.status.value,
        "stamp_s": round(e.stamp_s, 4),
        "x_m": round(e.pose.x_m, 4),
        "y_m": round(e.pose.y_m, 4),
        "theta_rad": round(e.pose.theta_rad, 4),
        "sigma_xy_m": round(e.sigma_xy_m, 4),
        "sigma_theta_rad": round(e.sigma_theta_rad, 4),
        "covariance": [float(f"{c:.3g}") for c in e.covariance],
        "half_certain": e.half_certain,
        "matched_lines": e.matched_lines,
        "dropped_scans": dropped,
    }


def _skill_dict(choice: Choice | None, held: bool, mode: str) -> dict[str, Any]:
    """The skill running, its activation and executability (`csfd status`, `team watch`)."""
    out: dict[str, Any] = {"mode": mode, "have_ball": held, "name": None}
    if choice is not None:
        out |= {"name": choice.skill.value, "activation": round(choice.activation, 3),
                "executability": round(choice.executability, 3),
                "status": choice.output.status.value, "note": choice.output.note}  # fmt: skip
    return out


def _pose_dict(p: Pose2D) -> dict[str, float]:
    return {"x_m": round(p.x_m, 3), "y_m": round(p.y_m, 3), "theta_rad": round(p.theta_rad, 3)}


def _point_dict(p: Point) -> dict[str, float]:
    return {"x_m": round(p.x_m, 3), "y_m": round(p.y_m, 3)}
