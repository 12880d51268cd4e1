"""The parameters of the skills, the goalkeeper and the action selection (etc/behaviour.toml).

csfd.config loads the file's `[behaviour]` table into Config.behaviour. Lengths
are from the robot's centre unless a name says otherwise; the ramps of the perceptions are
(value where the proposition is fully true, value where it is fully false).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

# "skills": the skills and the action selection; "positioning": every field player drives to
# its role's target and faces the ball (the behaviour before the skills: the baseline).
BehaviourMode = Literal["skills", "positioning"]


@dataclass(frozen=True, slots=True)
class SkillParams:
    # haveBall: the ball's surface within this of the robot's front, within this bearing.
    have_ball_gap_m: float = field(metadata={"min": 0.0, "max": 0.3})
    have_ball_half_angle_rad: float = field(metadata={"min": 0.05, "max": 1.0})
    # GoToBall: the pre-grasp point, this far from the ball's centre on the line target-ball.
    behind_m: float = field(metadata={"min": 0.3, "max": 2.0})
    behind_done_m: float = field(metadata={"min": 0.01, "max": 1.0})
    behind_done_rad: float = field(metadata={"min": 0.01, "max": 1.0})
    # GetBall: the final approach's speed; it fails when the ball is this much farther away
    # than the pre-grasp point.
    get_ball_speed_m_s: float = field(metadata={"min": 0.05, "max": 1.5})
    get_ball_lost_m: float = field(metadata={"min": 0.05, "max": 1.0})
    # With the ball: the flippers keep it up to 0.8 m/s and 90 deg/s (below both).
    with_ball_speed_m_s: float = field(metadata={"min": 0.05, "max": 1.5})
    with_ball_turn_rad_s: float = field(metadata={"min": 0.1, "max": 3.0})
    turn_creep_m_s: float = field(metadata={"min": 0.0, "max": 0.3})
    turn_gain_per_s: float = field(metadata={"min": 0.1, "max": 20.0})
    # Dribble ends this far in front of the opponent goal line.
    dribble_goal_distance_m: float = field(metadata={"min": 0.5, "max": 5.0})
    # TurnAwayBall: a wall or player closer than this ahead of the front blocks the way.
    blocked_ahead_m: float = field(metadata={"min": 0.05, "max": 2.0})
    back_off_m_s: float = field(metadata={"min": 0.0, "max": 0.5})
    # ShootGoal / ShootToPos.
    shoot_range_m: float = field(metadata={"min": 0.5, "max": 9.0})
    min_gap_m: float = field(metadata={"min": 0.05, "max": 2.0})
    aim_margin_m: float = field(metadata={"min": 0.0, "max": 1.0})
    pass_aim_tolerance_rad: float = field(metadata={"min": 0.01, "max": 1.0})
    corridor_half_width_m: float = field(metadata={"min": 0.0, "max": 1.0})
    # A place (GoToPos) keeps this gap between the robot's body and every other player's:
    # the flippers reach 0.15 m beyond the body, and a place on a player had the robot
    # pushing them into it until Unstick backed it off, again and again.
    place_gap_m: float = field(metadata={"min": 0.0, "max": 2.0})
    # GoToPos done; SearchBall's turn; ObserveBall's tolerance.
    at_target_m: float = field(metadata={"min": 0.01, "max": 1.0})
    search_turn_rad_s: float = field(metadata={"min": 0.1, "max": 5.0})
    observe_tolerance_rad: float = field(metadata={"min": 0.01, "max": 1.0})
    v_max_m_s: float = field(metadata={"min": 0.1, "max": 5.0})


@dataclass(frozen=True, slots=True)
class KeeperParams:
    line_m: float = field(metadata={"min": 0.0, "max": 2.0})  # in front of the goal line
    post_margin_m: float = field(metadata={"min": 0.0, "max": 1.0})  # inside the posts
    aim_behind_m: float = field(metadata={"min": 0.0, "max": 5.0})  # behind the goal centre
    intercept_speed_m_s: float = field(metadata={"min": 0.0, "max": 10.0})
    mouth_margin_m: float = field(metadata={"min": 0.0, "max": 2.0})
    off_line_m: float = field(metadata={"min": 0.01, "max": 1.0})  # farther: go back first
    gain_per_s: float = field(metadata={"min": 0.1, "max": 20.0})
    clear_ball_speed_m_s: float = field(metadata={"min": 0.0, "max": 5.0})
    clear_lead_m: float = field(metadata={"min": 0.0, "max": 5.0})  # nearer than opponents by
    clear_facing_cos: float = field(metadata={"min": -1.0, "max": 1.0})
    reversal_s: float = field(metadata={"min": 0.0, "max": 5.0})
    deadband_m: float = field(metadata={"min": 0.0, "max": 0.5})


@dataclass(frozen=True, slots=True)
class Ramp:
    """A fuzzy proposition: 1 at `true_at`, 0 at `false_at`, linear between (either order)."""

    true_at: float
    false_at: float

    def __post_init__(self) -> None:
        if self.true_at == self.false_at:
            raise ValueError("true_at and false_at must differ")

    def __call__(self, x: float) -> float:
        t = (x - self.false_at) / (self.true_at - self.false_at)
        return min(max(t, 0.0), 1.0)


@dataclass(frozen=True, slots=True)
class PerceptionParams:
    ball_known_age_s: Ramp
    near_ball_m: Ramp
    behind_ball_rad: Ramp
    in_shoot_range_m: Ramp
    free_goal_view_m: Ramp
    aimed_rad: Ramp
    wall_ahead_m: Ramp
    opp_close_m: Ramp
    loc_confident_rad: Ramp
    at_target_m: Ramp
    facing_ball_rad: Ramp
    # Strategic player's clearance chance: the ball this near, in our half, the active player
    # this much farther from it.
    clear_ball_within_m: float = field(metadata={"min": 0.0, "max": 5.0})
    clear_active_farther_m: float = field(metadata={"min": 0.0, "max": 5.0})
    # While GetBall runs, nearBall and behindBall are judged this much more leniently (the
    # distance less this, the angle less this): hysteresis against handing back to GoToBall.
    grasp_hold_m: float = field(metadata={"min": 0.0, "max": 2.0})
    grasp_hold_rad: float = field(metadata={"min": 0.0, "max": 1.5})
    # wallAhead's hysteresis: while Dribble runs the free distance ahead counts this much
    # longer, while TurnAwayBall runs this much shorter.
    dribble_wall_hold_m: float = field(metadata={"min": 0.0, "max": 1.0})
    turn_away_hold_m: float = field(metadata={"min": 0.0, "max": 1.0})


@dataclass(frozen=True, slots=True)
class GoalImportance:
    score: float = field(metadata={"min": 0.0, "max": 10.0})
    possess: float = field(metadata={"min": 0.0, "max": 10.0})
    find: float = field(metadata={"min": 0.0, "max": 10.0})
    position: float = field(metadata={"min": 0.0, "max": 10.0})
    watch: float = field(metadata={"min": 0.0, "max": 10.0})
    clear: float = field(metadata={"min": 0.0, "max": 10.0})


@dataclass(frozen=True, slots=True)
class NetworkParams:
    """Dorer's extended behaviour network (kdo.ebn defaults)."""

    gamma: float = field(metadata={"min": 0.0, "max": 1.0})  # goal and successor spreading
    delta: float = field(metadata={"min": 0.0, "max": 1.0})  # protected goals and conflictors
    beta: float = field(metadata={"min": 0.0, "max": 1.0})  # inertia of the activation
    theta: float = field(metadata={"min": 0.0, "max": 10.0})  # the resource's threshold ...
    theta_reduction: float = field(metadata={"min": 0.0, "max": 10.0})  # ... lowered per round
    rounds: int = field(metadata={"min": 1, "max": 100})
    min_utility: float = field(metadata={"min": 0.0, "max": 1.0})
    min_run_s: float = field(metadata={"min": 0.0, "max": 10.0})  # keep a started skill ...
    drop_executability: float = field(metadata={"min": 0.0, "max": 1.0})  # ... unless below
    # A ball-handling skill (GetBall, TurnBall, TurnAwayBall, ShootGoal, ShootToPos) running
    # longer than this is stuck (an opponent against it): it is given up on for cool_down_s.
    give_up_s: float = field(metadata={"min": 0.1, "max": 60.0})
    cool_down_s: float = field(metadata={"min": 0.0, "max": 60.0})


