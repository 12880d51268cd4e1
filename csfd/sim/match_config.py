"""The match world's configuration: physics, kicker, referee and opponent presets.

Defaults live in etc/match.toml only (each number with its source there); `load_match_config`
builds and range-checks them with the same loader as the daemon's configuration, so a bad
value becomes one ConfigError naming the file, the key and what was expected.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from csfd.config import DEFAULT_CONFIG_DIR, StartPose, build_section, read_toml
from csfd.errors import ConfigError

MATCH_FILE = "match.toml"


class Team(enum.StrEnum):
    """The two sides. US defends the goal at negative x for the whole match, THEM the other."""

    US = "us"
    THEM = "them"

    @property
    def other(self) -> Team:
        return Team.THEM if self is Team.US else Team.US

    @property
    def attack_sign(self) -> float:
        """+1 when the team attacks the goal at positive x."""
        return 1.0 if self is Team.US else -1.0


@dataclass(frozen=True, slots=True)
class RobotPhysicsConfig:
    """A Pioneer 2 DX class robot: a differential drive pushing a disc through contacts."""

    mass_kg: float = field(metadata={"min": 1.0, "max": 200.0})
    # Largest force and torque the wheels transmit before they slip (pushing, being pushed).
    traction_force_n: float = field(metadata={"min": 1.0, "max": 5000.0})
    traction_torque_n_m: float = field(metadata={"min": 0.1, "max": 1000.0})
    v_max_m_s: float = field(metadata={"min": 0.1, "max": 5.0})
    omega_max_rad_s: float = field(metadata={"min": 0.1, "max": 20.0})
    accel_m_s2: float = field(metadata={"min": 0.1, "max": 20.0})
    decel_m_s2: float = field(metadata={"min": 0.1, "max": 20.0})
    rot_accel_rad_s2: float = field(metadata={"min": 0.1, "max": 100.0})
    restitution: float = field(metadata={"min": 0.0, "max": 1.0})  # robot-robot, robot-wall
    friction: float = field(metadata={"min": 0.0, "max": 2.0})


@dataclass(frozen=True, slots=True)
class FlipperConfig:
    """Two thin flippers in front of the body, splayed into a funnel that guides the ball in."""

    root_half_width_m: float = field(metadata={"min": 0.05, "max": 0.5})
    tip_half_width_m: float = field(metadata={"min": 0.05, "max": 0.5})
    reach_m: float = field(metadata={"min": 0.01, "max": 0.5})  # tips this far beyond the body
    restitution: float = field(metadata={"min": 0.0, "max": 1.0})  # ball on the front / flippers
    # Closed, the tips bend inward to this half width, this far beyond the tips: the ball
    # cannot roll out. They close while the ball is in the kicker's zone and the robot moves
    # within the holding limits; they open beyond them, when reversing, and for `release_s`
    # after a kick.
    closed_half_width_m: float = field(metadata={"min": 0.0, "max": 0.5})
    closed_beyond_tip_m: float = field(metadata={"min": 0.0, "max": 0.3})
    hold_speed_max_m_s: float = field(metadata={"min": 0.0, "max": 5.0})
    hold_turn_max_rad_s: float = field(metadata={"min": 0.0, "max": 20.0})
    release_s: float = field(metadata={"min": 0.0, "max": 5.0})


@dataclass(frozen=True, slots=True)
class BallPhysicsConfig:
    mass_kg: float = field(metadata={"min": 0.01, "max": 5.0})
    rolling_decel_m_s2: float = field(metadata={"min": 0.0, "max": 5.0})
    stop_speed_m_s: float = field(metadata={"min": 0.0, "max": 0.5})
    wall_restitution: float = field(metadata={"min": 0.0, "max": 1.0})
    robot_restitution: float = field(metadata={"min": 0.0, "max": 1.0})  # the body, not the front


@dataclass(frozen=True, slots=True)
class KickerConfig:
    ball_speed_m_s: float = field(metadata={"min": 0.1, "max": 20.0})  # added along the heading
    zone_gap_m: float = field(metadata={"min": 0.0, "max": 0.5})  # ball surface to body front
    zone_half_angle_rad: float = field(metadata={"min": 0.0, "max": 1.6})
    recharge_s: float = field(metadata={"min": 0.0, "max": 10.0})


@dataclass(frozen=True, slots=True)
class PhysicsConfig:
    substep_s: float = field(metadata={"min": 0.0005, "max": 0.05})
    solver_iterations: int = field(metadata={"min": 1, "max": 200})
    robot: RobotPhysicsConfig
    flippers: FlipperConfig
    ball: BallPhysicsConfig
    kicker: KickerConfig


@dataclass(frozen=True, slots=True)
class RefereeConfig:
    halves: int = field(metadata={"min": 1, "max": 4})
    half_s: float = field(metadata={"min": 1.0, "max": 3600.0})  # playing time per half
    half_time_s: float = field(metadata={"min": 0.0, "max": 900.0})
    kickoff_wait_s: float = field(metadata={"min": 0.0, "max": 60.0})  # placed, then play
    goal_pause_s: float = field(metadata={"min": 0.0, "max": 60.0})
    # The kick-off is taken once the ball has moved this far; the centre circle opens then.
    kickoff_taken_m: float = field(metadata={"min": 0.001, "max": 1.0})
    stuck_s: float = field(metadata={"min": 0.5, "max": 120.0})
    stuck_move_m: float = field(metadata={"min": 0.001, "max": 1.0})
    pinned_s: float = field(metadata={"min": 0.1, "max": 60.0})
    pinned_gap_m: float = field(metadata={"min": 0.0, "max": 0.1})  # "touching" a robot
    drop_pause_s: float = field(metadata={"min": 0.0, "max": 60.0})
    drop_clearance_m: float = field(metadata={"min": 0.0, "max": 3.0})
    # Self-placing teams (our daemons): placed within this of a kick-off pose, this slow ...
    placed_m: float = field(metadata={"min": 0.01, "max": 2.0})
    placed_speed_m_s: float = field(metadata={"min": 0.0, "max": 2.0})
    # ... or the kick-off goes on after this long.
    prepare_max_s: float = field(metadata={"min": 0.0, "max": 300.0})


@dataclass(frozen=True, slots=True)
class KickoffConfig:
    """Kick-off positions of the team at negative x; the other team's are these mirrored."""

    kicking: tuple[StartPose, ...]  # the team taking the kick-off (goalkeeper, kicker, ...)
    defending: tuple[StartPose, ...]  # the other team: all outside the centre circle


