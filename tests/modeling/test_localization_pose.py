"""The pose step of the control cycle (csfd.modeling.pose) on scripted inputs: scans
ray-cast in the simulated world at known poses, odometry and goal cues made by hand."""

from __future__ import annotations

import dataclasses
import math

import pytest

from csfd.config import load_config
from csfd.model.geometry import Pose2D
from csfd.model.localization import GoalCue, LocalizationEstimate, LocalizationStatus
from csfd.model.sensing import LaserScan, OdometryReading
from csfd.modeling import pose
from csfd.modeling.localization.filter import expected_goal_bearing
from csfd.modeling.localization.matching import mirror
from tests.conftest import ETC
from tests.modeling.test_localization_lines import ANGLES, FIELD, MOUNT, scan, world_with

CONFIG = load_config(ETC, "alpha").localization
SETUP = pose.setup_from_config(CONFIG, FIELD, MOUNT)
# The odometry's own frame starts elsewhere than the field's (as a Pioneer's does).
ODO_ORIGIN = Pose2D(3.0, -1.0, 1.0)
PERIOD_S = 0.1


def odometry_at(t_s: float, moved_m: float = 0.0) -> OdometryReading:
    return OdometryReading(ODO_ORIGIN.compose(Pose2D(moved_m, 0.0, 0.0)), t_s)


def cycles(
    truth: Pose2D,
    memory: pose.PoseMemory,
    n: int,
    *,
    cue: bool = False,
    laser: bool = True,
    first: int = 1,
) -> tuple[LocalizationEstimate | None, pose.PoseMemory]:
    """`n` cycles of a robot standing at `truth`: odometry every cycle, a scan completed
    half a cycle before it, and the opponent goal's bearing if `cue`."""
    w = world_with(truth, [])
    estimate = None
    for k in range(first, first + n):
        t = PERIOD_S * k
        s = LaserScan(scan(w, truth, seed=k), ANGLES, t - 0.05) if laser else None
        bearing = expected_goal_bearing(truth, True, FIELD) + math.radians(1.0)
        cues = [GoalCue(True, bearing, t - 0.03)] if cue else []
        estimate, memory = pose.step(odometry_at(t), s, cues, memory, SETUP, t)
    return estimate, memory


def test_no_current_odometry_is_no_pose() -> None:
    memory = pose.PoseMemory.starting_at(Pose2D(-2.0, 0.5, 0.3), CONFIG)
    estimate, after = pose.step(None, None, [], memory, SETUP, 1.0)
    assert estimate is None
    assert after == memory
    stale = odometry_at(0.5)
    estimate, after = pose.step(stale, None, [], memory, SETUP, 1.0)
    assert estimate is None
    assert after == memory


def test_it_starts_at_the_start_pose_and_tracks_the_walls() -> None:
    truth = Pose2D(-2.0, 0.5, 0.3)
    memory = pose.PoseMemory.starting_at(Pose2D(-1.95, 0.47, 0.32), CONFIG)
    estimate, memory = cycles(truth, memory, 5)
    assert estimate is not None
    assert estimate.status is LocalizationStatus.TRACKING
    assert estimate.pose.point.distance_to(truth.point) < 0.01
    assert len(estimate.covariance) == 9
    assert estimate.sigma_xy_m < 0.03
    # The world model's pose carries the covariance.
    assert estimate.as_pose_estimate().covariance == estimate.covariance


def test_a_goal_cue_resolves_the_mirror() -> None:
    """Started on the mirror pose (the laser fits it as well as the truth), the goal the
    camera sees in front flips the estimate to the right half after three frames; each
    frame votes once however many cycles it stays fresh."""
    truth = Pose2D(-2.0, 0.5, 0.3)
    memory = pose.PoseMemory.starting_at(mirror(truth), CONFIG)
    estimate, memory = cycles(truth, memory, 3)
    assert estimate is not None
    assert estimate.pose.point.distance_to(mirror(truth).point) < 0.02
    # One frame's cue, fresh for three cycles, is one vote: no flip.
    w = world_with(truth, [])
    bearing = expected_goal_bearing(truth, True, FIELD)
    one_frame = [GoalCue(True, bearing, 0.38)]
    for k in (4, 5, 6):
        t = PERIOD_S * k
        s = LaserScan(scan(w, truth, seed=k), ANGLES, t - 0.05)
        estimate, memory = pose.step(odometry_at(t), s, one_frame, memory, SETUP, t)
    assert estimate is not None
    assert estimate.pose.point.distance_to(mirror(truth).point) < 0.02
    assert memory.localizer is not None
    assert len(memory.localizer.cue_votes) == 1
    estimate, memory = cycles(truth, memory, 2, cue=True, first=7)
    assert estimate is not None
    assert estimate.pose.point.distance_to(truth.point) < 0.02
    assert estimate.half_certain


