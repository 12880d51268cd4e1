"""The view's scene, pure: records (the field, the robots, the balls, the ground truth) ->
entities (-> a `foxglove.SceneUpdate`: csfd.view.foxglove_scene).

The entities are our own frozen values, one to one with Foxglove's `SceneEntity` and its
primitives (`Box` a CubePrimitive, `Disc` a CylinderPrimitive or, `sphere=True`, a
SpherePrimitive, `Polyline` a LinePrimitive, `Arrow` an ArrowPrimitive, `Label` a
TextPrimitive): the foxglove-sdk's message classes can be built but not read back, and the
figure of the scene (csfd.plotting.view) draws these same values. All coordinates are in
the frame `field` (`FIELD_FRAME`): metres, origin at the centre spot, +x towards the
opponent goal, z up.

Entity ids are stable (`field/...`, `robot/<name>`, `ball/<name>`, `ball/fused`,
`opponents/<name>`, `target/<name>`, `truth/...`, `match/state`), so each update replaces
the entities of the same id; the publisher deletes the ids that are gone (`deletions`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Final

from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point, Pose2D

FIELD_FRAME: Final = "field"

Rgba = tuple[float, float, float, float]
XY = tuple[float, float]

# Colours (r, g, b, a in [0, 1]).
FLOOR: Final[Rgba] = (0.13, 0.45, 0.2, 1.0)
LINE: Final[Rgba] = (1.0, 1.0, 1.0, 1.0)
WALL: Final[Rgba] = (0.85, 0.85, 0.85, 1.0)
GOAL_COLOURS: Final[dict[str, Rgba]] = {
    "yellow": (1.0, 0.84, 0.0, 1.0),
    "blue": (0.25, 0.41, 0.88, 1.0),
}
ROLE_COLOURS: Final[dict[str, Rgba]] = {
    "goalkeeper": (0.5, 0.5, 0.5, 1.0),
    "active": (0.84, 0.15, 0.16, 1.0),
    "strategic": (0.12, 0.47, 0.71, 1.0),
    "support": (0.17, 0.63, 0.17, 1.0),
}
NO_ROLE: Final[Rgba] = (0.1, 0.1, 0.1, 1.0)
BALL: Final[Rgba] = (1.0, 0.55, 0.0, 1.0)
TRUTH: Final[Rgba] = (1.0, 1.0, 1.0, 0.9)
OPPONENT: Final[Rgba] = (0.15, 0.15, 0.15, 1.0)
TEXT: Final[Rgba] = (1.0, 1.0, 1.0, 1.0)

ROBOT_HEIGHT_M: Final = 0.4  # a Pioneer 2 with its kicker and camera, roughly
LINE_Z_M: Final = 0.005  # lines just above the floor, so they are not hidden in it
# The uncertainty ellipse is drawn at this many standard deviations (about 86 % of a 2-D
# Gaussian's mass lies inside 2 sigma).
ELLIPSE_SIGMAS: Final = 2.0
_CIRCLE_POINTS: Final = 48


@dataclass(frozen=True, slots=True)
class Polyline:
    points: tuple[XY, ...]
    colour: Rgba
    width_m: float
    closed: bool = False
    dashed: bool = False  # drawn as segments: point pairs (a LinePrimitive line list)


@dataclass(frozen=True, slots=True)
class Box:
    centre: XY
    size_x_m: float
    size_y_m: float
    height_m: float
    colour: Rgba
    base_z_m: float = 0.0


@dataclass(frozen=True, slots=True)
class Disc:
    centre: XY
    radius_m: float
    height_m: float
    colour: Rgba
    sphere: bool = False


@dataclass(frozen=True, slots=True)
class Arrow:
    start: XY
    heading_rad: float
    length_m: float
    colour: Rgba
    z_m: float = 0.0


@dataclass(frozen=True, slots=True)
class Label:
    position: XY
    text: str
    colour: Rgba
    size_m: float = 0.22
    z_m: float = ROBOT_HEIGHT_M + 0.3


@dataclass(frozen=True, slots=True)
class Entity:
    id: str
    lines: tuple[Polyline, ...] = ()
    boxes: tuple[Box, ...] = ()
    discs: tuple[Disc, ...] = ()
    arrows: tuple[Arrow, ...] = ()
    labels: tuple[Label, ...] = ()


# -- the records the scene is made of -------------------------------------------------------


@dataclass(frozen=True, slots=True)
class RobotRecord:
    """One of our robots as its teamnet messages show it."""

    name: str
    pose: Pose2D
    # The position covariance (xx, xy, yy) in m^2; from the 1-sigma radius when the
    # observation carries no covariance.
    position_cov_m2: tuple[float, float, float]
    role: str | None = None
    skill: str | None = None
    ball: Point | None = None  # its own ball estimate
    target: Pose2D | None = None
    path: tuple[Point, ...] = ()  # its planned path, when on teamnet
    opponents: tuple[Point, ...] = ()  # what it takes for the other team (not teammates)


@dataclass(frozen=True, slots=True)
class TruthBody:
    name: str
    team: str  # "us" or "them"
    pose: Pose2D
    radius_m: float


@dataclass(frozen=True, slots=True)
class TruthRecord:
    """The simulated world's ground truth (csfd.sim.truth)."""

    t_s: float
    robots: tuple[TruthBody, ...]
    ball: Point | None


