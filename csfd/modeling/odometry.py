"""Dead reckoning: the field pose from the base's odometry, anchored at a known start pose,
its uncertainty growing with the distance driven; and the odometry's limits (its age, a
reset jump) that the laser localizer's pose step (csfd.modeling.pose) shares.

The daemon's pose is the laser localizer's since issue 14; `step` here is the odometry-only
estimate, kept for comparison (`csfd bench localization` has its own odometry baseline).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from csfd.model.geometry import Pose2D, wrap_angle
from csfd.model.sensing import OdometryReading
from csfd.model.world import PoseEstimate

# A SIP comes every 100 ms; a few may be lost before the odometry counts as missing.
ODOMETRY_MAX_AGE_S = 0.35
# Dead-reckoning drift: sigma grows by this share of the distance driven (Pioneer wheels on
# carpet, a few per cent), from the start pose's sigma.
ODOMETRY_DRIFT_PER_M = 0.03
START_SIGMA_XY_M = 0.05
START_SIGMA_THETA_RAD = 0.05
# An odometry jump this large between two SIPs is a reset (the base was reconnected or
# power-cycled): keep the last field pose and re-anchor there.
ODOMETRY_RESET_JUMP_M = 0.5


@dataclass(frozen=True, slots=True)
class DeadReckoning:
    """What dead reckoning carries from one cycle to the next."""

    # The field pose that `anchor_odo` (an odometry pose) corresponds to.
    anchor_field: Pose2D
    anchor_odo: Pose2D | None
    last_odo: Pose2D | None
    last_field: Pose2D
    driven_m: float = 0.0
    resets: int = 0

    @staticmethod
    def starting_at(start: Pose2D) -> DeadReckoning:
        return DeadReckoning(start, None, None, start)


def is_current(reading: OdometryReading | None, now_s: float) -> bool:
    return reading is not None and now_s - reading.stamp_s <= ODOMETRY_MAX_AGE_S


def step(
    reading: OdometryReading | None, state: DeadReckoning, now_s: float
) -> tuple[PoseEstimate | None, DeadReckoning]:
    """The field pose from this cycle's odometry; None (state unchanged) when the reading is
    missing or older than ODOMETRY_MAX_AGE_S ("waiting for odometry")."""
    if reading is None or not is_current(reading, now_s):
        return None, state
    here = reading.pose
    anchor_field, anchor_odo, resets = state.anchor_field, state.anchor_odo, state.resets
    last = state.last_odo
    jumped = last is not None and last.point.distance_to(here.point) > ODOMETRY_RESET_JUMP_M
    if anchor_odo is None or jumped:
        resets += anchor_odo is not None
        anchor_field, anchor_odo = state.last_field, here
    driven_m = state.driven_m + (last.point.distance_to(here.point) if last and not jumped else 0.0)
    # The motion since the anchor, in the anchor's odometry frame, applied to the field.
    field_pose = anchor_field.compose(_relative(anchor_odo, here))
    drift = ODOMETRY_DRIFT_PER_M * driven_m
    estimate = PoseEstimate(
        field_pose, START_SIGMA_XY_M + drift, START_SIGMA_THETA_RAD + drift, reading.stamp_s
    )
    new_state = replace(
        state, anchor_field=anchor_field, anchor_odo=anchor_odo, last_odo=here,
        last_field=field_pose, driven_m=driven_m, resets=resets,
    )  # fmt: skip
    return estimate, new_state


def _relative(a: Pose2D, b: Pose2D) -> Pose2D:
    """Pose `b` in the frame of pose `a`."""
    local = a.to_local(b.point)
    return Pose2D(local.x_m, local.y_m, wrap_angle(b.theta_rad - a.theta_rad))