def test_without_scans_it_coasts_on_odometry() -> None:
    truth = Pose2D(-2.0, 0.5, 0.3)
    memory = pose.PoseMemory.starting_at(truth, CONFIG)
    estimate, memory = cycles(truth, memory, 3)
    assert estimate is not None
    assert estimate.status is LocalizationStatus.TRACKING
    sigma_before = estimate.sigma_xy_m
    # The laser goes away; the robot drives 1 m straight on.
    for k in range(4, 14):
        t = PERIOD_S * k
        estimate, memory = pose.step(odometry_at(t, 0.1 * (k - 3)), None, [], memory, SETUP, t)
    assert estimate is not None
    assert estimate.status is LocalizationStatus.COASTING
    assert estimate.pose.point.distance_to(truth.compose(Pose2D(1.0, 0.0, 0.0)).point) < 0.01
    assert estimate.sigma_xy_m > sigma_before


def test_a_late_scan_is_applied_at_its_time() -> None:
    """A scan captured while driving and picked up two cycles later corrects the pose at its
    measuring time: the same estimate as when it had come in time, and not the one it gives
    taken as current."""
    speed = 1.5
    start = Pose2D(-2.0, 0.5, 0.3)
    w = world_with(start, [])

    def at(t_s: float) -> Pose2D:
        return start.compose(Pose2D(speed * t_s, 0.0, 0.0))

    def odo(t_s: float) -> OdometryReading:
        return odometry_at(t_s, speed * t_s)

    def scan_at(stamp_s: float) -> LaserScan:
        # Taken at one instant, as the `instant` setup reads it.
        w.set_robot_pose("me", at(stamp_s))
        return LaserScan(scan(w, at(stamp_s), seed=7), ANGLES, stamp_s)

    instant = pose.setup_from_config(
        dataclasses.replace(CONFIG, laser_revolution_s=0.0), FIELD, MOUNT
    )
    # The start is 8 cm off, so the scan's correction shows.
    guess = Pose2D(-2.06, 0.55, 0.3)
    _, base = pose.step(
        odo(0.0), None, [], pose.PoseMemory.starting_at(guess, CONFIG), instant, 0.0
    )
    captured = scan_at(0.05)
    _, in_time = pose.step(odo(0.1), captured, [], base, instant, 0.1)
    _, in_time = pose.step(odo(0.2), None, [], in_time, instant, 0.2)
    _, in_time = pose.step(odo(0.3), None, [], in_time, instant, 0.3)
    _, late = pose.step(odo(0.1), None, [], base, instant, 0.1)
    _, late = pose.step(odo(0.2), None, [], late, instant, 0.2)
    late_estimate, late = pose.step(odo(0.3), captured, [], late, instant, 0.3)
    assert late.localizer is not None
    assert in_time.localizer is not None
    a, b = in_time.localizer.estimate(), late_estimate
    assert b is not None
    assert b.matched_lines >= 2
    assert a.pose.point.distance_to(b.pose.point) < 1e-6
    assert b.pose.point.distance_to(at(0.3).point) < 0.03
    # The same scan stamped as current would pull the estimate back by 0.25 s of driving.
    relabelled = LaserScan(captured.range_m, captured.angle_rad, 0.3)
    _, wrong = pose.step(odo(0.1), None, [], base, instant, 0.1)
    _, wrong = pose.step(odo(0.2), None, [], wrong, instant, 0.2)
    _, wrong = pose.step(odo(0.3), relabelled, [], wrong, instant, 0.3)
    assert wrong.localizer is not None
    assert wrong.localizer.estimate().pose.point.distance_to(at(0.3).point) > 0.1
    # The same scan offered again in later cycles is not applied again.
    dropped = late.localizer.dropped_scans
    again, late = pose.step(odo(0.4), captured, [], late, instant, 0.4)
    assert late.localizer is not None
    assert late.localizer.dropped_scans == dropped
    # ... and 0.35 s after it, with no newer scan, the estimate is coasting.
    assert again is not None
    assert again.status is LocalizationStatus.COASTING


