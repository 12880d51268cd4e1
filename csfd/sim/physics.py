"""Contact dynamics of the match world on pymunk: robots, flippers, the ball, the kicker.

Each robot is a dynamic disc driven the way pymunk's tank demo drives its tank: a kinematic
"wheel" body moves at the commanded (acceleration-limited) velocity along the robot's heading,
and a pivot and a gear joint with bounded force and torque drag the robot along. The wheels
therefore grip up to the traction limit and slip beyond it: two robots driving into each other
stall against each other, a robot pushed sideways slides, and contacts (hard constraints)
never let bodies overlap. Fixed substeps make a run deterministic for its inputs.

The ball is a disc with rolling deceleration applied per substep (pymunk's damping is
exponential; carpet is closer to a constant deceleration). Restitution is set per contact:
the walls, a robot's body, and its front between the flippers (low, so it can dribble).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import pymunk

from csfd.errors import CsfdError
from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point, Pose2D, wrap_angle
from csfd.sim.match_config import PhysicsConfig

# Collision types.
_WALL, _ROBOT, _FLIPPER, _BALL = 1, 2, 3, 4
# Walls are thick so nothing tunnels; their inner surface lies on the field boundary.
_WALL_THICKNESS_M = 0.1
# Contacts may overlap this much before the solver pushes them apart (pymunk: 0.1 "units").
_COLLISION_SLOP_M = 0.0005
_FLIPPER_RADIUS_M = 0.005
# A ball contact is "at the front" within this angle of the heading (the funnel's mouth).
_FRONT_HALF_ANGLE_RAD = math.radians(35.0)


class WallPiece(Protocol):
    """A vertical wall piece from (x0, y0) to (x1, y1) (csfd.sim.world.Segment)."""

    @property
    def x0_m(self) -> float: ...
    @property
    def y0_m(self) -> float: ...
    @property
    def x1_m(self) -> float: ...
    @property
    def y1_m(self) -> float: ...


class PhysicsError(CsfdError, ValueError):
    """A request the physics cannot carry out (an unknown robot, a bad step)."""


@dataclass(slots=True)
class _Robot:
    name: str
    team: str
    radius_m: float
    body: pymunk.Body
    wheels: pymunk.Body
    shapes: tuple[pymunk.Shape, ...]
    gates: tuple[pymunk.Shape, ...]  # the closed flippers' tips (sensors while open)
    joints: tuple[pymunk.Constraint, ...]
    v_max_m_s: float
    omega_max_rad_s: float
    v_cmd_m_s: float = 0.0
    omega_cmd_rad_s: float = 0.0
    v_m_s: float = 0.0  # the wheels' current (ramped) setpoints
    omega_rad_s: float = 0.0
    last_kick_s: float = -math.inf
    kicks: int = 0
    closed: bool = False
    # The flippers as the robot's own output commands them (a simulated Pioneer's flipper
    # bit); None: automatic, closing on a ball in the kicker's zone (scripted players).
    flippers_commanded: bool | None = None


@dataclass(frozen=True, slots=True)
class BallTouch:
    """A robot started touching the ball (its body or flippers) at `t_s`."""

    t_s: float
    robot: str
    team: str


@dataclass(frozen=True, slots=True)
class Kick:
    """The kicker of `robot` fired at `t_s`; `hit` when the ball was in its zone."""

    t_s: float
    robot: str
    team: str
    hit: bool


@dataclass(slots=True)
class _Contacts:
    """Open ball contacts per robot (body and flippers count separately)."""

    open: dict[str, int] = field(default_factory=dict)
    events: list[BallTouch | Kick] = field(default_factory=list)


def _ramp(current: float, target: float, up: float, down: float, dt: float) -> float:
    """Move `current` toward `target`, speeding up at most `up`, slowing down at most `down`."""
    speeding_up = abs(target) > abs(current) and current * target >= 0.0
    limit = (up if speeding_up else down) * dt
    return current + max(-limit, min(limit, target - current))


class Physics:
    """The pymunk space of one match world."""

    def __init__(
        self, geometry: FieldGeometry, config: PhysicsConfig, walls: Sequence[WallPiece]
    ) -> None:
        self.geometry = geometry
        self.config = config
        self.space = pymunk.Space()
        self.space.iterations = config.solver_iterations
        self.space.collision_slop = _COLLISION_SLOP_M
        self._steps = 0
        self._pending_s = 0.0
        self._robots: dict[str, _Robot] = {}
        self._shape_robot: dict[pymunk.Shape, str] = {}
        self._contacts = _Contacts()
        self._add_walls(walls)
        ball_cfg = config.ball
        self.ball = pymunk.Body(ball_cfg.mass_kg, math.inf)
        self.ball_shape = pymunk.Circle(self.ball, geometry.ball_radius_m)
        self.ball_shape.collision_type = _BALL
        self.ball_shape.elasticity = ball_cfg.wall_restitution  # walls have elasticity 1
        self.ball_shape.friction = 0.2
        self.space.add(self.ball, self.ball_shape)
        for kind in (_ROBOT, _FLIPPER):
            self.space.on_collision(
                _BALL,
                kind,
                begin=self._touch_begins,
                pre_solve=self._ball_restitution,
                separate=self._touch_ends,
            )

    # -- building ------------------------------------------------------------------------------

    def _add_walls(self, walls: Sequence[WallPiece]) -> None:
        g = self.geometry
        t = _WALL_THICKNESS_M
        for seg in walls:
            # Each wall piece is a box on the outer side of its segment (away from the area it
            # bounds: the field, or the goal box for the goal's sides and back).
            mx, my = (seg.x0_m + seg.x1_m) / 2.0, (seg.y0_m + seg.y1_m) / 2.0
            inside_x = 0.0
            if abs(mx) > g.half_length_m + 1e-9:
                inside_x = math.copysign(g.half_length_m + g.goal_depth_m / 2.0, mx)
            dx, dy = seg.x1_m - seg.x0_m, seg.y1_m - seg.y0_m
            length = math.hypot(dx, dy)
            nx, ny = -dy / length * t, dx / length * t
            if nx * (inside_x - mx) + ny * (0.0 - my) > 0.0:
                nx, ny = -nx, -ny
            corners = [
                (seg.x0_m, seg.y0_m),
                (seg.x1_m, seg.y1_m),
                (seg.x1_m + nx, seg.y1_m + ny),
                (seg.x0_m + nx, seg.y0_m + ny),
            ]
            shape = pymunk.Poly(self.space.static_body, corners)
            shape.collision_type = _WALL
            shape.elasticity = 1.0
            shape.friction = 1.0
            self.space.add(shape)

    def add_robot(
        self,
        name: str,
        pose: Pose2D,
        radius_m: float,
        team: str,
        v_max_m_s: float | None = None,
        omega_max_rad_s: float | None = None,
    ) -> None:
        rc, fc = self.config.robot, self.config.flippers
        body = pymunk.Body(rc.mass_kg, pymunk.moment_for_circle(rc.mass_kg, 0.0, radius_m))
        body.position = (pose.x_m, pose.y_m)
        body.angle = pose.theta_rad
        disc = pymunk.Circle(body, radius_m)
        disc.collision_type = _ROBOT
        shapes: list[pymunk.Shape] = [disc]
        # Flippers: from the body's outline at the root width to the tips, splayed outwards.
        root_x = math.sqrt(max(radius_m**2 - fc.root_half_width_m**2, 0.0)) - 0.01
        tip_x = radius_m + fc.reach_m
        gates: list[pymunk.Shape] = []
        for side in (1.0, -1.0):
            tip = (tip_x, side * fc.tip_half_width_m)
            flipper = pymunk.Segment(
                body, (root_x, side * fc.root_half_width_m), tip, _FLIPPER_RADIUS_M
            )
            gate = pymunk.Segment(
                body,
                tip,
                (tip_x + fc.closed_beyond_tip_m, side * fc.closed_half_width_m),
                _FLIPPER_RADIUS_M,
            )
            gate.sensor = True  # open
            flipper.collision_type = gate.collision_type = _FLIPPER
            shapes.append(flipper)
            gates.append(gate)
        shapes += gates
        for s in shapes:
            s.elasticity = rc.restitution
            s.friction = rc.friction
            self._shape_robot[s] = name
        wheels = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        wheels.position = body.position
        wheels.angle = body.angle
        pivot = pymunk.PivotJoint(wheels, body, (0.0, 0.0), (0.0, 0.0))
        pivot.max_bias = 0.0  # velocity only: the pose is the physics', never pulled back
        pivot.max_force = rc.traction_force_n
        gear = pymunk.GearJoint(wheels, body, 0.0, 1.0)
        gear.max_bias = 0.0
        gear.error_bias = 0.0
        gear.max_force = rc.traction_torque_n_m
        self.space.add(body, *shapes, wheels, pivot, gear)
        self._robots[name] = _Robot(
            name,
            team,
            radius_m,
            body,
            wheels,
            tuple(shapes),
            tuple(gates),
            (pivot, gear),
            rc.v_max_m_s if v_max_m_s is None else v_max_m_s,
            rc.omega_max_rad_s if omega_max_rad_s is None else omega_max_rad_s,
        )

    def remove_robot(self, name: str) -> None:
        r = self._robots.pop(name, None)
        if r is None:
            return
        self.space.remove(*r.joints, *r.shapes, r.body, r.wheels)
        for s in r.shapes:
            del self._shape_robot[s]
        self._contacts.open.pop(name, None)

    def _robot(self, name: str) -> _Robot:
        try:
            return self._robots[name]
        except KeyError:
            raise PhysicsError(f"no robot {name!r} in the world") from None

    # -- contact callbacks ---------------------------------------------------------------------

    def _robot_of(self, arbiter: pymunk.Arbiter) -> _Robot:
        return self._robots[self._shape_robot[arbiter.shapes[1]]]

    def _touch_begins(self, arbiter: pymunk.Arbiter, _space: pymunk.Space, _data: object) -> None:
        r = self._robot_of(arbiter)
        n = self._contacts.open.get(r.name, 0)
        self._contacts.open[r.name] = n + 1
        if n == 0:
            self._contacts.events.append(BallTouch(self.time_s, r.name, r.team))

    def _touch_ends(self, arbiter: pymunk.Arbiter, _space: pymunk.Space, _data: object) -> None:
        name = self._shape_robot.get(arbiter.shapes[1])
        if name is None or name not in self._contacts.open:
            return  # the robot was removed
        left = self._contacts.open[name] - 1
        if left <= 0:
            del self._contacts.open[name]
        else:
            self._contacts.open[name] = left

    def _ball_restitution(
        self, arbiter: pymunk.Arbiter, _space: pymunk.Space, _data: object
    ) -> None:
        r = self._robot_of(arbiter)
        rel = self.ball.position - r.body.position
        at_front = abs(wrap_angle(math.atan2(rel.y, rel.x) - r.body.angle)) <= _FRONT_HALF_ANGLE_RAD
        if arbiter.shapes[1].collision_type == _FLIPPER or at_front:
            arbiter.restitution = self.config.flippers.restitution
        else:
            arbiter.restitution = self.config.ball.robot_restitution

    # -- control -------------------------------------------------------------------------------

    def set_command(self, name: str, v_m_s: float, omega_rad_s: float) -> None:
        """The wheels' velocity setpoint, clamped to the robot's limits; held until changed."""
        r = self._robot(name)
        if not (math.isfinite(v_m_s) and math.isfinite(omega_rad_s)):
            raise PhysicsError(
                f"{name}: velocity command must be finite, got {v_m_s}, {omega_rad_s}"
            )
        r.v_cmd_m_s = max(-r.v_max_m_s, min(r.v_max_m_s, v_m_s))
        r.omega_cmd_rad_s = max(-r.omega_max_rad_s, min(r.omega_max_rad_s, omega_rad_s))

    def halt_all(self) -> None:
        """Every robot's setpoint to zero at once (the wheels still decelerate at their limit)."""
        for r in self._robots.values():
            r.v_cmd_m_s = r.omega_cmd_rad_s = 0.0

    def set_flippers(self, name: str, *, closed: bool) -> None:
        """From now on `name`'s flippers follow this command (closed: they hold a ball within
        the holding limits; open: they let it go), no longer closing by themselves."""
        self._robot(name).flippers_commanded = closed

    def ball_in_kick_zone(self, name: str) -> bool:
        r = self._robot(name)
        return in_kick_zone(
            self.robot_pose(name),
            r.radius_m,
            self.ball_position(),
            self.geometry.ball_radius_m,
            self.config.kicker.zone_gap_m,
            self.config.kicker.zone_half_angle_rad,
        )

    def kick(self, name: str) -> bool:
        """Fire `name`'s kicker (if recharged): the ball in its zone gets an impulse along the
        heading worth `ball_speed_m_s`. True when the ball was kicked."""
        r = self._robot(name)
        if self.time_s - r.last_kick_s < self.config.kicker.recharge_s:
            return False
        r.last_kick_s = self.time_s
        r.kicks += 1
        self._set_flippers(r, closed=False)
        hit = self.ball_in_kick_zone(name)
        if hit:
            heading = pymunk.Vec2d(math.cos(r.body.angle), math.sin(r.body.angle))
            self.ball.apply_impulse_at_world_point(
                heading * (self.config.ball.mass_kg * self.config.kicker.ball_speed_m_s),
                self.ball.position,
            )
        self._contacts.events.append(Kick(self.time_s, name, r.team, hit))
        return hit

    # -- teleporting (the referee's hands, and callers that place bodies) ----------------------

    def place_robot(self, name: str, pose: Pose2D) -> None:
        r = self._robot(name)
        r.body.position = (pose.x_m, pose.y_m)
        r.body.angle = pose.theta_rad
        r.body.velocity = (0.0, 0.0)
        r.body.angular_velocity = 0.0
        r.v_m_s = r.omega_rad_s = 0.0
        r.wheels.position, r.wheels.angle = r.body.position, r.body.angle
        self.space.reindex_shapes_for_body(r.body)

    def place_ball(self, p: Point) -> None:
        """The ball to `p`, at rest."""
        self.ball.position = (p.x_m, p.y_m)
        self.ball.velocity = (0.0, 0.0)
        self.space.reindex_shapes_for_body(self.ball)

    # -- time ----------------------------------------------------------------------------------

    @property
    def time_s(self) -> float:
        return self._steps * self.config.substep_s

    def step(self, dt_s: float) -> int:
        """Advance by `dt_s` in whole substeps (a remainder carries to the next call); returns
        the number of substeps taken."""
        if not (dt_s >= 0.0 and math.isfinite(dt_s)):
            raise PhysicsError(f"step needs a finite dt_s >= 0, got {dt_s}")
        h = self.config.substep_s
        self._pending_s += dt_s
        n = int(self._pending_s / h + 1e-9)
        self._pending_s = max(self._pending_s - n * h, 0.0)
        for _ in range(n):
            self._substep(h)
        return n

    def _set_flippers(self, r: _Robot, *, closed: bool) -> None:
        if r.closed != closed:
            r.closed = closed
            for g in r.gates:
                g.sensor = not closed

    def _update_flippers(self, r: _Robot, now_s: float, ball: pymunk.Vec2d) -> None:
        """Close on a ball in the kicker's zone within the holding limits (commanded: closed
        as commanded, within the same limits); open otherwise. `now_s` and `ball` (the ball's
        position) are the substep's: read once for every robot."""
        fc, kc = self.config.flippers, self.config.kicker
        within_limits = (
            0.0 <= r.v_m_s <= fc.hold_speed_max_m_s
            and abs(r.omega_rad_s) <= fc.hold_turn_max_rad_s
            and now_s - r.last_kick_s >= fc.release_s
        )
        if r.flippers_commanded is not None:
            self._set_flippers(r, closed=r.flippers_commanded and within_limits)
            return
        near = (
            ball - r.body.position
        ).length <= r.radius_m + self.geometry.ball_radius_m + kc.zone_gap_m
        hold = near and within_limits and (r.closed or self.ball_in_kick_zone(r.name))
        self._set_flippers(r, closed=hold)

    def _substep(self, h: float) -> None:
        rc = self.config.robot
        now_s, ball = self.time_s, self.ball.position  # the flippers move no body
        for r in self._robots.values():
            self._update_flippers(r, now_s, ball)
            r.v_m_s = _ramp(r.v_m_s, r.v_cmd_m_s, rc.accel_m_s2, rc.decel_m_s2, h)
            r.omega_rad_s = _ramp(
                r.omega_rad_s, r.omega_cmd_rad_s, rc.rot_accel_rad_s2, rc.rot_accel_rad_s2, h
            )
            a = r.body.angle
            r.wheels.position = r.body.position
            r.wheels.angle = a
            r.wheels.velocity = (r.v_m_s * math.cos(a), r.v_m_s * math.sin(a))
            r.wheels.angular_velocity = r.omega_rad_s
        self.space.step(h)
        self._steps += 1
        self._roll(h)

    def _roll(self, h: float) -> None:
        bc = self.config.ball
        v = self.ball.velocity
        speed = v.length
        slower = speed - bc.rolling_decel_m_s2 * h
        self.ball.velocity = (0.0, 0.0) if slower < bc.stop_speed_m_s else v * (slower / speed)

    # -- reading -------------------------------------------------------------------------------

    def robot_pose(self, name: str) -> Pose2D:
        b = self._robot(name).body
        p = b.position  # each pymunk property read crosses into C: once each
        return Pose2D(p.x, p.y, wrap_angle(b.angle))

    def robot_velocity(self, name: str) -> tuple[float, float]:
        """Forward speed (m/s) and turn rate (rad/s) of the body, as odometry would see it."""
        b = self._robot(name).body
        v, a = b.velocity, b.angle
        return v.x * math.cos(a) + v.y * math.sin(a), b.angular_velocity

    def robot_state(self, name: str) -> tuple[Pose2D, float]:
        """`robot_pose` and the forward speed of `robot_velocity` in one read of the body."""
        b = self._robot(name).body
        p, v, a = b.position, b.velocity, b.angle
        return Pose2D(p.x, p.y, wrap_angle(a)), v.x * math.cos(a) + v.y * math.sin(a)

    def ball_position(self) -> Point:
        return Point(self.ball.position.x, self.ball.position.y)

    def ball_velocity(self) -> Point:
        return Point(self.ball.velocity.x, self.ball.velocity.y)

    def touching_ball(self) -> tuple[str, ...]:
        return tuple(sorted(self._contacts.open))

    def drain_events(self) -> tuple[BallTouch | Kick, ...]:
        """The touches and kicks since the last call, in order."""
        events = tuple(self._contacts.events)
        self._contacts.events.clear()
        return events


def in_kick_zone(
    pose: Pose2D,
    robot_radius_m: float,
    ball: Point,
    ball_radius_m: float,
    gap_m: float,
    half_angle_rad: float,
) -> bool:
    """Whether the ball is within `gap_m` of the robot's front and `half_angle_rad` of its
    heading (the kicker's contact zone)."""
    d = pose.point.distance_to(ball)
    if d - robot_radius_m - ball_radius_m > gap_m:
        return False
    return abs(wrap_angle(pose.point.bearing_to(ball) - pose.theta_rad)) <= half_angle_rad
