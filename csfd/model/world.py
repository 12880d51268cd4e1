"""What a robot believes about the field: its own pose, the ball, the other players.

These are the values that cross module boundaries inside a robot (modeling -> world model
-> coordination -> planner) and, as observations, between teammates (teamnet's `obs`).
"""

from __future__ import annotations

from dataclasses import dataclass

from csfd.model.geometry import Point, Pose2D


@dataclass(frozen=True, slots=True)
class PoseEstimate:
    """A robot's pose with its 1-sigma uncertainty and, where the estimator knows it, the
    full covariance of (x, y, theta) (m^2, m rad, rad^2; row-major 3 x 3). `sigma_xy_m` is
    then the larger axis of the position's 1-sigma ellipse."""

    pose: Pose2D
    sigma_xy_m: float
    sigma_theta_rad: float
    stamp_s: float
    # Row-major 3 x 3; empty: only the sigmas are known (see `covariance_3x3`).
    covariance: tuple[float, ...] = ()

    @property
    def covariance_3x3(self) -> tuple[float, ...]:
        """The covariance, row-major 3 x 3: the estimator's, or diagonal from the sigmas."""
        if len(self.covariance) == 9:
            return self.covariance
        sxy2, sth2 = self.sigma_xy_m**2, self.sigma_theta_rad**2
        return (sxy2, 0.0, 0.0, 0.0, sxy2, 0.0, 0.0, 0.0, sth2)


@dataclass(frozen=True, slots=True)
class BallEstimate:
    """Where the ball is (field frame), how fast it moves, and how sure we are: `sigma_m` is
    the larger axis of the position's 1-sigma ellipse, `covariance` (where the tracker knows
    it) the position's full 2 x 2 covariance (m^2, row-major)."""

    position: Point
    vx_m_s: float
    vy_m_s: float
    sigma_m: float
    stamp_s: float
    # Row-major 2 x 2; empty: only the sigma is known (see `covariance_2x2`).
    covariance: tuple[float, ...] = ()

    @property
    def covariance_2x2(self) -> tuple[float, ...]:
        """The position covariance, row-major 2 x 2: the tracker's, or round from the sigma."""
        if len(self.covariance) == 4:
            return self.covariance
        s2 = self.sigma_m**2
        return (s2, 0.0, 0.0, s2)


@dataclass(frozen=True, slots=True)
class ObstacleEstimate:
    """Another player seen as a disc: a teammate if `teammate` names it, else an opponent or
    an unknown object."""

    position: Point
    radius_m: float
    sigma_m: float
    stamp_s: float
    teammate: str | None = None


@dataclass(frozen=True, slots=True)
class Observation:
    """One robot's view at one instant: what it publishes to its teammates every cycle."""

    robot: str
    pose: PoseEstimate
    ball: BallEstimate | None
    obstacles: tuple[ObstacleEstimate, ...]
    stamp_s: float


@dataclass(frozen=True, slots=True)
class TeammateState:
    """A teammate as the world model knows it (from its own observation messages)."""

    name: str
    pose: PoseEstimate
    role: str | None
    has_ball: bool
    stamp_s: float


@dataclass(frozen=True, slots=True)
class WorldModel:
    """The fused view a robot acts on in one cycle. Stale inputs are already left out."""

    me: str
    pose: PoseEstimate
    ball: BallEstimate | None
    teammates: tuple[TeammateState, ...]
    opponents: tuple[ObstacleEstimate, ...]
    stamp_s: float