@dataclass(frozen=True, slots=True)
class UnstickParams:
    """Unstick (csfd.behaviour.unstick): when the stall flags say stuck, and the escape."""

    window_s: float = field(metadata={"min": 0.2, "max": 10.0})  # judged over this long ...
    stuck_share: float = field(metadata={"min": 0.1, "max": 1.0})  # ... stalled this share
    back_m_s: float = field(metadata={"min": 0.05, "max": 0.5})  # backing off this fast ...
    back_s: float = field(metadata={"min": 0.1, "max": 5.0})  # ... this long,
    turn_rad_s: float = field(metadata={"min": 0.1, "max": 5.0})  # then turning this fast ...
    turn_s: float = field(metadata={"min": 0.0, "max": 5.0})  # ... this long;
    cool_down_s: float = field(metadata={"min": 0.0, "max": 10.0})  # no new stall counts
    # The active player with the ball this near is in a duel for it, not stuck: no escape
    # starts (backing off left the ball to the opponent pushing against it).
    duel_ball_m: float = field(metadata={"min": 0.0, "max": 3.0})


@dataclass(frozen=True, slots=True)
class BehaviourConfig:
    mode: BehaviourMode
    skills: SkillParams
    keeper: KeeperParams
    perception: PerceptionParams
    goals: GoalImportance
    network: NetworkParams
    unstick: UnstickParams
