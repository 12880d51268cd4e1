"""The ball as each robot knows it, against the truth: its own filter and the team's fusion.

A simulated field (the match physics of etc/match.toml, the field of [field]) with our 4
robots and `--opponents` others, in virtual time. A hand kicks the ball (1-3 m/s, any
direction) whenever it has come to rest or every `KICK_EVERY_S`; it rolls, bounces off the
walls and the robots. Our robots move after it, each to its own spot between its anchor
and the ball, turning to face it; the opponents wander. Each robot's cameras are the
synthetic camera model (csfd.sim.camera_model: field of view, occlusion, noise growing with
distance) at the configured rate; each control cycle takes the newest percept of each
camera, as the daemon's CameraBall does. A robot's pose is the daemon's localizer's
(`--pose localizer`, the default): its odometry counts the body's motion with the slip of
`csfd bench localization` (3 % scale, 2 % turn scale, 0.01 rad/m heading drift), its LMS200
scans the world every cycle, and the control cycle's pose step (csfd.modeling.pose) makes
the estimate and its covariance; no goal cues (continuity keeps the half). With
`--pose modelled` it is the truth plus a localization-like error instead (a slowly varying
offset, 1-sigma `--pose-sigma-cm` and 1 degree, reported as its covariance).
Observations and utilities travel as a daemon's do: each robot's `TeamNode` on one
in-memory network (teamnet.membus, a latency drawn uniformly from `--latency-ms`,
`--loss` of them lost, in the bench's virtual time), and the fusion moves each
teammate's ball back by that node's round-trip estimate of its latency (the stated
latency until it has one), as the daemon's team link passes it (csfd.team).

Figures, pooled over the robots and the cycles (after `WARM_UP_S`):

- `own`: the robot's own filter (csfd.modeling.ball). `rms_m` over the cycles where it has
  an estimate and the ball is within 3 m of the robot; `velocity_rms_m_s` over those where
  the ball also rolls (truth faster than 0.2 m/s).
- `fused`: the team's ball (csfd.modeling.fusion) the robot acts on; the same figures.
- `known_share` (both): the share of robot-cycles, among those where at least one teammate
  of the robot sees the ball, where the robot's estimate is within 0.5 m of the truth.
- `all_know_share`: the share of cycles, among those where at least one robot sees the
  ball, where every robot's fused estimate is within 0.5 m of it.
- `latest_sighting`: the former ball (the robot's newest sighting, no velocity) as the
  baseline, and `seen_share`, the share of robot-cycles in which the robot itself sees it.
- `pose`: the poses the robots used against the truth (`rms_xy_m`, `max_xy_m`,
  `over_0_3_share`), and which (`source`).
- `latency_estimate_ms`: the nodes' one-way estimates of their teammates at the end
  (`min`, `median`, `max`; what the fusion used) and `fused_with_estimate_share`, the share
  of teammates' balls fused with an estimate rather than the stated latency.
"""

from __future__ import annotations

import argparse
import asyncio
import collections
import dataclasses
import json
import math
import statistics
from contextlib import AsyncExitStack
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from csfd.cliargs import add_config_dir, positive_int
from csfd.clock import VirtualClock
from csfd.config import Config, load_team
from csfd.model.geometry import Point, Pose2D, wrap_angle
from csfd.model.reports import UtilityReport
from csfd.model.sensing import BallSighting, LaserScan, OdometryReading
from csfd.model.world import BallEstimate, Observation, PoseEstimate
from csfd.modeling import ball as ball_filter
from csfd.modeling import fusion
from csfd.modeling import pose as pose_step
from csfd.modeling.localization.filter import relative
from csfd.modeling.localization.timing import ScanTiming
from csfd.sim.camera_model import CameraModel
from csfd.sim.lms200 import WorldLaserView, mount_pose
from csfd.sim.match_config import load_match_config
from csfd.sim.world import World
from teamnet.membus import LinkModel, MemoryNetwork
from teamnet.node import TeamNode

