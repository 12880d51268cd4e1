"""The ground-truth world every simulator shares: the walled field, the robots, the ball.

The simulated Pioneer moves its robot in it, the simulated LMS200 ray-casts it and the
synthetic camera renders it. One World per simulated match; everything runs on one event
loop, so the world is plain mutable state behind a small API, and `snapshot()` hands out
frozen copies for anyone who must not see it change.

A World built with a PhysicsConfig also has contact dynamics (csfd.sim.physics): robots
follow velocity commands (`set_command`, `kick`) as `step(dt_s)` advances the world's clock,
and poses and the ball come from the physics. Placing a body (`set_robot_pose`, assigning
`ball`) teleports it there at rest, in either kind of world.
"""

from __future__ import annotations

import dataclasses
import enum
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point, Pose2D
from csfd.sim._raycast import cast_kernel
from csfd.sim.match_config import PhysicsConfig
from csfd.sim.physics import BallTouch, Kick, Physics, PhysicsError

FloatArray = npt.NDArray[np.float64]


class HitKind(enum.IntEnum):
    """What a ray hit. Stored per ray as small integers, so it fits numpy arrays."""

    NOTHING = 0
    WALL = 1
    OWN_GOAL = 2  # the goal at negative x, which our team defends
    OPPONENT_GOAL = 3  # the goal at positive x
    ROBOT = 4
    BALL = 5


@dataclass(frozen=True, slots=True)
class Segment:
    """A vertical wall piece from (x0, y0) to (x1, y1), in metres."""

    x0_m: float
    y0_m: float
    x1_m: float
    y1_m: float
    kind: HitKind


@dataclass(frozen=True, slots=True)
class Body:
    """A robot as a disc with a pose; `team` tags its side ("us", "them"; "" for obstacles),
    `v_m_s` is its forward speed (with physics; 0 otherwise)."""

    name: str
    pose: Pose2D
    radius_m: float
    team: str = ""
    v_m_s: float = 0.0


@dataclass(frozen=True, slots=True)
class WorldSnapshot:
    """The world at one instant. Without physics the ball is at rest and the clock stands."""

    robots: tuple[Body, ...]
    ball: Point
    ball_radius_m: float
    time_s: float = 0.0
    ball_velocity: Point = Point(0.0, 0.0)
    touching_ball: tuple[str, ...] = ()  # robots in contact with the ball (body or flippers)

    def robot(self, name: str) -> Body:
        for b in self.robots:
            if b.name == name:
                return b
        raise KeyError(name)

    def team(self, team: str) -> tuple[Body, ...]:
        return tuple(b for b in self.robots if b.team == team)


@dataclass(frozen=True, slots=True)
class RayHits:
    """The result of casting rays: one entry per ray."""

    range_m: FloatArray  # distance to the first hit; inf when nothing within max range
    kind: npt.NDArray[np.int8]  # HitKind values
    body_index: npt.NDArray[np.int16]  # index into the robots tuple for ROBOT hits, else -1


def field_segments(geometry: FieldGeometry) -> tuple[Segment, ...]:
    """The walls around the field, with the goal mouths open and the goal boxes behind them."""
    hl, hw = geometry.half_length_m, geometry.half_width_m
    gw, gd = geometry.goal_width_m / 2.0, geometry.goal_depth_m
    segs = [
        Segment(-hl, hw, hl, hw, HitKind.WALL),  # left side wall (y = +hw)
        Segment(-hl, -hw, hl, -hw, HitKind.WALL),  # right side wall
    ]
    for sign, goal in ((1.0, HitKind.OPPONENT_GOAL), (-1.0, HitKind.OWN_GOAL)):
        x = sign * hl
        segs += [
            Segment(x, gw, x, hw, HitKind.WALL),  # end wall beside the goal mouth
            Segment(x, -hw, x, -gw, HitKind.WALL),
            Segment(x, gw, x + sign * gd, gw, goal),  # goal box: side, back, side
            Segment(x + sign * gd, gw, x + sign * gd, -gw, goal),
            Segment(x + sign * gd, -gw, x, -gw, goal),
        ]
    return tuple(segs)


