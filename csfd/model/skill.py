"""What a skill asks of the motion stage and the kicker, and what the action selection chose.

A skill's command is one of three kinds of motion, plus the kicker pulse:
- PLAN: drive to `target` through the planner and the clearance-speed follower, no faster
  than `speed_limit_m_s` (`avoid_ball`: the ball is an obstacle, so the robot goes round it);
- FACE: stay, turning on the spot to `target`'s heading;
- DIRECT: the velocities `v_m_s`, `omega_rad_s` for the last centimetres with the ball (the
  motion stage still limits `v_m_s` by the clearance ahead and `speed_limit_m_s`).
Every kind keeps the turn rate within `omega_limit_rad_s` (scaling the speed with it, so a
curve keeps its radius). `motion_request` makes the motion stage's MotionRequest of it (PLAN,
FACE and DIRECT are its DRIVE, FACE and DIRECT manoeuvres; the kick a KickRequest).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from csfd.model.control import KickRequest, Manoeuvre, MotionRequest
from csfd.model.geometry import Pose2D


class SkillName(enum.StrEnum):
    GO_TO_POS = "GoToPos"
    GO_TO_BALL = "GoToBall"
    GET_BALL = "GetBall"
    DRIBBLE = "Dribble"
    TURN_BALL = "TurnBall"
    TURN_AWAY_BALL = "TurnAwayBall"
    SHOOT_GOAL = "ShootGoal"
    SHOOT_TO_POS = "ShootToPos"
    SEARCH_BALL = "SearchBall"
    OBSERVE_BALL = "ObserveBall"
    KEEP_GOAL = "KeepGoal"
    CLEAR_BALL = "ClearBall"
    UNSTICK = "Unstick"  # any role: pinned, back off and turn free (csfd.behaviour.unstick)


class MotionKind(enum.Enum):
    PLAN = "plan"
    FACE = "face"
    DIRECT = "direct"


_MANOEUVRE = {
    MotionKind.PLAN: Manoeuvre.DRIVE,
    MotionKind.FACE: Manoeuvre.FACE,
    MotionKind.DIRECT: Manoeuvre.DIRECT,
}


class SkillStatus(enum.Enum):
    RUNNING = "running"
    SUCCEEDED = "succeeded"  # its effect holds (the robot is there, has the ball, kicked)
    FAILED = "failed"  # its precondition is gone (the ball lost, out of reach)


@dataclass(frozen=True, slots=True)
class SkillCommand:
    kind: MotionKind
    target: Pose2D
    speed_limit_m_s: float
    v_m_s: float = 0.0
    omega_rad_s: float = 0.0
    kick: KickRequest | None = None  # kick towards its aim, once facing it
    avoid_ball: bool = False
    omega_limit_rad_s: float = math.inf  # with the ball: the flippers' turn limit

    def motion_request(self, *, have_ball: bool = False) -> MotionRequest:
        """The motion stage's request for this command; the flippers close on a held ball
        (and open for a kick)."""
        return MotionRequest(
            _MANOEUVRE[self.kind],
            self.target,
            speed_limit_m_s=self.speed_limit_m_s,
            omega_limit_rad_s=self.omega_limit_rad_s,
            avoid_ball=self.avoid_ball,
            v_m_s=self.v_m_s,
            omega_rad_s=self.omega_rad_s,
            kick=self.kick,
            flippers_closed=have_ball and self.kick is None,
        )


@dataclass(frozen=True, slots=True)
class SkillOutput:
    """One cycle of one skill."""

    skill: SkillName
    command: SkillCommand
    status: SkillStatus
    note: str = ""


@dataclass(frozen=True, slots=True)
class Choice:
    """The action selection's result of one cycle: the skill run, its activation and
    executability, every competing module's activation (for the status), the command."""

    skill: SkillName
    activation: float
    executability: float
    activations: tuple[tuple[SkillName, float], ...]
    output: SkillOutput