WARM_UP_S = 2.0
PLOT_WINDOW_S = 30.0
KICK_EVERY_S = 5.0
KICK_SPEED_M_S = (1.0, 3.0)
NEAR_M = 3.0  # the own filter's RMS target holds within this of the robot
KNOWN_M = 0.5  # a ball estimate this close to the truth counts as known
ROLLING_M_S = 0.2
# "Rolling" for the velocity figure: rolled freely (no touch, no bounce) for this many cycles.
ROLLING_CYCLES = 5
POSE_ERROR_TAU_S = 1.0  # the localization error's correlation time
LATEST_SIGHTING_MAX_AGE_S = 0.5  # the baseline's limit (the former csfd.modeling.ball's)
# Our robots' anchors (field frame, our goal at -x): keeper, two defenders, attacker.
ANCHORS = (Point(-3.8, 0.0), Point(-2.0, 1.2), Point(-2.0, -1.2), Point(0.5, 0.0))
PULL = (0.2, 0.5, 0.5, 0.8)  # how far each goes from its anchor towards the ball


@dataclass(frozen=True, slots=True)
class BenchConfig:
    duration_s: float = 120.0
    seed: int = 1
    opponents: int = 2
    pose_sigma_xy_m: float = 0.02
    pose_sigma_theta_rad: float = math.radians(1.0)
    latency_s: tuple[float, float] = (0.005, 0.055)
    loss: float = 0.05
    # "localizer": the daemon's pose step on odometry with slip and the world's scans;
    # "modelled": the truth plus `_PoseError`.
    pose: str = "localizer"


@dataclass(slots=True)
class _Sums:
    sq: list[float] = field(default_factory=list)  # seen by the robot, within NEAR_M
    vsq: list[float] = field(default_factory=list)  # ... and rolling freely
    unseen_sq: list[float] = field(default_factory=list)  # not seen by the robot, estimated
    known: int = 0
    asked: int = 0

    def add(self, est: BallEstimate | None, ball: Point, v: Point, seen: bool, near: bool,
            rolling: bool) -> None:  # fmt: skip
        if est is None:
            return
        e2 = est.position.distance_to(ball) ** 2
        if not seen:
            self.unseen_sq.append(e2)
        elif near:
            self.sq.append(e2)
            if rolling:
                self.vsq.append((est.vx_m_s - v.x_m) ** 2 + (est.vy_m_s - v.y_m) ** 2)

    def figures(self) -> dict[str, float | int | None]:
        return {
            "rms_m": _rms(self.sq),
            "velocity_rms_m_s": _rms(self.vsq),
            "known_share": None if self.asked == 0 else round(self.known / self.asked, 4),
            "unseen_rms_m": _rms(self.unseen_sq),
            "samples": len(self.sq),
            "rolling_samples": len(self.vsq),
        }


def rolling_freely(v_then: Point, v_now: Point, dt_s: float, decel_m_s2: float) -> bool:
    """Whether the ball rolled freely from `v_then` to `v_now` over `dt_s` (no touch, no
    bounce): its speed fell by the rolling deceleration and its direction held."""
    s0, s1 = math.hypot(v_then.x_m, v_then.y_m), math.hypot(v_now.x_m, v_now.y_m)
    if s0 <= ROLLING_M_S or s1 <= ROLLING_M_S:
        return False
    cos = (v_then.x_m * v_now.x_m + v_then.y_m * v_now.y_m) / (s0 * s1)
    return abs(s1 - (s0 - decel_m_s2 * dt_s)) < 0.05 and cos > 0.999


def _spread(values: list[float]) -> dict[str, float] | None:
    if not values:
        return None
    mid = statistics.median(values)
    return {"min": round(min(values), 1), "median": round(mid, 1), "max": round(max(values), 1)}


def _rms(sq: list[float]) -> float | None:
    return None if not sq else round(math.sqrt(sum(sq) / len(sq)), 4)


def _drive(
    world: World, name: str, target: Point, face: Point, v_max: float
) -> tuple[float, float]:
    """A simple controller: turn towards the target and go; once there, face the ball."""
    pose = world.robot(name).pose
    dx, dy = target.x_m - pose.x_m, target.y_m - pose.y_m
    dist = math.hypot(dx, dy)
    if dist > 0.2:
        err = wrap_angle(math.atan2(dy, dx) - pose.theta_rad)
        v = min(v_max, 1.2 * dist) * max(0.0, math.cos(err))
    else:
        err = wrap_angle(math.atan2(face.y_m - pose.y_m, face.x_m - pose.x_m) - pose.theta_rad)
        v = 0.0
    omega = max(-3.0, min(3.0, 3.0 * err))
    world.set_command(name, v, omega)
    return v, omega


