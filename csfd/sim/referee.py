"""The referee of a simulated match: a pure state machine fed by world snapshots.

`start_match` gives the first state; `referee_step(state, snapshot, ...)` the next one on the
world's clock; `stop` and `start` are the referee box's STOP and START. Every state is a frozen
value (phase, half, clocks, score, the team to kick off, who must keep out of the centre
circle, and the events with their times), ready to be put on teamnet as it is.

Rules (docs/world.md):
- Kick-off: the robots stand at their kick-off positions (`kickoff_poses`) for `kickoff_wait_s`,
  then play starts; the other team keeps out of the centre circle until the ball has moved.
  A team that places itself (`self_placing`: our daemons, told by the referee message) is
  first given PREPARE, until each of its robots stands within `placed_m` of a kick-off pose
  of its own and slower than `placed_speed_m_s` (or `prepare_max_s` passed: the kick-off
  goes on and the event names who was not placed); the world places the others at once.
- Goal: the whole ball over the goal line between the posts. After `goal_pause_s` the team
  that conceded kicks off.
- Dropped ball: no robot moved the ball by `stuck_move_m` for `stuck_s` of play, or it was
  pinned between two robots for `pinned_s`. Everyone halts for `drop_pause_s`; the ball lands
  on the nearest neutral spot at least `drop_clearance_m` from every robot.
- Halves of `half_s` playing time (the clock runs only in play). The teams keep their ends for
  the whole match; the second half's kick-off goes to the team that did not take the first.
- STOP halts everything at once and freezes the clocks; START resumes the interrupted phase.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from dataclasses import dataclass

from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point, Pose2D, wrap_angle
from csfd.model.referee import GamePhase, RefereeDecision, Side
from csfd.sim.match_config import KickoffConfig, RefereeConfig, Team
from csfd.sim.world import WorldSnapshot


class Phase(enum.StrEnum):
    PREPARE = "prepare"  # self-placing teams drive to their kick-off positions
    KICKOFF = "kickoff"  # placed at the kick-off positions, waiting for the whistle
    PLAYING = "playing"
    GOAL = "goal"
    DROPPED_BALL = "dropped_ball"
    HALF_TIME = "half_time"
    STOPPED = "stopped"
    FINISHED = "finished"


class EventKind(enum.StrEnum):
    KICKOFF_POSITIONS = "kickoff_positions"  # the world places robots and ball (at `spot`)
    PLACED = "placed"  # the self-placing teams stand at their kick-off positions
    KICKOFF = "kickoff"  # the whistle: play
    KICKOFF_TAKEN = "kickoff_taken"  # the ball moved: the centre circle is open
    GOAL = "goal"
    DROPPED_BALL = "dropped_ball"  # the world places the ball at `spot`
    RESUME = "resume"  # play resumes after a dropped ball
    HALF_TIME = "half_time"
    FINAL_WHISTLE = "final_whistle"
    STOP = "stop"
    START = "start"


@dataclass(frozen=True, slots=True)
class RefereeEvent:
    t_s: float  # world clock
    kind: EventKind
    team: Team | None = None  # kick-off: the kicking team; goal: the team that scored
    spot: Point | None = None  # where the ball goes (kick-off positions, dropped ball)
    detail: str = ""


@dataclass(frozen=True, slots=True)
class Score:
    us: int = 0
    them: int = 0

    def add(self, team: Team) -> Score:
        return Score(self.us + 1, self.them) if team is Team.US else Score(self.us, self.them + 1)


@dataclass(frozen=True, slots=True)
class RefereeState:
    phase: Phase
    half: int  # 1-based
    half_clock_s: float  # playing time in this half
    played_s: float  # playing time of the match so far
    score: Score
    kickoff_team: Team  # the team taking the current (or next) kick-off
    first_kickoff_team: Team
    circle_closed_to: Team | None  # this team must keep out of the centre circle now
    phase_since_s: float  # world time the phase began
    resume_phase: Phase | None  # while STOPPED: the phase START returns to
    ball_anchor: Point  # stuck detection: where the ball was last moved to ...
    ball_anchor_played_s: float  # ... at this playing time
    pinned_since_played_s: float | None
    last_t_s: float
    events: tuple[RefereeEvent, ...]  # every event of the match so far
    new_events: tuple[RefereeEvent, ...]  # the events of the last transition
    # The teams that go to their kick-off positions themselves (PREPARE); the world places
    # the others.
    self_placing: frozenset[Team] = frozenset()

    @property
    def playing(self) -> bool:
        return self.phase is Phase.PLAYING

    def message(self) -> dict[str, object]:
        """The decision as plain data (str, int, float, None, lists, maps), ready for a
        msgpack map on a referee key: what robots act on, and this step's events."""
        return {
            "phase": self.phase.value,
            "half": self.half,
            "half_clock_s": round(self.half_clock_s, 3),
            "played_s": round(self.played_s, 3),
            "score": {"us": self.score.us, "them": self.score.them},
            "kickoff_team": self.kickoff_team.value,
            "circle_closed_to": None
            if self.circle_closed_to is None
            else self.circle_closed_to.value,
            "events": [
                {
                    "t_s": round(e.t_s, 3),
                    "kind": e.kind.value,
                    "team": None if e.team is None else e.team.value,
                    "spot": None if e.spot is None else [e.spot.x_m, e.spot.y_m],
                    "detail": e.detail,
                }
                for e in self.new_events
            ],
        }