@dataclass(frozen=True, slots=True)
class TeamFrame:
    """Everything one update of the view shows (besides the field)."""

    robots: tuple[RobotRecord, ...] = ()
    fused_ball: Point | None = None
    fused_ball_sigma_m: float | None = None
    truth: TruthRecord | None = None
    match: str | None = None  # the referee's state as one line (`match_line`)


# -- geometry helpers ------------------------------------------------------------------------


def circle_points(centre: XY, radius_m: float, n: int = _CIRCLE_POINTS) -> tuple[XY, ...]:
    cx, cy = centre
    return tuple(
        (
            cx + radius_m * math.cos(2 * math.pi * i / n),
            cy + radius_m * math.sin(2 * math.pi * i / n),
        )
        for i in range(n)
    )


def ellipse_axes(cov_m2: tuple[float, float, float]) -> tuple[float, float, float]:
    """(semi-major sigma m, semi-minor sigma m, angle of the major axis rad) of a 2-D
    covariance (xx, xy, yy); negative eigenvalues (rounding) count as 0."""
    xx, xy, yy = cov_m2
    mean = (xx + yy) / 2.0
    radius = math.hypot((xx - yy) / 2.0, xy)
    major, minor = max(mean + radius, 0.0), max(mean - radius, 0.0)
    angle = 0.5 * math.atan2(2.0 * xy, xx - yy)
    return math.sqrt(major), math.sqrt(minor), angle


def ellipse_points(
    centre: XY, cov_m2: tuple[float, float, float], sigmas: float = ELLIPSE_SIGMAS
) -> tuple[XY, ...]:
    a, b, angle = ellipse_axes(cov_m2)
    ca, sa = math.cos(angle), math.sin(angle)
    cx, cy = centre
    points = []
    for i in range(_CIRCLE_POINTS):
        t = 2 * math.pi * i / _CIRCLE_POINTS
        u, v = sigmas * a * math.cos(t), sigmas * b * math.sin(t)
        points.append((cx + ca * u - sa * v, cy + sa * u + ca * v))
    return tuple(points)


def _xy(p: Point | Pose2D) -> XY:
    return (p.x_m, p.y_m)


# -- the field -------------------------------------------------------------------------------