class _PoseError:
    """A localization-like error: an offset that drifts slowly (AR(1) per axis)."""

    def __init__(self, rng: np.random.Generator, sigma_xy: float, sigma_theta: float) -> None:
        self.rng, self.sigma = rng, np.array([sigma_xy, sigma_xy, sigma_theta])
        self.e = rng.normal(0.0, 1.0, 3) * self.sigma

    def step(self, dt: float) -> None:
        a = math.exp(-dt / POSE_ERROR_TAU_S)
        self.e = a * self.e + math.sqrt(1 - a * a) * self.rng.normal(0.0, 1.0, 3) * self.sigma

    def estimate(self, truth: Pose2D, t: float) -> PoseEstimate:
        p = Pose2D(truth.x_m + self.e[0], truth.y_m + self.e[1], truth.theta_rad + self.e[2])
        return PoseEstimate(p, float(self.sigma[0]), float(self.sigma[2]), t)


# The localized robots' odometry error (the values of `csfd bench localization`).
ODOMETRY_SCALE_ERROR = 0.03
ODOMETRY_TURN_SCALE_ERROR = 0.02
HEADING_DRIFT_RAD_PER_M = 0.01
BEAMS_RAD = np.radians(np.arange(-90.0, 90.25, 0.5))  # the LMS200's 180 deg at 0.5 deg


class _Localized:
    """A robot's pose from the daemon's pose step: odometry counting the body's motion with
    slip, and the world's LMS200 scan each cycle (taken at once: the scan is cast at one
    instant, so the filter's sweep model is off)."""

    def __init__(self, world: World, name: str, config: Config, seed: int) -> None:
        mount = mount_pose(config.laser)
        self.view = WorldLaserView(world, name, mount, config.laser.sim.max_range_m)
        self.noise_m = config.laser.sim.range_noise_m
        self.rng = np.random.default_rng(seed)
        setup = pose_step.setup_from_config(config.localization, config.field, mount)
        self.setup = dataclasses.replace(setup, timing=ScanTiming(0.0))
        self.last_truth = world.robot(name).pose
        self.memory = pose_step.PoseMemory.starting_at(self.last_truth, config.localization)
        self.odo = Pose2D(0.0, 0.0, 0.0)

    def estimate(self, truth: Pose2D, t: float) -> PoseEstimate:
        inc = relative(self.last_truth, truth)
        moved = math.hypot(inc.x_m, inc.y_m)
        counted = Pose2D(
            inc.x_m * (1.0 + ODOMETRY_SCALE_ERROR),
            inc.y_m * (1.0 + ODOMETRY_SCALE_ERROR),
            inc.theta_rad * (1.0 + ODOMETRY_TURN_SCALE_ERROR) + HEADING_DRIFT_RAD_PER_M * moved,
        )
        self.odo, self.last_truth = self.odo.compose(counted), truth
        ranges = self.view.ranges_m(BEAMS_RAD)
        ranges = ranges + self.rng.normal(0.0, self.noise_m, ranges.shape)
        scan = LaserScan(ranges, BEAMS_RAD, t)
        est, self.memory = pose_step.step(
            OdometryReading(self.odo, t), scan, (), self.memory, self.setup, t
        )
        assert est is not None  # the reading is always current
        return est.as_pose_estimate()


Trace = list[tuple[float, float, float, float, float, float, float]]


def measure(
    configs: dict[str, Config], bc: BenchConfig, config_dir: Path, trace: Trace | None = None
) -> dict[str, object]:
    """Run the scenario and return the figures (module docstring). `trace` receives the
    truth and the first robot's own and fused ball per cycle (for the plot)."""
    return asyncio.run(_with_nodes(configs, bc, config_dir, trace))


async def _with_nodes(
    configs: dict[str, Config], bc: BenchConfig, config_dir: Path, trace: Trace | None
) -> dict[str, object]:
    """The robots' team nodes on one in-memory network in virtual time, around the run."""
    names = sorted(configs)[:4]
    lo, hi = bc.latency_s
    clock = VirtualClock(0.0)
    net = MemoryNetwork(clock, bc.seed, LinkModel((lo + hi) / 2, (hi - lo) / 2, bc.loss))
    async with AsyncExitStack() as stack:
        nodes = {}
        for name in names:
            cfg = configs[name]
            bus = net.bus(cfg.teamnet.max_message_bytes, name=name)
            node = TeamNode.on_bus(bus, cfg.teamnet, team=cfg.team.name, robot=name,
                                   roster=names, clock=clock)  # fmt: skip
            nodes[name] = await stack.enter_async_context(node)
        return _run_scenario(configs, bc, config_dir, trace, clock, nodes)