def test_an_odometry_reset_is_counted_and_not_taken_as_motion() -> None:
    truth = Pose2D(-2.0, 0.5, 0.3)
    memory = pose.PoseMemory.starting_at(truth, CONFIG)
    _, memory = cycles(truth, memory, 2)
    reset = OdometryReading(Pose2D(0.0, 0.0, 0.0), 0.3)
    estimate, memory = pose.step(reset, None, [], memory, SETUP, 0.3)
    assert memory.odometry_resets == 1
    assert estimate is not None
    assert estimate.pose.point.distance_to(truth.point) < 0.02


def test_a_wrong_start_is_lost_then_relocalized_by_the_global_search() -> None:
    """Started 1 m and 90 degrees off (a robot put down elsewhere than its configured start),
    the walls contradict the estimate: lost, relocalizing, then tracking at the truth."""
    truth = Pose2D(-2.0, 0.5, 0.3)
    memory = pose.PoseMemory.starting_at(Pose2D(-1.0, 0.5, 0.3 + math.pi / 2), CONFIG)
    seen: list[LocalizationStatus] = []
    estimate = None
    for k in range(1, 20):
        estimate, memory = cycles(truth, memory, 1, first=k)
        assert estimate is not None
        seen.append(estimate.status)
    assert estimate is not None
    assert LocalizationStatus.LOST in seen
    assert LocalizationStatus.RELOCALIZING in seen
    assert seen[-1] is LocalizationStatus.TRACKING
    assert estimate.pose.point.distance_to(truth.point) < 0.05
    assert abs(estimate.pose.theta_rad - truth.theta_rad) < math.radians(2.0)


@pytest.mark.parametrize("share", [0.0, 0.5])
def test_the_config_reaches_the_filter(share: float) -> None:
    changed = dataclasses.replace(CONFIG, odometry_distance_share=share)
    setup = pose.setup_from_config(changed, FIELD, MOUNT)
    assert setup.filter.distance_share == share
    assert setup.filter.lost_after_scans == CONFIG.lost_after_scans
    assert setup.timing.revolution_s == CONFIG.laser_revolution_s


def test_a_scan_newer_than_the_odometry_waits_for_the_next_reading() -> None:
    """A scan completed after the newest SIP is held for one cycle and then applied at its
    measuring time: the same estimate as when the odometry had come first."""
    speed = 1.2
    start = Pose2D(-2.0, 0.5, 0.3)
    w = world_with(start, [])
    instant = pose.setup_from_config(
        dataclasses.replace(CONFIG, laser_revolution_s=0.0), FIELD, MOUNT
    )

    def odo(t_s: float) -> OdometryReading:
        return odometry_at(t_s, speed * t_s)

    truth_at = start.compose(Pose2D(speed * 0.15, 0.0, 0.0))
    w.set_robot_pose("me", truth_at)
    ahead = LaserScan(scan(w, truth_at, seed=3), ANGLES, 0.15)
    guess = Pose2D(-2.05, 0.55, 0.3)
    _, base = pose.step(
        odo(0.0), None, [], pose.PoseMemory.starting_at(guess, CONFIG), instant, 0.0
    )
    _, held = pose.step(odo(0.1), ahead, [], base, instant, 0.16)
    assert held.waiting_scan is ahead
    assert held.localizer is not None
    assert held.localizer.last_scan_s < 0.15
    estimate, held = pose.step(odo(0.2), None, [], held, instant, 0.26)
    assert held.waiting_scan is None
    _, in_order = pose.step(odo(0.1), None, [], base, instant, 0.1)
    _, in_order = pose.step(odo(0.2), ahead, [], in_order, instant, 0.2)
    assert estimate is not None
    assert in_order.localizer is not None
    assert estimate.matched_lines >= 2
    expected = in_order.localizer.estimate().pose
    assert estimate.pose.point.distance_to(expected.point) < 1e-9
    assert estimate.pose.point.distance_to(start.compose(Pose2D(speed * 0.2, 0, 0)).point) < 0.02


def test_scans_faster_than_the_sips_are_applied_every_cycle() -> None:
    """The LMS200 streams a scan every 26.7 ms, the base a SIP every 100 ms: the newest scan
    is nearly always younger than the newest SIP. The held scan must still be applied in the
    next cycle (not be replaced by the next too-young scan for ever): the filter tracks."""
    truth = Pose2D(-2.0, 0.5, 0.3)
    w = world_with(truth, [])
    memory = pose.PoseMemory.starting_at(truth, CONFIG)
    estimate = None
    applied = []
    for k in range(1, 21):
        sip_s = PERIOD_S * k
        now = sip_s + 0.03  # the cycle runs 30 ms after the SIP came
        newest_scan_s = sip_s + 0.027  # completed after the SIP
        s = LaserScan(scan(w, truth, seed=k), ANGLES, newest_scan_s)
        estimate, memory = pose.step(odometry_at(sip_s), s, [], memory, SETUP, now)
        assert memory.localizer is not None
        applied.append(memory.localizer.last_scan_s)
    assert estimate is not None
    assert estimate.status is LocalizationStatus.TRACKING
    # One scan applied per cycle from the second on, each the one held from the cycle before.
    assert len(set(applied[1:])) == len(applied) - 1