def kickoff_poses(kickoff: KickoffConfig, team: Team, kicking: bool) -> tuple[Pose2D, ...]:
    """The kick-off poses of `team` (goalkeeper first); THEM's mirror US's through the spot."""
    poses = kickoff.kicking if kicking else kickoff.defending
    if team is Team.US:
        return tuple(Pose2D(p.x_m, p.y_m, p.theta_rad) for p in poses)
    return tuple(Pose2D(-p.x_m, -p.y_m, wrap_angle(p.theta_rad + math.pi)) for p in poses)


# What each internal phase tells the robots (the referee message's phase).
_GAME_PHASE: dict[Phase, GamePhase] = {
    Phase.PREPARE: GamePhase.KICKOFF_PREPARE,
    Phase.KICKOFF: GamePhase.KICKOFF_PREPARE,  # placed: wait there for the whistle
    Phase.PLAYING: GamePhase.PLAYING,
    Phase.GOAL: GamePhase.STOPPED,
    Phase.DROPPED_BALL: GamePhase.STOPPED,
    Phase.HALF_TIME: GamePhase.HALF_TIME,
    Phase.STOPPED: GamePhase.STOPPED,
    Phase.FINISHED: GamePhase.FINISHED,
}


def referee_decision(state: RefereeState, team: Team, kickoff: KickoffConfig) -> RefereeDecision:
    """The decision as `team` hears it on its referee key (csfd.model.referee): play after
    the kick-off whistle is READY while the centre circle is still closed, the kick-off
    poses are `team`'s for the pending kick-off (world coordinates, goalkeeper first)."""
    phase = _GAME_PHASE[state.phase]
    if phase is GamePhase.PLAYING and state.circle_closed_to is not None:
        phase = GamePhase.READY
    pending = phase in (GamePhase.KICKOFF_PREPARE, GamePhase.READY) or state.phase is Phase.GOAL
    if state.phase is Phase.STOPPED and state.resume_phase in (Phase.PREPARE, Phase.KICKOFF):
        pending = True
    side = Side.US if state.kickoff_team is team else Side.THEM
    ours, theirs = state.score.us, state.score.them
    if team is Team.THEM:
        ours, theirs = theirs, ours
    return RefereeDecision(
        phase=phase,
        kickoff=side if pending else None,
        score_us=ours,
        score_them=theirs,
        half=state.half,
        half_clock_s=state.half_clock_s,
        played_s=state.played_s,
        kickoff_poses=kickoff_poses(kickoff, team, kicking=state.kickoff_team is team),
    )


