"""What the behaviour stage asks for and what the motion stage commands.

The behaviour stage makes a Goal (where to be) and from it a MotionRequest (drive there, hold
the place facing the ball, or, for the last centimetres with the ball, given velocities);
the motion stage turns the request into a MotionCommand (the velocities sent to the base,
and the kicker and flipper outputs).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

from csfd.model.geometry import Point, Pose2D
from csfd.model.roles import Role


@dataclass(frozen=True, slots=True)
class Goal:
    """Where the robot should be: the target pose (its heading faces the ball from there),
    whether the robot is there already, and the role it pursues (None under `--goto`)."""

    target: Pose2D
    at_target: bool
    role: Role | None


class Manoeuvre(Enum):
    DRIVE = "drive"  # plan a path to the target and follow it
    FACE = "face"  # stay, turning on the spot to the target's heading
    DIRECT = "direct"  # the request's velocities, still behind the blind guard and clearance ramp


@dataclass(frozen=True, slots=True)
class KickRequest:
    """Kick towards `aim`: the motion stage pulses the kicker only with the ball in the
    flippers and the heading within `tolerance_rad` of the bearing to `aim`."""

    aim: Point
    tolerance_rad: float


@dataclass(frozen=True, slots=True)
class MotionRequest:
    """One cycle's request. Every manoeuvre keeps within `speed_limit_m_s` and
    `omega_limit_rad_s` (scaling both, so a curve keeps its radius); `avoid_ball` makes the
    ball an obstacle of the plan; `v_m_s`/`omega_rad_s` are DIRECT's velocities;
    `flippers_closed` is the flippers' output (closed: holding the ball)."""

    manoeuvre: Manoeuvre
    target: Pose2D
    speed_limit_m_s: float = math.inf
    omega_limit_rad_s: float = math.inf
    avoid_ball: bool = False
    v_m_s: float = 0.0
    omega_rad_s: float = 0.0
    kick: KickRequest | None = None
    flippers_closed: bool = False


@dataclass(frozen=True, slots=True)
class MotionCommand:
    """One cycle's velocity command, the kicker pulse and the flippers, and what produced
    them (for the status)."""

    v_m_s: float
    omega_rad_s: float
    waypoints: int
    note: str
    plan_failed: bool = False
    kick: bool = False
    flippers_closed: bool = False
