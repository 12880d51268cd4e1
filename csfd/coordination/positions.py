"""Target positions of the field roles from potential fields (paper section 5.1, figures 7-9).

Each role's field is a cost over a grid of cells covering the field inside the walls (lower
is more desirable); the role's target is the cell of least cost. The paper gives the terms
but no formulas; the shapes below are ours (docs/coordination.md):

- active: at least `active_clearance_m` from other players, at the optimum distance to the
  ball, at an angle around the ball interpolated by the ball's x between a defensive variant
  (between the ball and our goal) and an offensive one (the ball between the player and the
  opponent goal);
- strategic: behind the ball and the active position, inside an x band of our half,
  close to the horizontal centre line, repelled explicitly only by the active player;
- support: away from all other players, at a set distance to the ball, attracted in defence
  to a point behind and aside the active player and in offence to a point near the opponent
  goal on the far side of the ball.

Every field gets a persistence bonus at the current position of the role's holder and at the
role's previous target, so that
the holder does not chase small changes. Situation in, grids and targets out: the numpy
functions here are the reference, csfd.coordination._fields the compiled kernels the match
runs (`role_fields`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from csfd.coordination import _fields
from csfd.coordination.params import CoordinationConfig
from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point, Pose2D, wrap_angle
from csfd.model.roles import FIELD_ROLES, Role

FloatArray = npt.NDArray[np.float64]

# exp() arguments are clipped here: the repulsion inside a player stays large but finite.
_MAX_EXPONENT = 30.0


@dataclass(frozen=True, slots=True)
class Situation:
    """What the potential fields look at, from one robot's perspective.

    `teammates` are our other players (field players and goalkeeper) other than `me`;
    `holders` where the current holder
    of each field role is (me included), as far as this robot knows.
    """

    me: Pose2D
    ball: Point
    teammates: tuple[Point, ...]
    opponents: tuple[Point, ...]
    holders: dict[Role, Point]
    # The role targets this robot chose in the previous cycle.
    previous: dict[Role, Point] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class RoleField:
    """One role's potential field: cost[i, j] at (xs[j], ys[i]), and the chosen target."""

    role: Role
    xs: FloatArray
    ys: FloatArray
    cost: FloatArray
    target: Point


def offensiveness(ball_x_m: float, config: CoordinationConfig) -> float:
    """0 in fully defensive play, 1 in fully offensive play, linear in the ball's x between."""
    span = config.offence_ball_x_m - config.defence_ball_x_m
    return min(1.0, max(0.0, (ball_x_m - config.defence_ball_x_m) / span))


def reach_tolerance_m(angle_rad: float, config: CoordinationConfig) -> float:
    """How close a robot must get to a position, given its heading's angle to it: small when
    it heads straight at it, large when it faces away (paper 5.1)."""
    share = min(1.0, abs(wrap_angle(angle_rad)) / math.pi)
    return config.tolerance_min_m + share * (config.tolerance_max_m - config.tolerance_min_m)


def grid_axes(config: CoordinationConfig, field: FieldGeometry) -> tuple[FloatArray, FloatArray]:
    """Cell centres along x and y, covering the field inside the wall margin."""
    hx = field.half_length_m - config.wall_margin_m
    hy = field.half_width_m - config.wall_margin_m
    nx = max(2, int(round(2.0 * hx / config.grid_cell_m)) + 1)
    ny = max(2, int(round(2.0 * hy / config.grid_cell_m)) + 1)
    return np.linspace(-hx, hx, nx), np.linspace(-hy, hy, ny)


def _repulsion(
    gx: FloatArray,
    gy: FloatArray,
    others: tuple[Point, ...],
    clearance_m: float,
    config: CoordinationConfig,
) -> FloatArray:
    cost = np.zeros_like(gx)
    for o in others:
        d = np.hypot(gx - o.x_m, gy - o.y_m)
        arg = np.minimum((clearance_m - d) / config.repulsion_length_m, _MAX_EXPONENT)
        cost += config.repulsion_gain * np.exp(arg)
    return cost