def _run_scenario(
    configs: dict[str, Config],
    bc: BenchConfig,
    config_dir: Path,
    trace: Trace | None,
    clock: VirtualClock,
    nodes: dict[str, TeamNode],
) -> dict[str, object]:
    names = list(nodes)
    first = configs[names[0]]
    fld, vision, period = first.field, first.vision, first.loop.period_s
    rng = np.random.default_rng(bc.seed)
    physics = load_match_config(config_dir).physics
    world = World(fld, physics)
    v_max = 1.5
    for k, name in enumerate(names):
        a = ANCHORS[k % len(ANCHORS)]
        world.add_robot(name, Pose2D(a.x_m, a.y_m, 0.0), team="us")
    opp = [f"opp{i}" for i in range(bc.opponents)]
    for i, name in enumerate(opp):
        world.add_robot(name, Pose2D(1.5 + 0.5 * i, (-1) ** i * 1.0, math.pi), team="them")
    world.ball = Point(0.0, 0.0)
    ball_min_area = vision.colours["orange"].min_area_px
    cameras = {
        name: [
            (
                cam,
                CameraModel(
                    cfg.mount, fld, ball_min_area_px=ball_min_area, seed=bc.seed * 100 + 10 * k + j
                ),
            )  # fmt: skip
            for j, (cam, cfg) in enumerate(configs[name].vision.cameras.items())
        ]
        for k, name in enumerate(names)
    }
    errors: dict[str, _PoseError | _Localized] = {
        # Each its own random numbers: the scenario (kicks, wanderers, losses) is the same
        # whichever the pose source.
        name: _Localized(world, name, configs[name], bc.seed * 100 + k) if bc.pose == "localizer"
        else _PoseError(np.random.default_rng(bc.seed * 100 + k), bc.pose_sigma_xy_m,
                        bc.pose_sigma_theta_rad)
        for k, name in enumerate(names)
    }  # fmt: skip
    pose_sq: list[float] = []
    tracks = {name: ball_filter.BallTrack() for name in names}
    latest_percept: dict[tuple[str, str], BallSighting] = {}
    with_estimate = without_estimate = 0
    wander = {name: Point(0.0, 0.0) for name in opp}
    commands = dict.fromkeys(names, (0.0, 0.0))
    history: collections.deque[Point] = collections.deque(maxlen=ROLLING_CYCLES + 1)
    decel = physics.ball.rolling_decel_m_s2
    own, fused, baseline = _Sums(), _Sums(), _Sums()
    seen_cycles = robot_cycles = all_know = team_asked = 0
    frame_s = 1.0 / vision.rate_hz
    t, next_frame, next_cycle, last_kick, frame = 0.0, 0.0, period, 0.0, 0
    while t < bc.duration_s:
        step_to = min(next_frame, next_cycle)
        world.step(step_to - t)
        t = step_to
        clock.advance(max(0.0, t - clock.now_s()))
        snap = world.snapshot()
        if t >= next_frame - 1e-9:  # the cameras' frames
            for name in names:
                for cam, model in cameras[name]:
                    pc = model.percepts(snap, name, camera=cam, frame_index=frame, stamp_s=t)
                    b = pc.ball
                    if b is not None and b.position is not None:
                        latest_percept[(name, cam)] = BallSighting(
                            b.position, b.distance_m or 0.0, t
                        )
            frame += 1
            next_frame += frame_s
        if t < next_cycle - 1e-9:
            continue
        next_cycle += period
        # The hand: a kick when the ball rests or it is time.
        speed = math.hypot(snap.ball_velocity.x_m, snap.ball_velocity.y_m)
        if (speed < 0.05 and t - last_kick > 1.0) or t - last_kick > KICK_EVERY_S:
            aim = rng.uniform(-math.pi, math.pi)
            kick = rng.uniform(*KICK_SPEED_M_S)
            assert world.physics is not None
            world.physics.ball.velocity = (kick * math.cos(aim), kick * math.sin(aim))
            last_kick = t
        truth_ball, truth_v = snap.ball, snap.ball_velocity
        history.append(truth_v)
        rolling = len(history) > ROLLING_CYCLES and rolling_freely(
            history[0], truth_v, ROLLING_CYCLES * period, decel
        )
        # Each robot's cycle.
        sees = {}
        fused_now: dict[str, BallEstimate | None] = {}
        own_now: dict[str, BallEstimate | None] = {}
        for name in names:
            source = errors[name]
            if isinstance(source, _PoseError):
                source.step(period)
            body = snap.robot(name)
            pose = source.estimate(body.pose, t)
            sightings = [
                s for (who, _), s in latest_percept.items()
                if who == name and t - s.stamp_s <= vision.stale_after_s
            ]  # fmt: skip
            sees[name] = any(s.stamp_s > t - period for s in sightings)
            tracks[name], own_est = ball_filter.step(
                tracks[name], sightings, pose, t, motion=commands[name]
            )
            # What the node heard (fresh, on our clock) and its latency estimates, as the
            # daemon's team link gives them to the fusion.
            heard = nodes[name].teammates().values()
            mates = [
                (m.name, m.observation.ball) for m in heard
                if m.observation is not None and m.observation.ball is not None
            ]  # fmt: skip
            flights = {
                m.name: fusion.Flight(m.link.latency.data_delay_s, m.link.latency.sigma_s)
                for m in heard
                if m.link.latency is not None
            }
            with_estimate += sum(n in flights for n, _ in mates)
            without_estimate += sum(n not in flights for n, _ in mates)
            team_ball = fusion.step(name, own_est, mates, t, flights=flights)
            own_now[name] = own_est
            fused_now[name] = None if team_ball is None else team_ball.ball
            # The baseline: the newest sighting put into the field with the cycle's pose.
            newest = max(sightings, key=lambda s: s.stamp_s, default=None)
            if newest is not None and t - newest.stamp_s <= LATEST_SIGHTING_MAX_AGE_S:
                p = pose.pose.to_field(newest.position)
                base = BallEstimate(p, 0.0, 0.0, 0.0, newest.stamp_s)
            else:
                base = None
            # Publish what it sensed itself, and the utilities (their echoes time the
            # round trips).
            node = nodes[name]
            node.publish_observation(Observation(name, pose, tracks[name].own_sighting(t), (), t))
            node.publish_utilities(UtilityReport(name, {}, None, None, t))
            node.service()
            if t < WARM_UP_S:
                continue
            near = body.pose.point.distance_to(truth_ball) <= NEAR_M
            pose_sq.append(pose.pose.point.distance_to(body.pose.point) ** 2)
            robot_cycles += 1
            seen_cycles += sees[name]
            for sums, est in ((own, own_est), (fused, fused_now[name]), (baseline, base)):
                sums.add(est, truth_ball, truth_v, sees[name], near, rolling)
        if trace is not None:
            own_p, fused_p = (
                (math.nan, math.nan) if b is None else (b.position.x_m, b.position.y_m)
                for b in (own_now[names[0]], fused_now[names[0]])
            )
            trace.append((t, truth_ball.x_m, truth_ball.y_m, *own_p, *fused_p))
        if t < WARM_UP_S:
            _move(world, names, opp, wander, truth_ball, rng, v_max, commands)
            continue
        for name in names:
            if not any(sees[m] for m in names if m != name):
                continue
            for sums, est in ((own, own_now[name]), (fused, fused_now[name])):
                sums.asked += 1
                sums.known += est is not None and est.position.distance_to(truth_ball) <= KNOWN_M
        if any(sees.values()):
            team_asked += 1
            all_know += all(
                (e := fused_now[n]) is not None and e.position.distance_to(truth_ball) <= KNOWN_M
                for n in names
            )
        _move(world, names, opp, wander, truth_ball, rng, v_max, commands)
    estimates = [
        1000.0 * m.link.latency.one_way_s
        for node in nodes.values()
        for m in node.teammates().values()
        if m.link.latency is not None
    ]
    return {
        "own": own.figures(),
        "fused": fused.figures(),
        "all_know_share": None if team_asked == 0 else round(all_know / team_asked, 4),
        "latest_sighting": {k: v for k, v in baseline.figures().items() if k != "known_share"},
        "seen_share": round(seen_cycles / max(robot_cycles, 1), 4),
        "robots": len(names),
        "opponents": bc.opponents,
        "duration_s": bc.duration_s,
        "latency_ms": [round(1000 * x) for x in bc.latency_s],
        "latency_estimate_ms": _spread(estimates),
        "fused_with_estimate_share": round(
            with_estimate / max(with_estimate + without_estimate, 1), 4
        ),
        "loss": bc.loss,
        "pose": {
            "source": bc.pose,
            "rms_xy_m": _rms(pose_sq),
            "max_xy_m": None if not pose_sq else round(math.sqrt(max(pose_sq)), 4),
            "over_0_3_share": None
            if not pose_sq
            else round(sum(e > 0.09 for e in pose_sq) / len(pose_sq), 4),
        },
    }