class World:
    """The ground truth of one simulated field."""

    def __init__(self, geometry: FieldGeometry, physics: PhysicsConfig | None = None) -> None:
        self.geometry = geometry
        self.segments = field_segments(geometry)
        seg = np.array([[s.x0_m, s.y0_m, s.x1_m, s.y1_m] for s in self.segments])
        self._seg_start = np.ascontiguousarray(seg[:, 0:2])  # the compiled cast's layout
        self._seg_dir = seg[:, 2:4] - seg[:, 0:2]
        self._seg_kind = np.array([s.kind for s in self.segments], dtype=np.int8)
        self._robots: dict[str, Body] = {}
        self._ball = Point(0.0, 0.0)
        self.physics = None if physics is None else Physics(geometry, physics, self.segments)
        # Counts every change of a robot's pose or the ball's position (a step, a placement,
        # a robot added or removed): who reads the world several times between changes
        # keeps what it derived for one revision (the ray cast's discs, a body's velocity).
        self.revision = 0
        self._discs: _Discs | None = None

    # -- the scene -----------------------------------------------------------------------------

    def add_robot(
        self,
        name: str,
        pose: Pose2D,
        radius_m: float | None = None,
        *,
        team: str = "",
        v_max_m_s: float | None = None,
        omega_max_rad_s: float | None = None,
    ) -> None:
        """Put a robot into the world. With physics, its speed limits default to the physics
        config's; `v_max_m_s` / `omega_max_rad_s` give one robot others (a faster preset)."""
        if name in self._robots:
            raise ValueError(f"robot {name!r} is already in the world")
        r = self.geometry.robot_radius_m if radius_m is None else radius_m
        self._robots[name] = Body(name, pose, r, team)
        self.revision += 1
        if self.physics is not None:
            self.physics.add_robot(name, pose, r, team, v_max_m_s, omega_max_rad_s)

    def remove_robot(self, name: str) -> None:
        self._robots.pop(name, None)
        self.revision += 1
        if self.physics is not None:
            self.physics.remove_robot(name)

    def robot(self, name: str) -> Body:
        return self._robots[name]

    def set_robot_pose(self, name: str, pose: Pose2D) -> None:
        """Place a robot at `pose` (with physics: at rest there, its setpoint kept)."""
        self._robots[name] = dataclasses.replace(self._robots[name], pose=pose, v_m_s=0.0)
        self.revision += 1
        if self.physics is not None:
            self.physics.place_robot(name, pose)

    def robots(self) -> tuple[Body, ...]:
        return tuple(self._robots.values())

    @property
    def ball(self) -> Point:
        return self._ball

    @ball.setter
    def ball(self, p: Point) -> None:
        """Place the ball at `p`, at rest."""
        self._ball = p
        self.revision += 1
        if self.physics is not None:
            self.physics.place_ball(p)

    def snapshot(self) -> WorldSnapshot:
        if self.physics is None:
            return WorldSnapshot(self.robots(), self._ball, self.geometry.ball_radius_m)
        ph = self.physics
        return WorldSnapshot(
            self.robots(),
            self._ball,
            self.geometry.ball_radius_m,
            ph.time_s,
            ph.ball_velocity(),
            ph.touching_ball(),
        )

    # -- dynamics (worlds built with a PhysicsConfig) ------------------------------------------

    def _dynamics(self) -> Physics:
        if self.physics is None:
            raise PhysicsError("this world has no physics (build it with a PhysicsConfig)")
        return self.physics

    @property
    def time_s(self) -> float:
        """The world's clock: substeps taken times the substep (0 without physics)."""
        return 0.0 if self.physics is None else self.physics.time_s

    def set_command(self, name: str, v_m_s: float, omega_rad_s: float) -> None:
        """Robot `name`'s velocity setpoint (forward m/s, counter-clockwise rad/s), clamped to
        its limits and held until the next command; reached at its acceleration limits."""
        self._dynamics().set_command(name, v_m_s, omega_rad_s)

    def halt(self) -> None:
        """Every robot's setpoint to zero at once."""
        self._dynamics().halt_all()

    def kick(self, name: str) -> bool:
        """Pulse robot `name`'s kicker; True when it hit the ball."""
        return self._dynamics().kick(name)

    def set_flippers(self, name: str, *, closed: bool) -> None:
        """Robot `name`'s flippers from now on as commanded (not closing by themselves)."""
        self._dynamics().set_flippers(name, closed=closed)

    def ball_in_kick_zone(self, name: str) -> bool:
        return self._dynamics().ball_in_kick_zone(name)

    def drain_ball_events(self) -> tuple[BallTouch | Kick, ...]:
        """The ball touches and kicks since the last call (for match statistics)."""
        return self._dynamics().drain_events()

    def step(self, dt_s: float) -> None:
        """Advance the physics by `dt_s` (in whole substeps) and read the poses back."""
        ph = self._dynamics()
        if ph.step(dt_s) == 0:
            return
        for name, body in self._robots.items():
            pose, v_m_s = ph.robot_state(name)
            self._robots[name] = Body(name, pose, body.radius_m, body.team, v_m_s)
        self._ball = ph.ball_position()
        self.revision += 1

    # -- queries -------------------------------------------------------------------------------

    def inside_walls(self, p: Point, margin_m: float = 0.0) -> bool:
        """Whether a point is on the playing area (goal boxes included) with `margin_m` to spare."""
        g = self.geometry
        hl, hw = g.half_length_m, g.half_width_m
        if abs(p.y_m) <= hw - margin_m and abs(p.x_m) <= hl - margin_m:
            return True
        in_goal_mouth = abs(p.y_m) <= g.goal_width_m / 2.0 - margin_m
        return in_goal_mouth and abs(p.x_m) <= hl + g.goal_depth_m - margin_m

    def disc_is_free(self, centre: Point, radius_m: float, ignore: str | None = None) -> bool:
        """Whether a disc overlaps no wall, goal and robot (other than `ignore`)."""
        if not self.inside_walls(centre):
            return False
        c = np.array([centre.x_m, centre.y_m])
        t = np.clip(
            np.einsum("ij,ij->i", c - self._seg_start, self._seg_dir)
            / np.einsum("ij,ij->i", self._seg_dir, self._seg_dir),
            0.0,
            1.0,
        )
        nearest = self._seg_start + t[:, None] * self._seg_dir
        if np.min(np.hypot(*(nearest - c).T)) < radius_m:
            return False
        return all(
            b.name == ignore or b.pose.point.distance_to(centre) >= b.radius_m + radius_m
            for b in self._robots.values()
        )

    def objects_within(self, centre: Point, radius_m: float) -> list[str]:
        """Names of the robots (and "ball") whose outline comes within `radius_m` of `centre`."""
        found = [
            b.name
            for b in self._robots.values()
            if b.pose.point.distance_to(centre) <= radius_m + b.radius_m
        ]
        if self.ball.distance_to(centre) <= radius_m + self.geometry.ball_radius_m:
            found.append("ball")
        return found

    def cast_rays(
        self,
        origin: Point,
        angles_rad: FloatArray,
        max_range_m: float,
        *,
        ignore: str | None = None,
        include_ball: bool = True,
    ) -> RayHits:
        """Cast rays from `origin` in field-frame directions `angles_rad`.

        Walls and goals are vertical segments, robots and the ball are discs (the ball's
        equator is assumed to be at the sensor's height). `ignore` names a robot the rays start
        inside (the sensor's own body).
        """
        angles = np.ascontiguousarray(angles_rad, dtype=np.float64)
        d = self._disc_table()
        keep = [i for i, name in enumerate(d.names) if name != ignore]
        if include_ball:
            keep.append(len(d.names))  # the ball, last
        rows = np.array(keep, dtype=np.intp)
        # One compiled pass (csfd.sim._raycast): the laser simulators cast ~40 scans a second.
        best, kind, body = cast_kernel(
            float(origin.x_m), float(origin.y_m), angles,
            self._seg_start, self._seg_dir, self._seg_kind,
            d.centres[rows], d.radii[rows], d.kinds[rows], d.indices[rows],
            float(max_range_m),
        )  # fmt: skip
        return RayHits(best, kind, body)

    def _disc_table(self) -> _Discs:
        """Every robot, then the ball, as the ray cast's discs, for this revision."""
        d = self._discs
        if d is not None and d.revision == self.revision:
            return d
        bodies = list(self._robots.values())
        ball = self._ball
        xy = [(b.pose.x_m, b.pose.y_m) for b in bodies] + [(ball.x_m, ball.y_m)]
        d = self._discs = _Discs(
            self.revision,
            tuple(b.name for b in bodies),
            np.array(xy, dtype=np.float64).reshape(-1, 2),
            np.array([*(b.radius_m for b in bodies), self.geometry.ball_radius_m]),
            np.array([HitKind.ROBOT] * len(bodies) + [HitKind.BALL], dtype=np.int8),
            np.array([*range(len(bodies)), -1], dtype=np.int16),
        )
        return d


@dataclass(frozen=True, slots=True)
class _Discs:
    """The ray cast's discs of one World revision: the robots in order, then the ball."""

    revision: int
    names: tuple[str, ...]  # the robots'
    centres: FloatArray
    radii: FloatArray
    kinds: npt.NDArray[np.int8]
    indices: npt.NDArray[np.int16]  # the robot's index; -1 for the ball


def heading_rays(pose: Pose2D, relative_angles_rad: FloatArray) -> FloatArray:
    """Field-frame directions of rays given relative to a sensor's heading."""
    return np.asarray(relative_angles_rad, dtype=np.float64) + pose.theta_rad