def _others(s: Situation, role: Role) -> tuple[Point, ...]:
    """The players a role's position keeps away from: all but the role's own holder (who
    is meant to stand there)."""
    holder = s.holders.get(role)
    mates = tuple(p for p in s.teammates if p != holder)
    return mates + s.opponents


def _persistence(
    gx: FloatArray, gy: FloatArray, s: Situation, role: Role, config: CoordinationConfig
) -> FloatArray:
    """The persistence value: a bonus at the role holder's current position and at the
    role's previous target, so that neither the holder nor the target jumps between two
    nearly equal minima when the inputs change a little."""
    cost = np.zeros_like(gx)
    if config.persistence_gain == 0.0:
        return cost
    for p in (s.holders.get(role), s.previous.get(role)):
        if p is not None:
            d2 = (gx - p.x_m) ** 2 + (gy - p.y_m) ** 2
            cost -= config.persistence_gain * np.exp(-d2 / (2.0 * config.persistence_radius_m**2))
    return cost


def _unit(dx: float, dy: float, fallback: tuple[float, float]) -> tuple[float, float]:
    n = math.hypot(dx, dy)
    if n < 1e-9:
        return fallback
    return dx / n, dy / n


def active_direction_rad(ball: Point, config: CoordinationConfig, field: FieldGeometry) -> float:
    """Direction from the ball to the ideal active position: interpolated between "between
    the ball and our goal" (defensive) and "ball between player and opponent goal" (offensive)."""
    own_goal = (-field.half_length_m, 0.0)
    opp_goal = (field.half_length_m, 0.0)
    d_def = _unit(own_goal[0] - ball.x_m, own_goal[1] - ball.y_m, (-1.0, 0.0))
    d_off = _unit(ball.x_m - opp_goal[0], ball.y_m - opp_goal[1], (-1.0, 0.0))
    a_def = math.atan2(d_def[1], d_def[0])
    a_off = math.atan2(d_off[1], d_off[0])
    w = offensiveness(ball.x_m, config)
    return wrap_angle(a_def + w * wrap_angle(a_off - a_def))


def active_cost(
    gx: FloatArray,
    gy: FloatArray,
    s: Situation,
    config: CoordinationConfig,
    field: FieldGeometry,
) -> FloatArray:
    r = np.hypot(gx - s.ball.x_m, gy - s.ball.y_m)
    phi = np.arctan2(gy - s.ball.y_m, gx - s.ball.x_m)
    want = active_direction_rad(s.ball, config, field)
    cost = config.active_distance_gain * (r - config.active_ball_distance_m) ** 2
    cost += config.active_angle_gain * (1.0 - np.cos(phi - want))
    others = _others(s, Role.ACTIVE)
    cost += _repulsion(gx, gy, others, config.active_clearance_m, config)
    return cost + _persistence(gx, gy, s, Role.ACTIVE, config)


def _strategic_x_pref_m(s: Situation, active_target: Point, config: CoordinationConfig) -> float:
    hindmost = min(s.ball.x_m, active_target.x_m)
    return min(
        config.strategic_max_x_m,
        max(config.strategic_min_x_m, hindmost - config.strategic_behind_m),
    )


def strategic_cost(
    gx: FloatArray,
    gy: FloatArray,
    s: Situation,
    active_target: Point,
    config: CoordinationConfig,
) -> FloatArray:
    # "Well behind all players and the ball": behind the ball and the active position. Not
    # behind the robots themselves: that would make the position depend on who holds which
    # role, and a swap could make itself look bad (a limit cycle, found by the property
    # tests); the supporter's position depends on the active one, which is near the ball.
    x_pref = _strategic_x_pref_m(s, active_target, config)
    cost = config.strategic_x_gain * (gx - x_pref) ** 2 + config.strategic_y_gain * gy**2
    # The active player is taken to be at the active position (see support_points).
    cost += _repulsion(gx, gy, (active_target,), config.strategic_clearance_m, config)
    return cost + _persistence(gx, gy, s, Role.STRATEGIC, config)


# Within this distance of the centre line a side (+1 left, -1 right) blends linearly.
_SIDE_BLEND_M = 0.5