def _move(world: World, names: list[str], opp: list[str], wander: dict[str, Point],
          ball: Point, rng: np.random.Generator, v_max: float,
          commands: dict[str, tuple[float, float]]) -> None:  # fmt: skip
    """Our robots after the ball, each from its anchor (their commands into `commands`, as
    the daemon keeps its last); the opponents to random spots."""
    for k, name in enumerate(names):
        a, pull = ANCHORS[k % len(ANCHORS)], PULL[k % len(PULL)]
        target = Point(a.x_m + pull * (ball.x_m - a.x_m), a.y_m + pull * (ball.y_m - a.y_m))
        commands[name] = _drive(world, name, target, ball, v_max)
    hl, hw = world.geometry.half_length_m - 0.6, world.geometry.half_width_m - 0.6
    for name in opp:
        here = world.robot(name).pose.point
        if here.distance_to(wander[name]) < 0.3 or rng.random() < 0.01:
            wander[name] = Point(rng.uniform(-hl, hl), rng.uniform(-hw, hw))
        _drive(world, name, wander[name], ball, 1.0)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seconds", type=positive_int, default=120, help="virtual seconds (120)")
    p.add_argument("--seed", type=int, default=1, help="the scenario's random seed")
    p.add_argument("--opponents", type=int, default=2, help="other robots on the field (2)")
    p.add_argument("--pose", choices=("localizer", "modelled"), default="localizer",
                   help="the robots' poses: the daemon's localizer on slipping odometry and "
                   "the world's scans (default), or the truth plus a modelled error")  # fmt: skip
    p.add_argument("--pose-sigma-cm", type=float, default=2.0,
                   help="with --pose modelled: the pose error, 1-sigma (2)")  # fmt: skip
    p.add_argument("--latency-ms", type=float, nargs=2, default=(5.0, 55.0), metavar=("LO", "HI"),
                   help="message latency, uniform (5 55)")  # fmt: skip
    p.add_argument("--loss", type=float, default=0.05, help="share of messages lost (0.05)")
    p.add_argument("--plot", type=Path, metavar="FILE.png",
                   help="draw the true ball path against the first robot's own and fused ball "
                   "over the first 30 s after the warm-up")  # fmt: skip
    add_config_dir(p)