def start_match(
    first_kickoff: Team, t_s: float = 0.0, self_placing: frozenset[Team] = frozenset()
) -> RefereeState:
    """The match before its first kick-off: everyone to the kick-off positions (the teams
    in `self_placing` go there themselves, in PREPARE)."""
    event = RefereeEvent(t_s, EventKind.KICKOFF_POSITIONS, first_kickoff, Point(0.0, 0.0))
    return RefereeState(
        phase=Phase.PREPARE if self_placing else Phase.KICKOFF,
        half=1,
        half_clock_s=0.0,
        played_s=0.0,
        score=Score(),
        kickoff_team=first_kickoff,
        first_kickoff_team=first_kickoff,
        circle_closed_to=first_kickoff.other,
        phase_since_s=t_s,
        resume_phase=None,
        ball_anchor=Point(0.0, 0.0),
        ball_anchor_played_s=0.0,
        pinned_since_played_s=None,
        last_t_s=t_s,
        events=(event,),
        new_events=(event,),
        self_placing=self_placing,
    )


def _emit(state: RefereeState, *events: RefereeEvent, **changes: object) -> RefereeState:
    return dataclasses.replace(
        state,
        events=state.events + events,
        new_events=events,
        **changes,  # type: ignore[arg-type]
    )


def stop(state: RefereeState, t_s: float) -> RefereeState:
    """STOP: every robot halts at once; the clocks stand until START."""
    if state.phase in (Phase.STOPPED, Phase.FINISHED):
        return dataclasses.replace(state, new_events=())
    return _emit(
        state,
        RefereeEvent(t_s, EventKind.STOP),
        phase=Phase.STOPPED,
        resume_phase=state.phase,
        last_t_s=t_s,
    )


def start(state: RefereeState, t_s: float) -> RefereeState:
    """START: back to the phase STOP interrupted; its waiting time begins again."""
    if state.phase is not Phase.STOPPED or state.resume_phase is None:
        return dataclasses.replace(state, new_events=())
    return _emit(
        state,
        RefereeEvent(t_s, EventKind.START),
        phase=state.resume_phase,
        resume_phase=None,
        phase_since_s=t_s,
        last_t_s=t_s,
    )


def goal_scored(snap: WorldSnapshot, geometry: FieldGeometry) -> Team | None:
    """The team whose goal the whole ball is in: the ball is over the line between the posts."""
    b = snap.ball
    if abs(b.y_m) >= geometry.goal_width_m / 2.0:
        return None
    over = geometry.half_length_m + snap.ball_radius_m
    if b.x_m > over:
        return Team.US  # in the goal at +x, which THEM defend
    if b.x_m < -over:
        return Team.THEM
    return None


def pinned(snap: WorldSnapshot, gap_m: float) -> bool:
    """Whether the ball touches two or more robots: in contact with their bodies or flippers
    (the physics' contacts), or with its surface within `gap_m` of their bodies."""
    touching = set(snap.touching_ball)
    for body in snap.robots:
        if body.pose.point.distance_to(snap.ball) <= body.radius_m + snap.ball_radius_m + gap_m:
            touching.add(body.name)
    return len(touching) >= 2


def drop_spot(snap: WorldSnapshot, geometry: FieldGeometry, clearance_m: float) -> Point:
    """The neutral spot (centre, quarter points) nearest the ball that is `clearance_m` from
    every robot; if none is, the spot farthest from the robots."""
    qx, qy = geometry.half_length_m / 2.0, geometry.half_width_m / 2.0
    spots = [Point(0.0, 0.0)] + [Point(sx * qx, sy * qy) for sx in (1, -1) for sy in (1, -1)]

    def room(p: Point) -> float:
        return min(
            (b.pose.point.distance_to(p) - b.radius_m - snap.ball_radius_m for b in snap.robots),
            default=math.inf,
        )

    free = [p for p in spots if room(p) >= clearance_m]
    if free:
        return min(free, key=lambda p: (p.distance_to(snap.ball), p.x_m, p.y_m))
    return max(spots, key=room)