def _side(y_m: float) -> float:
    return max(-1.0, min(1.0, y_m / _SIDE_BLEND_M))


def support_points(
    s: Situation, active_target: Point, config: CoordinationConfig, field: FieldGeometry
) -> tuple[Point, Point]:
    """The defensive (behind and aside the active player) and offensive (near the opponent
    goal, on the far side of the ball) attraction points of the support field."""
    # The active player is taken to be at the active position, not at the holder's pose:
    # positions that depend on who holds which role let a swap make itself look bad (a
    # limit cycle of swaps, found by the property tests); the active player is near its
    # target anyway (paper: 973 mm on average).
    active = active_target
    # Towards the open side of the field, and on the far side of the ball: blended through
    # the centre line, so that noise around y = 0 does not flip the point to the other wing.
    side = -_side(active.y_m)
    defence = Point(
        active.x_m - config.support_behind_m, active.y_m + side * config.support_aside_m
    )
    far = -_side(s.ball.y_m)
    offence = Point(
        field.half_length_m - config.support_offence_goal_distance_m,
        far * config.support_offence_y_m,
    )
    return defence, offence


def support_cost(
    gx: FloatArray,
    gy: FloatArray,
    s: Situation,
    active_target: Point,
    config: CoordinationConfig,
    field: FieldGeometry,
) -> FloatArray:
    defence, offence = support_points(s, active_target, config, field)
    w = offensiveness(s.ball.x_m, config)
    d_def = (gx - defence.x_m) ** 2 + (gy - defence.y_m) ** 2
    d_off = (gx - offence.x_m) ** 2 + (gy - offence.y_m) ** 2
    cost = config.support_formation_gain * ((1.0 - w) * d_def + w * d_off)
    r = np.hypot(gx - s.ball.x_m, gy - s.ball.y_m)
    cost += config.support_distance_gain * (r - config.support_ball_distance_m) ** 2
    cost += _repulsion(gx, gy, _others(s, Role.SUPPORT), config.support_clearance_m, config)
    return cost + _persistence(gx, gy, s, Role.SUPPORT, config)


def _argmin(xs: FloatArray, ys: FloatArray, cost: FloatArray) -> Point:
    i, j = np.unravel_index(int(np.argmin(cost)), cost.shape)
    return Point(float(xs[j]), float(ys[i]))


def _xy(points: tuple[Point | None, ...]) -> FloatArray:
    """Points as an (n, 2) array for the kernels (None left out)."""
    out = np.array([(p.x_m, p.y_m) for p in points if p is not None], dtype=np.float64)
    return out.reshape(-1, 2)


def _persist_xy(s: Situation, role: Role) -> FloatArray:
    return _xy((s.holders.get(role), s.previous.get(role)))


@dataclass(frozen=True, slots=True)
class _Players:
    """The players the active and support fields repel from, for the kernels: all of them
    (teammates, then opponents), their decays, and which of them each role's field uses
    (as `_others`: all but that role's holder)."""

    xy: FloatArray
    decay: FloatArray
    use: dict[Role, npt.NDArray[np.bool_]]

    @staticmethod
    def of(s: Situation, xs: FloatArray, ys: FloatArray, length_m: float) -> _Players:
        xy = _xy(s.teammates + s.opponents)
        use = {
            role: np.array(
                [p != s.holders.get(role) for p in s.teammates] + [True] * len(s.opponents),
                dtype=np.bool_,
            )
            for role in (Role.ACTIVE, Role.SUPPORT)
        }
        return _Players(xy, _fields.decays(xs, ys, xy, length_m), use)


def _shared_terms(
    cost: FloatArray,
    xs: FloatArray,
    ys: FloatArray,
    s: Situation,
    role: Role,
    players: _Players,
    clearance_m: float,
    config: CoordinationConfig,
) -> FloatArray:
    """A field's role terms plus the repulsion from its players and its persistence bonus."""
    c = config
    _fields.add_repulsion(
        cost, xs, ys, players.xy, players.decay, players.use[role], clearance_m,
        c.repulsion_gain, c.repulsion_length_m,
    )  # fmt: skip
    _fields.add_persistence(
        cost, xs, ys, _persist_xy(s, role), c.persistence_gain, c.persistence_radius_m
    )
    return cost


