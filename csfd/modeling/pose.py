"""The pose step of the control cycle: the robot's field pose from the P2OS odometry, the
newest LMS200 scan and the cameras' goal sightings, by the laser localizer
(csfd.modeling.localization; docs/localization.md).

Every cycle: the newest odometry reading moves the estimate; the newest scan, if not yet
applied, corrects it at the scan's measuring time (a late scan corrects the past and the
later odometry is replayed on top); the goal cues not yet applied vote on the field's half.
The estimate comes with its covariance and the localizer's state: tracking (walls matched),
coasting (no walls in view: odometry only), lost (the walls contradict it) or relocalizing
(lost, a global candidate waiting for its confirming scans).

The filter starts at the configured start pose with the first current odometry reading.
Without a current reading there is no pose ("waiting for odometry"), as with dead reckoning.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from csfd.model.field import FieldGeometry
from csfd.model.geometry import Pose2D
from csfd.model.localization import (
    GoalCue,
    LocalizationConfig,
    LocalizationEstimate,
    LocalizationStatus,
)
from csfd.model.sensing import LaserScan, OdometryReading
from csfd.modeling.localization import _kernels as kernels
from csfd.modeling.localization.filter import (
    FilterParams,
    LocalizationSetup,
    Localizer,
    apply_goal_cue,
    apply_own_half,
    correct_scan,
    predict_odometry,
)
from csfd.modeling.localization.matching import MatchParams
from csfd.modeling.localization.timing import ScanTiming
from csfd.modeling.odometry import ODOMETRY_RESET_JUMP_M, is_current

# With no scan applied for this long, a tracking estimate is coasting on odometry (the laser
# is away or its scans are dropped): three scan periods of the LMS200's 10 Hz in the cycle.
SCAN_GAP_S = 0.3


def warm_up() -> None:
    """Load the line extraction's compiled code (compile it on a fresh install) before the
    first scan, so that no early cycle overruns."""
    kernels.warm_up()


def setup_from_config(
    config: LocalizationConfig, geometry: FieldGeometry, laser_mount: Pose2D
) -> LocalizationSetup:
    """The localizer's fixed part for a match: the field model and `[localization]`."""
    return LocalizationSetup.for_field(
        geometry,
        laser_mount,
        matching=MatchParams(
            model_sigma_r_m=config.model_sigma_r_m,
            model_sigma_alpha_rad=config.model_sigma_alpha_rad,
        ),
        filter_params=FilterParams(
            distance_share=config.odometry_distance_share,
            turn_share=config.odometry_turn_share,
            lost_after_scans=config.lost_after_scans,
            confirm_scans=config.confirm_scans,
            history_s=config.history_s,
        ),
        timing=ScanTiming(config.laser_revolution_s),
    )


@dataclass(frozen=True, slots=True)
class PoseMemory:
    """What the pose step carries from one cycle to the next."""

    start: Pose2D
    start_sigma_xy_m: float
    start_sigma_theta_rad: float
    # None until the first current odometry reading.
    localizer: Localizer | None = None
    # The newest goal cue applied (a camera's percepts stay fresh over several cycles).
    last_cue_s: float = -math.inf
    last_odometry: OdometryReading | None = None
    # Odometry jumps taken as resets of the base's frame (the filter does not move).
    odometry_resets: int = 0
    # A scan measured after the newest odometry reading, held for the next cycle.
    waiting_scan: LaserScan | None = None

    @staticmethod
    def starting_at(start: Pose2D, config: LocalizationConfig) -> PoseMemory:
        return PoseMemory(start, config.start_sigma_xy_m, config.start_sigma_theta_rad)


def step(
    reading: OdometryReading | None,
    scan: LaserScan | None,
    cues: Sequence[GoalCue],
    memory: PoseMemory,
    setup: LocalizationSetup,
    now_s: float,
    *,
    own_half: bool = False,
) -> tuple[LocalizationEstimate | None, PoseMemory]:
    """This cycle's pose estimate; None (memory unchanged) while the odometry is missing or
    stale. `scan` is the newest scan (applied once, at its measuring time); `cues` the goal
    sightings of the fresh camera frames (each applied once); `own_half`: the team knows
    the robot is in its own half now (the referee's kick-off: every robot placed there)."""
    if reading is None or not is_current(reading, now_s):
        return None, memory
    resets = memory.odometry_resets
    last = memory.last_odometry
    if last is not None and reading.stamp_s > last.stamp_s:
        resets += last.pose.point.distance_to(reading.pose.point) > ODOMETRY_RESET_JUMP_M
    state = memory.localizer
    if state is None:
        state = Localizer.starting_at(
            memory.start, memory.start_sigma_xy_m, memory.start_sigma_theta_rad,
            reading.stamp_s, reading.pose,
        )  # fmt: skip
    state = predict_odometry(reading, state, setup)
    state, waiting = _apply_scans(memory.waiting_scan, scan, state, setup)
    estimate = state.estimate()
    # Both goals may be in one frame: every cue newer than the last cycle's counts.
    new_cues = sorted(
        (c for c in cues if c.stamp_s > memory.last_cue_s and math.isfinite(c.bearing_rad)),
        key=lambda c: c.stamp_s,
    )
    for cue in new_cues:
        state = apply_goal_cue(cue, state, setup)
    if own_half:
        state = apply_own_half(reading.stamp_s, state, setup)
    last_cue_s = new_cues[-1].stamp_s if new_cues else memory.last_cue_s
    if new_cues or own_half:
        estimate = state.estimate()
    no_scans = now_s - state.last_scan_s > SCAN_GAP_S
    if no_scans and estimate.status is LocalizationStatus.TRACKING:
        estimate = replace(estimate, status=LocalizationStatus.COASTING)
    new_memory = replace(
        memory, localizer=state, last_cue_s=last_cue_s, last_odometry=reading,
        odometry_resets=resets, waiting_scan=waiting,
    )  # fmt: skip
    return estimate, new_memory


def _apply_scans(
    waiting: LaserScan | None, scan: LaserScan | None, state: Localizer, setup: LocalizationSetup
) -> tuple[Localizer, LaserScan | None]:
    """Apply the scan held from an earlier cycle and this cycle's newest scan, each once
    the odometry has passed its measuring time; a scan measured after the newest odometry
    reading waits for the next one (returned). Placing it by extrapolating the odometry
    instead puts an entry into the history whose guessed odometry the following readings
    are measured against: in the daemon, where scans often complete just after a SIP, those
    guesses compounded into metres of error within a second (measured)."""
    for candidate in (waiting, scan):
        if candidate is None or candidate.stamp_s <= state.last_scan_s:
            continue
        if _measured_at_s(candidate, setup) > state.latest.stamp_s:
            if waiting is None or candidate.stamp_s > waiting.stamp_s:
                waiting = candidate
            continue
        state = correct_scan(candidate, state, setup)
        if candidate is waiting:
            waiting = None
    if waiting is not None and waiting.stamp_s <= state.last_scan_s:
        waiting = None
    return state, waiting


def _measured_at_s(scan: LaserScan, setup: LocalizationSetup) -> float:
    """The scan's measuring time: the mean of its beams' times (before its stamp); a
    malformed scan's is -inf (the filter drops it at once, with one warning line)."""
    angles = np.asarray(scan.angle_rad)
    if np.shape(scan.range_m) != angles.shape or not np.all(np.isfinite(angles)):
        return -math.inf
    return scan.stamp_s + setup.timing.beam_timing(angles)[1]
