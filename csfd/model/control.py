"""What the behaviour stage asks for and what the motion stage commands.

The behaviour stage makes a Goal (where to be) and from it a MotionRequest (drive there, or
hold the place and face the ball); the motion stage turns the request into a MotionCommand
(the velocities sent to the base).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from csfd.model.geometry import Pose2D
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


@dataclass(frozen=True, slots=True)
class MotionRequest:
    manoeuvre: Manoeuvre
    target: Pose2D


@dataclass(frozen=True, slots=True)
class MotionCommand:
    """One cycle's velocity command and what produced it (for the status)."""

    v_m_s: float
    omega_rad_s: float
    waypoints: int
    note: str
    plan_failed: bool = False
