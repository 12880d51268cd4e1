"""What self-localization tells the rest of the robot: the pose with its full covariance and
whether it can be trusted (tracking, coasting on odometry, or lost)."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

from csfd.model.geometry import Pose2D
from csfd.model.world import PoseEstimate


class LocalizationStatus(enum.Enum):
    # The last scan's walls agreed with the estimate and corrected it.
    TRACKING = "tracking"
    # Too few walls in the recent scans (view blocked, only one wall): odometry only.
    COASTING = "coasting"
    # The walls in view contradict the estimate: global re-localization is running and the
    # pose must not be used for shots or passes.
    LOST = "lost"
    # Lost, and a candidate of the global search waits for its confirming scans.
    RELOCALIZING = "relocalizing"


@dataclass(frozen=True, slots=True)
class GoalCue:
    """The camera saw a goal: which one (True: the opponent goal, at +x) and its bearing in
    the robot frame at `stamp_s`. The laser cannot tell the field's halves apart; this can."""

    opponent_goal: bool
    bearing_rad: float
    stamp_s: float


@dataclass(frozen=True, slots=True)
class LocalizationEstimate:
    """The robot's field pose with its covariance (x, y in m, theta in rad; row-major 3 x 3)."""

    pose: Pose2D
    covariance: tuple[float, ...]
    status: LocalizationStatus
    # False after a global re-localization until a goal cue (or kick-off) settled the half.
    half_certain: bool
    # Model lines the last processed scan matched (0 while coasting or lost).
    matched_lines: int
    stamp_s: float

    @property
    def sigma_xy_m(self) -> float:
        """The larger axis of the position's 1-sigma ellipse."""
        a, b, d = self.covariance[0], self.covariance[1], self.covariance[4]
        half_trace, root = (a + d) / 2.0, math.sqrt(((a - d) / 2.0) ** 2 + b * b)
        return math.sqrt(max(half_trace + root, 0.0))

    @property
    def sigma_theta_rad(self) -> float:
        return math.sqrt(max(self.covariance[8], 0.0))

    def as_pose_estimate(self) -> PoseEstimate:
        return PoseEstimate(
            self.pose, self.sigma_xy_m, self.sigma_theta_rad, self.stamp_s, self.covariance
        )


@dataclass(frozen=True, slots=True)
class LocalizationConfig:
    """`[localization]`: the laser localizer in the control cycle (docs/localization.md).
    The rest of the method's parameters are the library's (csfd.modeling.localization)."""

    # The filter starts at `[robot] sim_start` with this 1-sigma (a kick-off position is
    # known to a few centimetres); from the global search when the walls contradict it.
    start_sigma_xy_m: float = field(metadata={"min": 0.001, "max": 5.0})
    start_sigma_theta_rad: float = field(metadata={"min": 0.001, "max": 3.2})
    # Model error added to every matched wall line (the venue's field is not the model's).
    model_sigma_r_m: float = field(metadata={"min": 0.0, "max": 0.5})
    model_sigma_alpha_rad: float = field(metadata={"min": 0.0, "max": 0.2})
    # Odometry noise: shares of the distance driven and the angle turned per step.
    odometry_distance_share: float = field(metadata={"min": 0.0, "max": 1.0})
    odometry_turn_share: float = field(metadata={"min": 0.0, "max": 1.0})
    # Scans in a row whose walls contradict the estimate before it is lost; consecutive
    # scans agreeing on a global candidate before the estimate jumps there.
    lost_after_scans: int = field(metadata={"min": 1, "max": 100})
    confirm_scans: int = field(metadata={"min": 1, "max": 20})
    # Posteriors kept for late scans; a scan measured earlier than this is dropped.
    history_s: float = field(metadata={"min": 0.1, "max": 5.0})
    # The laser mirror's revolution (the sweep's timing); 0 takes a scan as one instant.
    laser_revolution_s: float = field(metadata={"min": 0.0, "max": 0.1})