def test_the_kickoff_whistle_puts_a_mirrored_estimate_into_the_own_half() -> None:
    """Every robot stands in its own half at a kick-off: an estimate tracking the mirror pose
    (deep in the opponent half: the laser fits it as well) is flipped, one in the own half
    stays, and both are then certain of their half."""
    truth = Pose2D(-2.0, 0.5, 0.3)
    wrong = pose.PoseMemory.starting_at(mirror(truth), CONFIG)
    right = pose.PoseMemory.starting_at(truth, CONFIG)
    _, wrong = cycles(truth, wrong, 3)
    _, right = cycles(truth, right, 3)
    w = world_with(truth, [])
    results = []
    for memory in (wrong, right):
        s = LaserScan(scan(w, truth, seed=9), ANGLES, 0.35)
        estimate, _ = pose.step(odometry_at(0.4), s, [], memory, SETUP, 0.4, own_half=True)
        assert estimate is not None
        results.append(estimate)
    for estimate in results:
        assert estimate.pose.point.distance_to(truth.point) < 0.02
        assert estimate.half_certain


def test_the_kickoff_whistle_turns_a_waiting_candidate_into_the_own_half() -> None:
    """Lost, with a global candidate in the opponent half waiting for its confirming scans:
    the whistle replaces it by its mirror (the same scans fit it), which is confirmed."""
    truth = Pose2D(-2.0, 0.5, 0.3)
    memory = pose.PoseMemory.starting_at(Pose2D(-1.0, 0.5, 0.3 + math.pi / 2), CONFIG)
    k = 0
    while memory.localizer is None or memory.localizer.pending is None:
        k += 1
        assert k < 20
        _, memory = cycles(truth, memory, 1, first=k)
    assert memory.localizer is not None
    assert memory.localizer.pending is not None
    # Make the waiting candidate the mirror one, as the global search may.
    wrong = replace_pending_with_mirror(memory)
    w = world_with(truth, [])
    estimate = None
    for j in range(k + 1, k + 6):
        t = PERIOD_S * j
        s = LaserScan(scan(w, truth, seed=j), ANGLES, t - 0.05)
        estimate, wrong = pose.step(odometry_at(t), s, [], wrong, SETUP, t, own_half=True)
    assert estimate is not None
    assert estimate.status is LocalizationStatus.TRACKING
    assert estimate.pose.point.distance_to(truth.point) < 0.05


def replace_pending_with_mirror(memory: pose.PoseMemory) -> pose.PoseMemory:
    """The memory with its waiting candidate in the opponent half (x > 0)."""
    state = memory.localizer
    assert state is not None
    assert state.pending is not None
    pending = dataclasses.replace(state.pending, pose=mirror(state.pending.pose))
    if pending.pose.x_m < 0.0:  # the search's own candidate was the opponent-half one
        pending = state.pending
    return dataclasses.replace(memory, localizer=dataclasses.replace(state, pending=pending))


def test_a_held_scan_outlives_a_late_cycle() -> None:
    """On a loaded machine the next cycle may come 0.6 s late: the scan held for it (measured
    after the SIP of its cycle) is still applied, at its time."""
    truth = Pose2D(-2.0, 0.5, 0.3)
    w = world_with(truth, [])
    memory = pose.PoseMemory.starting_at(truth, CONFIG)
    _, memory = cycles(truth, memory, 2)
    held = LaserScan(scan(w, truth, seed=5), ANGLES, 0.227)  # after the SIP of 0.2
    _, memory = pose.step(odometry_at(0.2), held, [], memory, SETUP, 0.23)
    assert memory.waiting_scan is held
    assert memory.localizer is not None
    dropped = memory.localizer.dropped_scans
    _, memory = pose.step(odometry_at(0.8), None, [], memory, SETUP, 0.83)  # 0.6 s late
    assert memory.localizer is not None
    assert memory.localizer.last_scan_s == 0.227
    assert memory.localizer.dropped_scans == dropped  # applied, not dropped as too old
    assert memory.waiting_scan is None
