"""What self-localization tells the rest of the robot: the pose with its full covariance and
whether it can be trusted (tracking, coasting on odometry, or lost)."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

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
