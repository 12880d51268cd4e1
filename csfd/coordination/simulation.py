"""A whole team over simulated time, for the paper's role statistics (no asyncio, no I/O).

Four of our robots (a goalkeeper and three field players) and four scripted opponents on the
field; every 100 ms each of our robots builds a noisy world model of its own (so the models
disagree), runs `decide` with the reports it has received, and publishes its report over a
channel with latency and loss. The ball is moved by a script: it rolls with friction,
bounces off the walls, is kicked by whoever reaches it (our active player towards the
opponent goal, opponents towards ours) and gets random pushes (scrambles). Robots are
unicycles with the limits of docs/reference/planning_team.md 6.2. Robots can be dropped
out for a time (they stop publishing, vanish from the others' world models and come back
with a fresh state, as after a reboot).
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

from csfd.coordination.assignment import CoordinationState, UtilityReport, decide
from csfd.coordination.params import CoordinationConfig
from csfd.coordination.stats import RobotSample, Tick
from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point, Pose2D, wrap_angle
from csfd.model.roles import Role
from csfd.model.world import (
    BallEstimate,
    ObstacleEstimate,
    PoseEstimate,
    TeammateState,
    WorldModel,
)


@dataclass(frozen=True, slots=True)
class Dropout:
    """`robot` is down (no decisions, no messages, off the field) from start_s to end_s."""

    robot: str
    start_s: float
    end_s: float


@dataclass(frozen=True, slots=True)
class SimParams:
    """The simulated match. Defaults follow docs/reference/planning_team.md 6.2-6.4."""

    duration_s: float
    seed: int = 1
    period_s: float = 0.1  # control cycle = message period
    latency_s: float = 0.1  # mean one-way message latency ...
    latency_jitter_s: float = 0.05  # ... uniform within +- this
    loss: float = 0.1  # probability that one message to one teammate is lost
    pose_sigma_m: float = 0.03
    pose_sigma_rad: float = math.radians(1.0)
    ball_sigma_m: float = 0.03  # plus ball_sigma_per_m times the distance
    ball_sigma_per_m: float = 0.03
    ball_bias_m: float = 0.15  # each robot's slowly wandering ball offset (disagreement)
    player_sigma_m: float = 0.05
    v_max_m_s: float = 1.5
    omega_max_rad_s: float = math.radians(300.0)
    accel_m_s2: float = 1.5
    decel_m_s2: float = 2.0
    omega_accel_rad_s2: float = math.radians(600.0)
    opponent_v_max_m_s: float = 1.0
    kick_speed_m_s: float = 3.0
    ball_decel_m_s2: float = 0.4
    wall_restitution: float = 0.6
    scramble_rate_hz: float = 0.3  # random pushes of the ball per second
    dropouts: tuple[Dropout, ...] = ()
    names: tuple[str, ...] = ("goalie", "alpha", "bravo", "charlie")
    goalkeeper: str = "goalie"
    start: Mapping[str, Pose2D] = field(default_factory=dict)


_DEFAULT_START = {
    "goalie": Pose2D(-4.2, 0.0, 0.0),
    "alpha": Pose2D(-0.8, 0.0, 0.0),
    "bravo": Pose2D(-2.0, 1.2, 0.0),
    "charlie": Pose2D(-2.0, -1.2, 0.0),
}
_SUBSTEPS = 10  # physics steps per control cycle (10 ms, reference 6.2)
_KICK_COOLDOWN_S = 0.5
_CONTACT_MARGIN_M = 0.05


@dataclass(slots=True)
class _Body:
    pose: Pose2D
    v_m_s: float = 0.0
    omega_rad_s: float = 0.0


@dataclass(slots=True)
class _Ball:
    x_m: float = 0.0
    y_m: float = 0.0
    vx_m_s: float = 0.0
    vy_m_s: float = 0.0


@dataclass(frozen=True, slots=True)
class Takeover:
    """What happened to a dropped robot's role: `role` is the field role it held (None if
    none); `needed` whether the robots left must fill it (it is among the first roles of
    role_priority); `after_s` how long after the drop another robot held it (None: never)."""

    robot: str
    role: Role | None
    needed: bool
    after_s: float | None


@dataclass(frozen=True, slots=True)
class SimResult:
    ticks: tuple[Tick, ...]
    period_s: float
    takeovers: tuple[Takeover, ...]  # one per dropout
    goals_for: int
    goals_against: int


def _drive(body: _Body, target: Pose2D, stop: bool, v_max: float, p: SimParams, dt: float) -> None:
    """Unicycle with limited speeds and accelerations, steering at the target."""
    here = body.pose
    d = here.point.distance_to(target.point)
    if stop or d < 0.05:
        err = wrap_angle(target.theta_rad - here.theta_rad)
        v_want = 0.0
    else:
        err = wrap_angle(here.point.bearing_to(target.point) - here.theta_rad)
        v_want = v_max * max(0.0, math.cos(err)) ** 2 * min(1.0, d / 0.6)
    w_want = max(-p.omega_max_rad_s, min(p.omega_max_rad_s, 4.0 * err))
    dv = v_want - body.v_m_s
    lim = (p.accel_m_s2 if dv > 0 else p.decel_m_s2) * dt
    body.v_m_s += max(-lim, min(lim, dv))
    dw = w_want - body.omega_rad_s
    wlim = p.omega_accel_rad_s2 * dt
    body.omega_rad_s += max(-wlim, min(wlim, dw))
    theta = here.theta_rad + body.omega_rad_s * dt
    body.pose = Pose2D(
        here.x_m + body.v_m_s * math.cos(theta) * dt,
        here.y_m + body.v_m_s * math.sin(theta) * dt,
        wrap_angle(theta),
    )


def _clamp_inside(body: _Body, fg: FieldGeometry) -> None:
    hx = fg.half_length_m - fg.robot_radius_m
    hy = fg.half_width_m - fg.robot_radius_m
    pose = body.pose
    body.pose = Pose2D(max(-hx, min(hx, pose.x_m)), max(-hy, min(hy, pose.y_m)), pose.theta_rad)


def simulate(
    params: SimParams,
    config: CoordinationConfig,
    fg: FieldGeometry,
    advance: Callable[[int], None] | None = None,
) -> SimResult:
    """Run the match and log every cycle's role claims (`advance(1)` after each cycle, for a
    progress bar)."""
    rng = random.Random(params.seed)
    p = params
    dt = p.period_s / _SUBSTEPS
    start = {**_DEFAULT_START, **p.start}
    ours = {n: _Body(start.get(n, Pose2D(-1.0, 0.0, 0.0))) for n in p.names}
    opponents = [
        _Body(Pose2D(4.2, 0.0, math.pi)),
        _Body(Pose2D(0.8, 0.0, math.pi)),
        _Body(Pose2D(2.2, 1.0, math.pi)),
        _Body(Pose2D(2.2, -1.0, math.pi)),
    ]
    ball = _Ball()
    states = {n: CoordinationState.initial(n, n == p.goalkeeper) for n in p.names}
    inbox: dict[str, dict[str, UtilityReport]] = {n: {} for n in p.names}
    in_flight: list[tuple[int, str, UtilityReport]] = []  # (arrival tick, receiver, report)
    bias = {n: [0.0, 0.0] for n in p.names}
    last_kick_s = -math.inf
    targets: dict[str, Pose2D] = {n: ours[n].pose for n in p.names}
    stops: dict[str, bool] = dict.fromkeys(p.names, False)
    roles_now: dict[str, Role | None] = dict.fromkeys(p.names)
    ticks: list[Tick] = []
    goals_for = goals_against = 0
    steps = int(round(p.duration_s / p.period_s))
    hx, hy = fg.half_length_m - fg.ball_radius_m, fg.half_width_m - fg.ball_radius_m
    takeover: list[float | None] = [None] * len(p.dropouts)
    dropped_role: list[Role | None] = [None] * len(p.dropouts)

    def up(name: str, t: float) -> bool:
        return not any(d.robot == name and d.start_s <= t < d.end_s for d in p.dropouts)

    for k in range(steps):
        if advance is not None:
            advance(1)
        t = k * p.period_s
        alive = [n for n in p.names if up(n, t)]
        for i, d in enumerate(p.dropouts):
            if abs(t - d.start_s) < p.period_s / 2:
                dropped_role[i] = roles_now.get(d.robot)
        for n in p.names:
            if not up(n, t):
                states[n] = CoordinationState.initial(n, n == p.goalkeeper, t)
                inbox[n] = {}
                roles_now[n] = None
        # Deliver the messages due by now.
        due = [m for m in in_flight if m[0] <= k]
        in_flight = [m for m in in_flight if m[0] > k]
        for _, receiver, rep in due:
            if up(receiver, t):
                old = inbox[receiver].get(rep.robot)
                if old is None or old.stamp_s < rep.stamp_s:
                    inbox[receiver][rep.robot] = rep
        true_ball = Point(ball.x_m, ball.y_m)
        samples: list[RobotSample] = []
        for n in alive:
            b = bias[n]
            for j in range(2):  # Ornstein-Uhlenbeck offset, time constant 2 s
                b[j] += -b[j] * p.period_s / 2.0 + p.ball_bias_m * math.sqrt(
                    p.period_s
                ) * rng.gauss(0.0, 1.0)
            world = _world_model(n, ours, opponents, true_ball, b, alive, roles_now, p, rng, t)
            decision, states[n] = decide(world, inbox[n], states[n], config, fg, t)
            roles_now[n] = decision.role
            target = decision.target
            stops[n] = decision.at_target and decision.role is not Role.ACTIVE
            if decision.role is Role.ACTIVE and decision.at_target:
                # At the approach point: go through the ball.
                target = Pose2D(true_ball.x_m, true_ball.y_m, target.theta_rad)
            targets[n] = target
            samples.append(RobotSample(n, decision.role, decision.target.point, ours[n].pose.point))
            for receiver in p.names:
                if receiver == n or rng.random() < p.loss:
                    continue
                lat = p.latency_s + rng.uniform(-p.latency_jitter_s, p.latency_jitter_s)
                arrival = k + max(1, math.ceil(max(0.0, lat) / p.period_s - 1e-9))
                in_flight.append((arrival, receiver, decision.report))
        ticks.append(Tick(t, tuple(samples)))
        for i, d in enumerate(p.dropouts):
            lost = dropped_role[i]
            if (
                takeover[i] is None
                and lost is not None
                and lost is not Role.GOALKEEPER
                and d.start_s <= t < d.end_s
                and any(s.role is lost for s in samples)
            ):
                takeover[i] = t - d.start_s

        # Opponents: goalkeeper on its line, a chaser, a defender, a midfielder.
        opp_targets = _opponent_targets(true_ball, fg)
        for _ in range(_SUBSTEPS):
            for n in alive:
                v_max = p.v_max_m_s
                _drive(ours[n], targets[n], stops[n], v_max, p, dt)
                _clamp_inside(ours[n], fg)
            for body, tgt in zip(opponents, opp_targets, strict=True):
                _drive(body, tgt, False, p.opponent_v_max_m_s, p, dt)
                _clamp_inside(body, fg)
            # Ball: friction, walls, kicks.
            speed = math.hypot(ball.vx_m_s, ball.vy_m_s)
            if speed > 0.0:
                slow = max(0.0, speed - p.ball_decel_m_s2 * dt) / speed
                ball.vx_m_s *= slow
                ball.vy_m_s *= slow
            ball.x_m += ball.vx_m_s * dt
            ball.y_m += ball.vy_m_s * dt
            if abs(ball.x_m) > hx:
                if abs(ball.y_m) < fg.goal_width_m / 2.0:
                    if ball.x_m > 0:
                        goals_for += 1
                    else:
                        goals_against += 1
                    ball = _Ball()
                    continue
                ball.x_m = math.copysign(hx, ball.x_m)
                ball.vx_m_s = -ball.vx_m_s * p.wall_restitution
            if abs(ball.y_m) > hy:
                ball.y_m = math.copysign(hy, ball.y_m)
                ball.vy_m_s = -ball.vy_m_s * p.wall_restitution
            now = t + dt
            if now - last_kick_s > _KICK_COOLDOWN_S:
                contact = fg.robot_radius_m + fg.ball_radius_m + _CONTACT_MARGIN_M
                kicker = None
                for n in alive:
                    if ours[n].pose.point.distance_to(Point(ball.x_m, ball.y_m)) < contact:
                        kicker = (fg.half_length_m, 0.0)
                        break
                else:
                    for body in opponents:
                        if body.pose.point.distance_to(Point(ball.x_m, ball.y_m)) < contact:
                            kicker = (-fg.half_length_m, 0.0)
                            break
                if kicker is not None:
                    aim = math.atan2(kicker[1] - ball.y_m, kicker[0] - ball.x_m)
                    aim += rng.gauss(0.0, 0.4)
                    speed = p.kick_speed_m_s * rng.uniform(0.6, 1.0)
                    ball.vx_m_s, ball.vy_m_s = speed * math.cos(aim), speed * math.sin(aim)
                    last_kick_s = now
        if rng.random() < p.scramble_rate_hz * p.period_s:
            aim = rng.uniform(-math.pi, math.pi)
            ball.vx_m_s += 1.0 * math.cos(aim)
            ball.vy_m_s += 1.0 * math.sin(aim)

    field_players = len(p.names) - 1
    needed_roles = config.role_priority[: max(0, field_players - 1)]
    takeovers = tuple(
        Takeover(d.robot, role, role in needed_roles, after)
        for d, role, after in zip(p.dropouts, dropped_role, takeover, strict=True)
    )
    return SimResult(tuple(ticks), p.period_s, takeovers, goals_for, goals_against)


def _opponent_targets(ball: Point, fg: FieldGeometry) -> list[Pose2D]:
    gx = fg.half_length_m
    keeper_y = max(-0.75, min(0.75, ball.y_m))
    face = math.pi
    defender = Point(ball.x_m + 0.4 * (gx - ball.x_m), 0.6 * ball.y_m)
    mid = Point(max(-1.0, min(2.5, ball.x_m + 1.5)), -0.5 * ball.y_m)
    return [
        Pose2D(gx - 0.3, keeper_y, face),
        Pose2D(ball.x_m, ball.y_m, face),
        Pose2D(defender.x_m, defender.y_m, face),
        Pose2D(mid.x_m, mid.y_m, face),
    ]


def _world_model(
    me: str,
    ours: Mapping[str, _Body],
    opponents: Sequence[_Body],
    ball: Point,
    bias: Sequence[float],
    alive: Sequence[str],
    roles: Mapping[str, Role | None],
    p: SimParams,
    rng: random.Random,
    t: float,
) -> WorldModel:
    true = ours[me].pose
    pose = Pose2D(
        true.x_m + rng.gauss(0.0, p.pose_sigma_m),
        true.y_m + rng.gauss(0.0, p.pose_sigma_m),
        wrap_angle(true.theta_rad + rng.gauss(0.0, p.pose_sigma_rad)),
    )
    sigma_b = p.ball_sigma_m + p.ball_sigma_per_m * true.point.distance_to(ball)
    seen_ball = Point(
        ball.x_m + bias[0] + rng.gauss(0.0, sigma_b), ball.y_m + bias[1] + rng.gauss(0.0, sigma_b)
    )
    mates = []
    for n in alive:
        if n == me:
            continue
        q = ours[n].pose
        noisy = Pose2D(
            q.x_m + rng.gauss(0.0, p.player_sigma_m),
            q.y_m + rng.gauss(0.0, p.player_sigma_m),
            q.theta_rad,
        )
        role = Role.GOALKEEPER.value if n == p.goalkeeper else None
        r = roles.get(n)
        if role is None and r is not None:
            role = r.value
        mates.append(
            TeammateState(n, PoseEstimate(noisy, p.player_sigma_m, 0.1, t), role, False, t)
        )
    opps = tuple(
        ObstacleEstimate(
            Point(
                b.pose.x_m + rng.gauss(0.0, p.player_sigma_m),
                b.pose.y_m + rng.gauss(0.0, p.player_sigma_m),
            ),
            0.25,
            p.player_sigma_m,
            t,
        )
        for b in opponents
    )
    return WorldModel(
        me=me,
        pose=PoseEstimate(pose, p.pose_sigma_m, p.pose_sigma_rad, t),
        ball=BallEstimate(seen_ball, 0.0, 0.0, sigma_b, t),
        teammates=tuple(mates),
        opponents=opps,
        stamp_s=t,
    )