def _compiled_active(
    xs: FloatArray,
    ys: FloatArray,
    s: Situation,
    players: _Players,
    config: CoordinationConfig,
    field: FieldGeometry,
) -> FloatArray:
    c = config
    cost = _fields.active_terms(
        xs, ys, s.ball.x_m, s.ball.y_m, active_direction_rad(s.ball, c, field),
        c.active_distance_gain, c.active_ball_distance_m, c.active_angle_gain,
    )  # fmt: skip
    return _shared_terms(cost, xs, ys, s, Role.ACTIVE, players, c.active_clearance_m, c)


def _compiled_strategic(
    xs: FloatArray, ys: FloatArray, s: Situation, active_target: Point, config: CoordinationConfig
) -> FloatArray:
    c = config
    cost = _fields.strategic_terms(
        xs, ys, _strategic_x_pref_m(s, active_target, c), c.strategic_x_gain,
        c.strategic_y_gain,
    )  # fmt: skip
    # Repelled by the active player only, taken to be at the active position.
    active = _xy((active_target,))
    decay = _fields.decays(xs, ys, active, c.repulsion_length_m)
    players = _Players(active, decay, {Role.STRATEGIC: np.ones(1, dtype=np.bool_)})
    return _shared_terms(cost, xs, ys, s, Role.STRATEGIC, players, c.strategic_clearance_m, c)


def _compiled_support(
    xs: FloatArray,
    ys: FloatArray,
    s: Situation,
    players: _Players,
    active_target: Point,
    config: CoordinationConfig,
    field: FieldGeometry,
) -> FloatArray:
    c = config
    defence, offence = support_points(s, active_target, c, field)
    cost = _fields.support_terms(
        xs, ys, offensiveness(s.ball.x_m, c), defence.x_m, defence.y_m, offence.x_m,
        offence.y_m, c.support_formation_gain, s.ball.x_m, s.ball.y_m,
        c.support_distance_gain, c.support_ball_distance_m,
    )  # fmt: skip
    return _shared_terms(cost, xs, ys, s, Role.SUPPORT, players, c.support_clearance_m, c)


def role_fields(
    s: Situation, config: CoordinationConfig, field: FieldGeometry, reference: bool = False
) -> dict[Role, RoleField]:
    """The potential fields and target positions of the three field roles.

    The costs come from the compiled kernels (csfd.coordination._fields); `reference`: from
    the numpy functions above instead, which the kernels are held to."""
    xs, ys = grid_axes(config, field)
    if reference:
        gx, gy = np.meshgrid(xs, ys)
        a = active_cost(gx, gy, s, config, field)
        active_target = _argmin(xs, ys, a)
        st = strategic_cost(gx, gy, s, active_target, config)
        su = support_cost(gx, gy, s, active_target, config, field)
    else:
        players = _Players.of(s, xs, ys, config.repulsion_length_m)
        a = _compiled_active(xs, ys, s, players, config, field)
        active_target = _argmin(xs, ys, a)
        st = _compiled_strategic(xs, ys, s, active_target, config)
        su = _compiled_support(xs, ys, s, players, active_target, config, field)
    out: dict[Role, RoleField] = {}
    for role, cost in zip(FIELD_ROLES, (a, st, su), strict=True):
        out[role] = RoleField(role, xs, ys, cost, _argmin(xs, ys, cost))
    return out


def warm_up() -> None:
    """Load (or on a cold cache, compile) the role fields' kernels before the first cycle."""
    _fields.warm_up()


def goalkeeper_target(ball: Point, config: CoordinationConfig, field: FieldGeometry) -> Pose2D:
    """On our goal line, between the posts, moved with the ball's y, facing the ball."""
    x = -field.half_length_m + config.goalkeeper_line_offset_m
    post = field.goal_width_m / 2.0 - field.robot_radius_m
    y = min(post, max(-post, ball.y_m))
    return Pose2D(x, y, math.atan2(ball.y_m - y, ball.x_m - x))