@dataclass(frozen=True, slots=True)
class OpponentPreset:
    policy: Literal["swarm", "zonal", "none"]
    v_max_m_s: float = field(metadata={"min": 0.0, "max": 5.0})
    omega_max_rad_s: float = field(metadata={"min": 0.0, "max": 20.0})
    decision_period_s: float = field(metadata={"min": 0.01, "max": 1.0})
    reaction_delay_max_s: float = field(metadata={"min": 0.0, "max": 2.0})  # uniform 0..this
    heading_noise_rad: float = field(metadata={"min": 0.0, "max": 1.0})  # Gaussian sigma


@dataclass(frozen=True, slots=True)
class StatsConfig:
    shot_speed_m_s: float = field(metadata={"min": 0.0, "max": 20.0})
    # A shot goes "toward the goal mouth" when its line crosses the goal line this close to it.
    shot_mouth_margin_m: float = field(metadata={"min": 0.0, "max": 5.0})


@dataclass(frozen=True, slots=True)
class MatchConfig:
    team_size: int = field(metadata={"min": 1, "max": 6})
    control_period_s: float = field(metadata={"min": 0.01, "max": 1.0})
    physics: PhysicsConfig
    referee: RefereeConfig
    kickoff: KickoffConfig
    stats: StatsConfig
    opponents: dict[str, OpponentPreset]

    def __post_init__(self) -> None:
        for label, poses in (
            ("kicking", self.kickoff.kicking),
            ("defending", self.kickoff.defending),
        ):
            if len(poses) < self.team_size:
                raise ValueError(f"kickoff.{label} needs {self.team_size} poses, has {len(poses)}")
        if "none" not in self.opponents:
            raise ValueError("opponents needs a 'none' preset")

    def preset(self, name: str) -> OpponentPreset:
        try:
            return self.opponents[name]
        except KeyError:
            known = ", ".join(sorted(self.opponents))
            raise ConfigError(MATCH_FILE, f"opponents.{name}", f"a preset ({known})") from None


def load_match_config(config_dir: Path = DEFAULT_CONFIG_DIR) -> MatchConfig:
    """The validated etc/match.toml of `config_dir`."""
    path = config_dir / MATCH_FILE
    data = read_toml(path, " (the simulated match's settings: `csfd config init` lays it out)")
    config: MatchConfig = build_section(MatchConfig, data, str(path))
    return config