def run(args: argparse.Namespace) -> int:
    lo, hi = args.latency_ms
    bc = BenchConfig(
        duration_s=float(args.seconds), seed=args.seed, opponents=args.opponents,
        pose_sigma_xy_m=args.pose_sigma_cm / 100.0, latency_s=(lo / 1000.0, hi / 1000.0),
        loss=args.loss, pose=args.pose,
    )  # fmt: skip
    configs = load_team(args.config_dir)
    trace: Trace = []
    figures = measure(configs, bc, args.config_dir, trace)
    if args.plot is not None:
        from csfd.plotting.roles import configured_opponent_goal
        from csfd.plotting.worldmodel import ball_paths

        window = [s for s in trace if WARM_UP_S <= s[0] <= WARM_UP_S + PLOT_WINDOW_S]
        first = sorted(configs)[0]
        ball_paths(window, configs[first].field, configured_opponent_goal(args.config_dir),
                   first, args.plot)  # fmt: skip
    if args.json:
        print(json.dumps({"ball": figures}))
        return 0
    for key in ("own", "fused"):
        f = figures[key]
        assert isinstance(f, dict)
        print(f"{key:6s} rms {f['rms_m']} m (within {NEAR_M} m), velocity rms "
              f"{f['velocity_rms_m_s']} m/s (rolling), known {f['known_share']} of the time a "
              "teammate sees it")  # fmt: skip
    print(f"every robot knows it within {KNOWN_M} m: {figures['all_know_share']} of the time "
          f"one sees it; latest-sighting baseline {figures['latest_sighting']}")  # fmt: skip
    return 0