# A robot farther than this beyond the side lines, or beyond the goals, is off the field.
OFF_FIELD_MARGIN_M = 0.5


def on_field(p: Point, geometry: FieldGeometry) -> bool:
    """Whether a robot at `p` takes part: not taken off the field (parked beside it)."""
    g, margin = geometry, OFF_FIELD_MARGIN_M
    return abs(p.x_m) <= g.half_length_m + g.goal_depth_m + margin and (
        abs(p.y_m) <= g.half_width_m + margin
    )


def unplaced(
    snap: WorldSnapshot,
    kickoff: KickoffConfig,
    state: RefereeState,
    config: RefereeConfig,
    geometry: FieldGeometry,
) -> tuple[str, ...]:
    """The robots of the self-placing teams not yet at a kick-off pose of their own team
    (each pose holds one robot) or still moving, by name with how far the nearest free pose
    is and how fast they go; () when all are placed. Robots taken off the field do not
    count."""
    out: list[str] = []
    for team in sorted(state.self_placing):
        poses = kickoff_poses(kickoff, team, kicking=team is state.kickoff_team)
        robots = [b for b in snap.team(team.value) if on_field(b.pose.point, geometry)]
        free = list(poses)
        for body in sorted(robots, key=lambda b: b.name):
            near = [p for p in free if p.point.distance_to(body.pose.point) <= config.placed_m]
            if not near or abs(body.v_m_s) > config.placed_speed_m_s:
                gap = min((p.point.distance_to(body.pose.point) for p in free), default=math.inf)
                out.append(f"{body.name} ({gap:.2f} m, {abs(body.v_m_s):.2f} m/s)")
                continue
            free.remove(min(near, key=lambda p: p.point.distance_to(body.pose.point)))
    return tuple(out)


def referee_step(
    state: RefereeState,
    snap: WorldSnapshot,
    config: RefereeConfig,
    geometry: FieldGeometry,
    kickoff: KickoffConfig | None = None,
) -> RefereeState:
    """The referee's state after seeing `snap` (taken at world time `snap.time_s`);
    `kickoff` (the poses) is needed only with self-placing teams."""
    t = snap.time_s
    dt = max(t - state.last_t_s, 0.0)
    s = dataclasses.replace(state, last_t_s=t, new_events=())
    waited = t - s.phase_since_s
    if s.phase is Phase.PREPARE:
        if kickoff is None:
            raise ValueError("a referee with self-placing teams needs the kick-off poses")
        late = unplaced(snap, kickoff, s, config, geometry)
        if late and waited < config.prepare_max_s:
            return s
        detail = f"not placed: {', '.join(late)}" if late else ""
        return _emit(
            s, RefereeEvent(t, EventKind.PLACED, s.kickoff_team, detail=detail),
            phase=Phase.KICKOFF, phase_since_s=t,
        )  # fmt: skip
    if s.phase is Phase.KICKOFF and waited >= config.kickoff_wait_s:
        return _play_on(s, snap, RefereeEvent(t, EventKind.KICKOFF, s.kickoff_team))
    if s.phase is Phase.GOAL and waited >= config.goal_pause_s:
        return _kickoff_positions(s, t, s.kickoff_team)
    if s.phase is Phase.DROPPED_BALL and waited >= config.drop_pause_s:
        return _play_on(s, snap, RefereeEvent(t, EventKind.RESUME))
    if s.phase is Phase.HALF_TIME and waited >= config.half_time_s:
        second = s.half % 2 == 1  # the half about to start is an even one
        team = s.first_kickoff_team.other if second else s.first_kickoff_team
        return _kickoff_positions(
            dataclasses.replace(s, half=s.half + 1, half_clock_s=0.0), t, team
        )
    if s.phase is not Phase.PLAYING:
        return s
    return _play(s, snap, dt, config, geometry)


