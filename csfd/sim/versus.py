"""Our team against itself (`csfd match --fast --opponents csfd`): the other side's four
bodies are driven by four more of our daemons, built by the same composition as ours.

The other team plays in a field frame of its own: ours turned by 180° about the centre spot
(its goal at its own −x, as ours is at ours). Its daemons are unchanged: their devices report
in the robot's own frame already (odometry from where it starts, scans and percepts
robot-relative), so what differs is only

- where its robots stand in the world: its `[robot] sim_start` (the same file as ours)
  turned into the world frame (`mirror_pose`);
- the referee's word: the kick-off poses of its decisions turned into its frame
  (`mirrored_decision`), the rest (whose kick-off, its score first) as for the THEM side;
- its colours: the goal it attacks is our own goal's colour, its marker the other one;
- its names: its team name and its robots' names get `MIRROR_SUFFIX`, so that its teamnet
  keys (`csf/<team>/...`), its referee key and its status sockets are its own.

The configuration of that team is derived from ours (`mirror_team`); it talks on a network
of its own (FastMatch gives it a MemoryNetwork with its own seed).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import TypeVar

from csfd.config import Config
from csfd.errors import CsfdError
from csfd.model.geometry import Pose2D, wrap_angle
from csfd.model.referee import RefereeDecision
from csfd.vision.config import GoalColour

# The opponent preset whose robots are our daemons (etc/match.toml [opponents.csfd]).
VERSUS_PRESET = "csfd"
# Appended to the other team's name and to its robots' names.
MIRROR_SUFFIX = "-b"
# Each colour's counterpart: the two goals, the two team markers.
_OTHER_GOAL: dict[str, GoalColour] = {"yellow": "blue", "blue": "yellow"}
_OTHER_MARKER = {"cyan": "magenta", "magenta": "cyan"}
_C = TypeVar("_C", bound=str)


class VersusError(CsfdError):
    """The other team's configuration cannot be derived from ours."""


def mirror_pose(pose: Pose2D) -> Pose2D:
    """A pose in the other frame (the turn by 180° about the centre spot is its own inverse)."""
    return Pose2D(-pose.x_m, -pose.y_m, wrap_angle(pose.theta_rad + math.pi))


def mirrored_name(name: str) -> str:
    return f"{name}{MIRROR_SUFFIX}"


def _other(colours: Mapping[str, _C], colour: str) -> _C:
    try:
        return colours[colour]
    except KeyError:
        raise VersusError(f"no counterpart of the colour {colour!r} for the other team") from None


def mirror_config(config: Config) -> Config:
    """One robot's configuration on the other team: its own names, the other colours."""
    try:
        team = dataclasses.replace(
            config.team,
            name=mirrored_name(config.team.name),
            members=tuple(mirrored_name(m) for m in config.team.members),
        )
        robot = dataclasses.replace(config.robot, name=mirrored_name(config.robot.name))
    except ValueError as e:  # a name too long for a key chunk once suffixed
        raise VersusError(f"the other team's names: {e}") from None
    vision = dataclasses.replace(
        config.vision,
        opponent_goal=_other(_OTHER_GOAL, config.vision.opponent_goal),
        team_marker=_other(_OTHER_MARKER, config.vision.team_marker),
    )
    return dataclasses.replace(config, team=team, robot=robot, vision=vision)


def mirror_team(configs: Mapping[str, Config]) -> dict[str, Config]:
    """The other team's configurations, by its robots' names, in our order."""
    return {mirrored_name(name): mirror_config(c) for name, c in configs.items()}


def world_start(config: Config, mirrored: bool) -> Pose2D:
    """Where the robot stands in the world at first: its `[robot] sim_start`, in its frame."""
    s = config.robot.sim_start
    pose = Pose2D(s.x_m, s.y_m, s.theta_rad)
    return mirror_pose(pose) if mirrored else pose


def mirrored_decision(decision: RefereeDecision) -> RefereeDecision:
    """A decision for the THEM side as the other team hears it, in its own frame."""
    poses = tuple(mirror_pose(p) for p in decision.kickoff_poses)
    return dataclasses.replace(decision, kickoff_poses=poses)


def opponent_goal_at_positive_x(config: Config, positive_x_goal: str) -> bool:
    """Whether the goal this robot attacks is the world's +x goal, whose colour is
    `positive_x_goal` (our team's opponent goal): what its camera model needs to tell the
    goals apart, as its pipeline does by colour."""
    return config.vision.opponent_goal == positive_x_goal
