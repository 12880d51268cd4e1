"""What a referee decided, as one team hears it (the referee message on teamnet).

The decision is put from the receiving team's side: `kickoff` is US when this team kicks
off, the score is (ours, theirs), and the kick-off poses are this team's, goalkeeper first,
in field coordinates. The world host makes it (csfd.sim.referee.referee_decision), teamnet
carries it (teamnet.messages.RefereeMessage on `csf/<team>/referee`), the daemon acts on it
(csfd.behaviour.referee).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from csfd.model.geometry import Pose2D


class GamePhase(enum.StrEnum):
    """What the robots must do now (docs/match.md, the referee)."""

    STOPPED = "stopped"  # halt at once: a referee box's STOP, a goal, a dropped ball
    KICKOFF_PREPARE = "kickoff_prepare"  # go to the kick-off positions and wait there
    READY = "ready"  # the kick-off whistle: play; the defenders keep out of the centre circle
    PLAYING = "playing"  # play
    HALF_TIME = "half_time"  # halt
    FINISHED = "finished"  # halt: the final whistle


class Side(enum.StrEnum):
    """A team as the receiving team sees it."""

    US = "us"
    THEM = "them"


@dataclass(frozen=True, slots=True)
class RefereeDecision:
    phase: GamePhase
    kickoff: Side | None  # who takes the current or next kick-off; None: none pending
    score_us: int
    score_them: int
    half: int  # 1-based
    half_clock_s: float  # playing time of this half
    played_s: float  # playing time of the match
    kickoff_poses: tuple[Pose2D, ...]  # this team's for the pending kick-off, goalkeeper first

    @property
    def keep_out_of_circle(self) -> bool:
        """Whether this team must keep out of the centre circle: at the opponent's kick-off,
        until the ball has moved (the referee then says PLAYING)."""
        return self.kickoff is Side.THEM and self.phase in (
            GamePhase.KICKOFF_PREPARE,
            GamePhase.READY,
        )


@dataclass(frozen=True, slots=True)
class HeardReferee:
    """The latest referee decision a robot accepted, and how old it is on its clock."""

    decision: RefereeDecision
    age_s: float
    seq: int