def field_entities(fg: FieldGeometry, opponent_goal: str = "yellow") -> tuple[Entity, ...]:
    """The walled field: the floor, the walls, the lines, and both goals (the opponent goal,
    `opponent_goal`'s colour, at +x)."""
    hx, hy = fg.half_length_m, fg.half_width_m
    w = fg.line_width_m
    corners = ((-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy))
    pa_d, pa_hw = fg.penalty_area_depth_m, fg.penalty_area_width_m / 2.0
    lines = [
        Polyline(((0.0, -hy), (0.0, hy)), LINE, w),
        Polyline(circle_points((0.0, 0.0), fg.centre_circle_radius_m), LINE, w, closed=True),
    ]
    for sign in (-1.0, 1.0):
        x0, x1 = sign * hx, sign * (hx - pa_d)
        lines.append(Polyline(((x0, -pa_hw), (x1, -pa_hw), (x1, pa_hw), (x0, pa_hw)), LINE, w))
    own_goal = next(c for c in GOAL_COLOURS if c != opponent_goal)
    goals = []
    for sign, colour in ((-1.0, own_goal), (1.0, opponent_goal)):
        centre_x = sign * (hx + fg.goal_depth_m / 2.0)
        box = Box((centre_x, 0.0), fg.goal_depth_m, fg.goal_width_m, fg.goal_height_m,
                  GOAL_COLOURS.get(colour, WALL))  # fmt: skip
        goals.append(Entity(f"field/goal/{'opponent' if sign > 0 else 'own'}", boxes=(box,)))
    return (
        Entity(
            "field/floor",
            boxes=(Box((0.0, 0.0), fg.length_m, fg.width_m, 0.002, FLOOR, base_z_m=-0.002),),
        ),  # fmt: skip
        Entity("field/walls", lines=(Polyline(corners, WALL, 0.05, closed=True),)),
        Entity("field/lines", lines=tuple(lines)),
        *goals,
    )


# -- the team --------------------------------------------------------------------------------


def role_colour(role: str | None) -> Rgba:
    return ROLE_COLOURS.get(role or "", NO_ROLE)


def robot_label(r: RobotRecord) -> str:
    """`name`, then the role and the skill ("-" where unknown)."""
    return f"{r.name}\n{r.role or '-'} / {r.skill or '-'}"


def robot_entities(r: RobotRecord, fg: FieldGeometry) -> tuple[Entity, ...]:
    """The robot (disc, heading, uncertainty ellipse, label), its own ball estimate, the
    opponents it sees (rings in its colour), and its target and planned path."""
    colour = role_colour(r.role)
    at = _xy(r.pose)
    robot = Entity(
        f"robot/{r.name}",
        lines=(Polyline(ellipse_points(at, r.position_cov_m2), colour, 0.02, closed=True),),
        discs=(Disc(at, fg.robot_radius_m, ROBOT_HEIGHT_M, colour),),
        arrows=(Arrow(at, r.pose.theta_rad, fg.robot_radius_m + 0.25, TEXT, ROBOT_HEIGHT_M),),
        labels=(Label(at, robot_label(r), TEXT),),
    )
    out = [robot]
    if r.ball is not None:
        ball = _xy(r.ball)
        faint = (*BALL[:3], 0.45)
        out.append(
            Entity(
                f"ball/{r.name}",
                lines=(Polyline((at, ball), (*colour[:3], 0.6), 0.015, dashed=True),),
                discs=(Disc(ball, fg.ball_radius_m, 2 * fg.ball_radius_m, faint, sphere=True),),
            )
        )
    if r.opponents:
        rings = tuple(
            Polyline(
                circle_points(_xy(p), fg.robot_radius_m, 16), (*colour[:3], 0.7), 0.015, closed=True
            )  # fmt: skip
            for p in r.opponents
        )
        out.append(Entity(f"opponents/{r.name}", lines=rings))
    if r.target is not None or r.path:
        points = (at, *(_xy(p) for p in r.path))
        if r.target is not None:
            points = (*points, _xy(r.target))
        out.append(Entity(f"target/{r.name}", lines=(Polyline(points, colour, 0.03),)))
    return tuple(out)


