"""The world model of one cycle: own pose, the team's ball, teammates and the other players.

The ball is the team's (csfd.modeling.fusion): our own filter's estimate fused with the
teammates' own sightings, so a robot that does not see the ball still knows it and one
robot's wrong ball is outvoted. The players: what our laser saw (with its short memory of
players out of view, csfd.modeling.obstacles) plus the team's tracks (csfd.modeling.tracking
over our detections and every teammate's reported ones) where our laser has nothing. A
player where a team member reports itself is that member: it is tagged with the member's
name, so that the planner can use the fresher of the two (the laser's is of this cycle,
the teammate's self-report up to its staleness limit old).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from csfd.model.world import (
    BallEstimate,
    Observation,
    ObstacleEstimate,
    PoseEstimate,
    TeammateState,
    WorldModel,
)
from csfd.modeling import _disc_fit, _tracking_kernels, fusion, tracking
from csfd.modeling.ball import BallTrack

# A laser obstacle this close to a teammate's reported pose is that teammate.
TEAMMATE_MATCH_M = 0.5
# A team track this close to one of our own obstacles is that obstacle (ours is fresher).
SAME_PLAYER_M = 0.5
# A player only the team's tracks hold goes into our world model once this many robots saw it.
CORROBORATING_ROBOTS = 2
# Players seen by a robot whose pose is less certain than this (1-sigma) are not tracked.
REPORT_POSE_SIGMA_M = 0.15
# At most this many players go into our observation (the nearest): 4 v 4 leaves 7 others,
# and it keeps the largest observation message under 600 bytes (tests/teamnet).
PUBLISHED_PLAYERS = 10


def warm_up() -> None:
    """Load (or on a cold cache, compile) the world model's kernels (the tracker's Kalman
    steps, the obstacle disc fit) before the first cycle needs them."""
    _disc_fit.warm_up()
    _tracking_kernels.warm_up()


def tag_teammates(
    obstacles: Sequence[ObstacleEstimate], teammates: Sequence[TeammateState]
) -> tuple[ObstacleEstimate, ...]:
    """The obstacles, each near a teammate's reported pose tagged with the nearest one's name."""
    tagged = []
    for o in obstacles:
        mate = min(teammates, key=lambda t: t.pose.pose.point.distance_to(o.position),
                   default=None)  # fmt: skip
        if mate is not None and mate.pose.pose.point.distance_to(o.position) < TEAMMATE_MATCH_M:
            o = ObstacleEstimate(o.position, o.radius_m, o.sigma_m, o.stamp_s, mate.name)
        tagged.append(o)
    return tuple(tagged)


def own_observation(
    me: str,
    pose: PoseEstimate,
    track: BallTrack,
    detections: Sequence[ObstacleEstimate],
    now_s: float,
) -> Observation:
    """What this robot publishes: only what it sensed itself (its pose, its own camera's
    ball while it sees it, this scan's players, the PUBLISHED_PLAYERS nearest), never the
    team's ball or tracks, so nothing echoes around the team. The players go untagged:
    every receiver tells teammates from opponents by the poses it hears itself
    (csfd.modeling.tracking), and a name per row would cost up to 33 bytes."""
    here = pose.pose.point
    nearest = sorted(detections, key=lambda o: o.position.distance_to(here))[:PUBLISHED_PLAYERS]
    own = tuple(ObstacleEstimate(o.position, o.radius_m, o.sigma_m, o.stamp_s) for o in nearest)
    return Observation(me, pose, track.own_sighting(now_s), own, now_s)


@dataclass(frozen=True, slots=True)
class TeamView:
    """What the world step adds to the world model, for status and the next cycle."""

    tracks: tracking.Tracks = tracking.Tracks()
    ball: fusion.FusedBall | None = None
    own_ball: BallEstimate | None = None  # our own camera's filter
    players: tuple[ObstacleEstimate, ...] = ()  # the team's tracks, labelled
    stamp_s: float = 0.0  # the cycle's

    def status(self) -> dict[str, Any]:
        """The ball estimates with their uncertainty, velocity and the age of the newest
        sighting in them, and the team's player tracks, as JSON-like data (`csfd status`)."""
        fused, now_s = self.ball, self.stamp_s
        return {
            "own": ball_dict(self.own_ball, now_s),
            "fused": None if fused is None else ball_dict(fused.ball, now_s),
            "used": [] if fused is None else list(fused.used),
            "rejected": [] if fused is None else list(fused.rejected),
            "opponents_tracked": sum(p.teammate is None for p in self.players),
            "teammates_tracked": sum(p.teammate is not None for p in self.players),
        }


def ball_dict(b: BallEstimate | None, now_s: float) -> dict[str, float] | None:
    """A ball estimate for status: position, velocity, 1-sigma and the sighting's age."""
    if b is None:
        return None
    return {
        "x_m": round(b.position.x_m, 3),
        "y_m": round(b.position.y_m, 3),
        "vx_m_s": round(b.vx_m_s, 2),
        "vy_m_s": round(b.vy_m_s, 2),
        "sigma_m": round(b.sigma_m, 3),
        "age_s": round(now_s - b.stamp_s, 3),
    }


def step(
    me: str,
    pose: PoseEstimate,
    own_ball: BallEstimate | None,
    teammates: Sequence[TeammateState],
    obstacles: Sequence[ObstacleEstimate],
    now_s: float,
    *,
    reports: Sequence[Observation] = (),
    detections: Sequence[ObstacleEstimate] = (),
    tracks: tracking.Tracks | None = None,
    flights: Mapping[str, fusion.Flight] | None = None,
) -> tuple[WorldModel, TeamView]:
    """Assemble the world model; the inputs are already filtered by their age limits.

    `own_ball`: our own filter's estimate at now; `obstacles`: our laser's (with memory);
    `reports`: the teammates' fresh observations (stamps on our clock); `detections`: our
    laser's obstacles of this cycle's scan; `tracks`: the player tracker's memory;
    `flights`: each teammate's measured message latency (the stated one without)."""
    balls = [(r.robot, r.ball) for r in reports if r.ball is not None]
    fused = fusion.step(me, own_ball, balls, now_s, flights=flights)
    members = [(me, pose), *((t.name, t.pose) for t in teammates)]
    # A robot unsure where it stands puts its laser's returns in the wrong places (walls
    # become players): its detections are left out, ours too.
    sources = [(me, pose, detections), *((r.robot, r.pose, r.obstacles) for r in reports)]
    batches = [(name, dets) for name, p, dets in sources if p.sigma_xy_m <= REPORT_POSE_SIGMA_M]
    tracks = tracking.track(tracks or tracking.Tracks(), batches, now_s)
    labelled = tracking.labelled_with_sources(tracks, members, now_s)
    players = tuple(p for p, _ in labelled)
    ours = tag_teammates(obstacles, teammates)
    # The team's tracks where our laser has nothing: players we cannot see ourselves, where
    # two robots saw them (one robot that is wrong about its pose, and sure of it, sees
    # everybody shifted: its ghosts must not block our paths). Our own body (a teammate's
    # laser sees us) is never an obstacle to us.
    seconded = [p for p, sources in labelled if sources >= CORROBORATING_ROBOTS]
    extra = tuple(
        p
        for p in seconded
        if p.teammate != me
        and all(p.position.distance_to(o.position) >= SAME_PLAYER_M for o in ours)
    )
    ball = None if fused is None else fused.ball
    model = WorldModel(me, pose, ball, tuple(teammates), ours + extra, now_s)
    return model, TeamView(tracks, fused, own_ball, players, now_s)
