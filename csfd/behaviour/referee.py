"""The referee's word over the goal of a cycle: halt, go to the kick-off position, or play.

A pure step: the referee decision this robot heard last (with its age) and the world model
in, an order out; `override` turns the coordination's goal into the goal the robot pursues.

- No referee heard since the start (`csfd run --sim`, a robot without a referee box):
  play as the coordination says, unchanged.
- Heard, but older than `REFEREE_STALE_S`: STOPPED. A referee that falls silent mid-match
  (its process or link gone) halts the team, as a referee box's STOP would; a referee that
  comes back is obeyed again at its next message (it repeats itself every 0.5 s).
- STOPPED, HALF_TIME, FINISHED: halt at once (zero velocity, no planning).
- KICKOFF_PREPARE: go to this robot's kick-off pose (the referee sends the team's poses,
  goalkeeper first), avoiding the ball, and wait there facing the pose's heading. Which
  pose: the roster's first member (the goalkeeper, as etc/team.toml lists it) takes pose 0;
  the others present (this robot, the teammates whose presence token it sees and those
  it has fresh data of) take poses 1, 2, ... in roster order, so a robot taken off leaves
  the last pose empty, not the kicker's.
- READY, PLAYING: play; while the centre circle is closed to us (the opponent's kick-off
  until the ball has moved) a target inside it is moved out to its edge.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final

from csfd.behaviour import positioning
from csfd.model.control import Goal, MotionRequest
from csfd.model.field import FieldGeometry
from csfd.model.geometry import Pose2D
from csfd.model.referee import GamePhase, HeardReferee
from csfd.model.world import WorldModel

# A referee decision older than this (our clock) counts as STOPPED: the referee repeats an
# unchanged decision every 0.5 s, so this is four repeats lost in a row.
REFEREE_STALE_S: Final = 2.0
# At the kick-off pose when this close to it (the referee counts 0.3 m as placed).
KICKOFF_ARRIVED_M: Final = 0.1
# Farther than this from the kick-off pose, a hold on it is dropped and the robot drives
# there again: the hold may be left over from the kick-off before (the same pose), or the
# robot pushed off it since. Within the referee's 0.3 m, beyond a stop's overshoot (a robot
# arriving at speed stops up to ~0.2 m past the point where it counted as arrived).
KICKOFF_REPLACE_M: Final = 0.25
# Outside the centre circle: the robot's edge this far beyond the circle's line.
CIRCLE_MARGIN_M: Final = 0.1

_HALTING: Final = (GamePhase.STOPPED, GamePhase.HALF_TIME, GamePhase.FINISHED)


class Order(enum.Enum):
    PLAY = "play"  # the coordination's goal (kept out of the centre circle if told)
    HALT = "halt"  # zero velocity, no planning
    PLACE = "place"  # drive to `target`, avoiding the ball, and wait there


@dataclass(frozen=True, slots=True)
class RefereeOrder:
    order: Order
    phase: GamePhase | None  # what was heard (None: no referee)
    target: Pose2D | None = None  # PLACE: the kick-off pose
    keep_out_of_circle: bool = False
    note: str = ""  # for the status: why

    @property
    def halts(self) -> bool:
        return self.order is Order.HALT


NO_REFEREE: Final = RefereeOrder(Order.PLAY, None, note="no referee")


def kickoff_slot(me: str, roster: Sequence[str], present: Sequence[str]) -> int:
    """This robot's index into the team's kick-off poses (see the module doc)."""
    if roster and me == roster[0]:
        return 0
    here = set(present) | {me}
    field_players = [r for r in roster[1:] if r in here]
    return 1 + field_players.index(me) if me in field_players else len(here)


def step(
    heard: HeardReferee | None,
    world: WorldModel,
    roster: Sequence[str],
    present: Sequence[str] = (),
) -> RefereeOrder:
    """The order of this cycle from the referee decision heard (None: never heard one).
    `present`: teammates known to be on the team link (their presence tokens), besides the
    world model's fresh ones (a loaded link can leave a teammate's data stale a moment)."""
    if heard is None:
        return NO_REFEREE
    d = heard.decision
    if heard.age_s > REFEREE_STALE_S:
        return RefereeOrder(Order.HALT, d.phase, note=f"referee silent for {heard.age_s:.1f} s")
    if d.phase in _HALTING:
        return RefereeOrder(Order.HALT, d.phase, note=f"referee: {d.phase.value}")
    if d.phase is GamePhase.KICKOFF_PREPARE:
        slot = kickoff_slot(world.me, roster, [*present, *(m.name for m in world.teammates)])
        if slot < len(d.kickoff_poses):
            return RefereeOrder(Order.PLACE, d.phase, d.kickoff_poses[slot],
                                d.keep_out_of_circle, f"referee: kick-off pose {slot}")  # fmt: skip
        return RefereeOrder(Order.HALT, d.phase, note="referee: no kick-off pose for us")
    return RefereeOrder(Order.PLAY, d.phase, None, d.keep_out_of_circle, f"referee: {d.phase}")


def outside_circle(target: Pose2D, field: FieldGeometry) -> Pose2D:
    """`target` moved radially out of the centre circle (with the robot's radius and a
    margin); unchanged when it is out already."""
    keep_m = field.centre_circle_radius_m + field.robot_radius_m + CIRCLE_MARGIN_M
    d = math.hypot(target.x_m, target.y_m)
    if d >= keep_m:
        return target
    if d < 1e-9:  # at the spot: out towards our own goal (negative x)
        return Pose2D(-keep_m, 0.0, target.theta_rad)
    k = keep_m / d
    return Pose2D(target.x_m * k, target.y_m * k, target.theta_rad)


def override(
    order: RefereeOrder,
    goal: Goal,
    hold: positioning.Hold,
    world: WorldModel,
    field: FieldGeometry,
) -> tuple[Goal, MotionRequest, positioning.Hold] | None:
    """The goal, request and hold the robot pursues under `order` instead of the cycle's
    own; None when the order leaves them as they are (play, or halt: the caller halts)."""
    if order.order is Order.PLACE and order.target is not None:
        off_m = world.pose.pose.point.distance_to(order.target.point)
        if off_m > KICKOFF_REPLACE_M:
            hold = positioning.Hold()
        placed = Goal(order.target, off_m < KICKOFF_ARRIVED_M, goal.role)
        request, hold = positioning.step(placed, hold)
        return placed, dataclasses.replace(request, avoid_ball=True), hold
    if order.order is Order.PLAY and order.keep_out_of_circle:
        target = outside_circle(goal.target, field)
        if target != goal.target:
            kept = dataclasses.replace(goal, target=target, at_target=False)
            request, hold = positioning.step(kept, hold)
            return kept, request, hold
    return None