def _play_on(s: RefereeState, snap: WorldSnapshot, event: RefereeEvent) -> RefereeState:
    """Play (re)starts: the stuck and pinned clocks start afresh from the ball's spot."""
    return _emit(
        s,
        event,
        phase=Phase.PLAYING,
        phase_since_s=event.t_s,
        ball_anchor=snap.ball,
        ball_anchor_played_s=s.played_s,
        pinned_since_played_s=None,
    )


def _kickoff_positions(s: RefereeState, t: float, team: Team) -> RefereeState:
    return _emit(
        s,
        RefereeEvent(t, EventKind.KICKOFF_POSITIONS, team, Point(0.0, 0.0)),
        phase=Phase.PREPARE if s.self_placing else Phase.KICKOFF,
        phase_since_s=t,
        kickoff_team=team,
        circle_closed_to=team.other,
    )


def _play(
    s: RefereeState, snap: WorldSnapshot, dt: float, config: RefereeConfig, g: FieldGeometry
) -> RefereeState:
    t = snap.time_s
    s = dataclasses.replace(s, half_clock_s=s.half_clock_s + dt, played_s=s.played_s + dt)
    scorer = goal_scored(snap, g)
    if scorer is not None:
        score = s.score.add(scorer)
        return _emit(
            s,
            RefereeEvent(t, EventKind.GOAL, scorer, detail=f"{score.us}:{score.them}"),
            phase=Phase.GOAL,
            phase_since_s=t,
            score=score,
            kickoff_team=scorer.other,
            circle_closed_to=None,
        )
    if s.half_clock_s >= config.half_s - 1e-9:
        if s.half < config.halves:
            return _emit(
                s,
                RefereeEvent(t, EventKind.HALF_TIME, detail=f"half {s.half}"),
                phase=Phase.HALF_TIME,
                phase_since_s=t,
                circle_closed_to=None,
            )
        return _emit(
            s,
            RefereeEvent(t, EventKind.FINAL_WHISTLE, detail=f"{s.score.us}:{s.score.them}"),
            phase=Phase.FINISHED,
            phase_since_s=t,
            circle_closed_to=None,
        )
    events: list[RefereeEvent] = []
    if s.circle_closed_to is not None and snap.ball.distance_to(Point(0.0, 0.0)) > (
        config.kickoff_taken_m
    ):
        events.append(RefereeEvent(t, EventKind.KICKOFF_TAKEN, s.kickoff_team))
        s = dataclasses.replace(s, circle_closed_to=None)
    if snap.ball.distance_to(s.ball_anchor) > config.stuck_move_m:
        s = dataclasses.replace(s, ball_anchor=snap.ball, ball_anchor_played_s=s.played_s)
    if pinned(snap, config.pinned_gap_m):
        if s.pinned_since_played_s is None:
            s = dataclasses.replace(s, pinned_since_played_s=s.played_s)
    elif s.pinned_since_played_s is not None:
        s = dataclasses.replace(s, pinned_since_played_s=None)
    why = ""
    if s.played_s - s.ball_anchor_played_s >= config.stuck_s - 1e-9:
        why = f"ball not moved for {config.stuck_s:g} s"
    elif (
        s.pinned_since_played_s is not None
        and s.played_s - s.pinned_since_played_s >= config.pinned_s - 1e-9
    ):
        why = f"ball pinned between robots for {config.pinned_s:g} s"
    if why:
        spot = drop_spot(snap, g, config.drop_clearance_m)
        events.append(RefereeEvent(t, EventKind.DROPPED_BALL, spot=spot, detail=why))
        return _emit(
            s,
            *events,
            phase=Phase.DROPPED_BALL,
            phase_since_s=t,
            circle_closed_to=None,
            pinned_since_played_s=None,
        )
    if events:
        return _emit(s, *events)
    return s