def fused_ball_entity(ball: Point, sigma_m: float | None, fg: FieldGeometry) -> Entity:
    at = _xy(ball)
    lines: tuple[Polyline, ...] = ()
    if sigma_m is not None and sigma_m > 0:
        lines = (Polyline(circle_points(at, ELLIPSE_SIGMAS * sigma_m), BALL, 0.015, closed=True),)
    disc = Disc(at, fg.ball_radius_m, 2 * fg.ball_radius_m, BALL, sphere=True)
    return Entity("ball/fused", lines=lines, discs=(disc,))


def truth_entities(truth: TruthRecord, fg: FieldGeometry) -> tuple[Entity, ...]:
    """Where everything really is: our robots as white rings with a heading line and
    "<name> (true)", the other team's as dark discs, the ball as a white ring."""
    out = []
    for b in truth.robots:
        at = _xy(b.pose)
        tip = (at[0] + b.radius_m * math.cos(b.pose.theta_rad),
               at[1] + b.radius_m * math.sin(b.pose.theta_rad))  # fmt: skip
        if b.team == "us":
            ring = Polyline(circle_points(at, b.radius_m), TRUTH, 0.02, closed=True)
            heading = Polyline((at, tip), TRUTH, 0.02)
            label = Label(at, f"{b.name} (true)", TRUTH, 0.15, z_m=0.1)
            out.append(Entity(f"truth/robot/{b.name}", lines=(ring, heading), labels=(label,)))
        else:
            out.append(
                Entity(
                    f"truth/robot/{b.name}",
                    lines=(Polyline((at, tip), TRUTH, 0.02),),
                    discs=(Disc(at, b.radius_m, ROBOT_HEIGHT_M, OPPONENT),),
                    labels=(Label(at, b.name, TEXT, 0.18),),
                )
            )
    if truth.ball is not None:
        ring = Polyline(circle_points(_xy(truth.ball), 1.6 * fg.ball_radius_m), TRUTH, 0.015,
                        closed=True)  # fmt: skip
        out.append(Entity("truth/ball", lines=(ring,)))
    return tuple(out)


def match_line(phase: str, half: int, played_s: float, score_us: int, score_them: int) -> str:
    """The referee's state as the scene's scoreboard shows it."""
    score = f"us {score_us} - {score_them} them"
    return f"{phase.replace('_', ' ')}, half {half}, {played_s:.0f} s: {score}"


def match_entity(text: str, fg: FieldGeometry) -> Entity:
    """The scoreboard: `text` over the middle of the far side line."""
    return Entity("match/state", labels=(Label((0.0, fg.half_width_m + 0.35), text, TEXT, 0.3,
                                               z_m=0.2),))  # fmt: skip


def team_entities(frame: TeamFrame, fg: FieldGeometry) -> tuple[Entity, ...]:
    """Everything of one update but the field."""
    out: list[Entity] = []
    if frame.truth is not None:
        out.extend(truth_entities(frame.truth, fg))
    for r in frame.robots:
        out.extend(robot_entities(r, fg))
    if frame.fused_ball is not None:
        out.append(fused_ball_entity(frame.fused_ball, frame.fused_ball_sigma_m, fg))
    if frame.match is not None:
        out.append(match_entity(frame.match, fg))
    return tuple(out)


@dataclass(frozen=True, slots=True)
class Scene:
    """One update: the entities to show (replacing those of the same ids) and the ids to
    remove."""

    entities: tuple[Entity, ...]
    deletions: tuple[str, ...] = field(default=())


def scene(
    frame: TeamFrame, fg: FieldGeometry, opponent_goal: str = "yellow", *, with_field: bool = True
) -> Scene:
    """The whole scene of `frame` (with the field unless told)."""
    fixed = field_entities(fg, opponent_goal) if with_field else ()
    return Scene((*fixed, *team_entities(frame, fg)))


def gone(before: Iterable[str], now: Sequence[Entity]) -> tuple[str, ...]:
    """The ids shown before that `now` no longer holds (a robot that left, a lost ball),
    sorted; field entities are never gone."""
    ids = {e.id for e in now}
    return tuple(sorted(i for i in before if i not in ids and not i.startswith("field/")))
