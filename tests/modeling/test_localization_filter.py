"""The pose filter on scripted trajectories in the simulated world (virtual time)."""

from __future__ import annotations

import math
import statistics

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from csfd.model.geometry import Point, Pose2D, wrap_angle
from csfd.model.localization import GoalCue, LocalizationStatus
from csfd.model.sensing import LaserScan, OdometryReading
from csfd.modeling.localization._kernels import propagate_covariance
from csfd.modeling.localization.filter import (
    LocalizationSetup,
    Localizer,
    _update,
    apply_goal_cue,
    correct_scan,
    expected_goal_bearing,
    predict_covariance_reference,
    predict_odometry,
    step,
    update_reference,
)
from csfd.modeling.localization.lines import extract_lines
from csfd.modeling.localization.matching import associate, mirror
from csfd.modeling.localization.timing import ScanTiming
from csfd.sim.localization_route import (
    FigureEight,
    RouteConfig,
    RouteRun,
    Tour,
    drive,
    kidnap_trial,
)
from tests.modeling.test_localization_lines import ANGLES, FIELD, MOUNT, scan, world_with

# The scans made here by hand are taken at one instant (the routes sweep like an LMS200).
SETUP = LocalizationSetup.for_field(FIELD, MOUNT, timing=ScanTiming(0.0))
ORIGIN = Pose2D(0.0, 0.0, 0.0)


def start(pose: Pose2D, sigma_xy_m: float = 0.05, stamp_s: float = 0.0) -> Localizer:
    return Localizer.starting_at(pose, sigma_xy_m, math.radians(2.0), stamp_s, ORIGIN)


def error_m(state: Localizer, truth: Pose2D) -> float:
    return state.estimate().pose.point.distance_to(truth.point)


def test_a_figure_eight_at_top_speed_among_robots_stays_within_centimetres() -> None:
    config = RouteConfig(duration_s=40.0)
    run = drive(FIELD, FigureEight(FIELD, config.speed_m_s), config)
    loc, odo = run.localization, run.odometry
    assert loc.rms_xy_m < 0.03
    assert loc.rms_theta_deg < 1.0
    assert loc.max_xy_m < 0.10
    assert loc.lost_share == 0.0
    # The odometry alone (3 % scale error, drift) is off by decimetres to metres.
    assert odo.rms_xy_m > 10 * loc.rms_xy_m
    assert odo.max_xy_m > 0.5


def test_fast_turns_on_the_spot_between_straight_runs_stay_within_centimetres() -> None:
    """Turns at 3 rad/s that start and stop between two odometry readings: the pose at a
    scan's instant is a guess there, and the filter must not trust it as exact."""
    config = RouteConfig(duration_s=40.0, seed=1)
    run = drive(FIELD, Tour(FIELD, config.speed_m_s, 3.0, 1, config.duration_s), config)
    loc = run.localization
    assert loc.rms_xy_m < 0.03
    assert loc.rms_theta_deg < 1.0
    assert loc.max_xy_m < 0.10
    assert loc.lost_share == 0.0


def test_a_stationary_robot_with_a_wrong_start_converges() -> None:
    truth = Pose2D(-2.0, 0.5, 0.3)
    w = world_with(truth, [Point(0.0, 0.0), Point(1.0, 1.5)])
    state = Localizer.starting_at(Pose2D(-1.9, 0.42, 0.36), 0.15, math.radians(5.0), 0.0, ORIGIN)
    for k in range(1, 6):
        state = predict_odometry(OdometryReading(ORIGIN, 0.1 * k), state, SETUP)
        state = correct_scan(
            LaserScan(scan(w, truth, seed=k), ANGLES, 0.1 * k - 0.05), state, SETUP
        )
    est = state.estimate()
    assert est.status is LocalizationStatus.TRACKING
    assert error_m(state, truth) < 0.01
    assert abs(math.remainder(est.pose.theta_rad - truth.theta_rad, 2 * math.pi)) < math.radians(
        0.3
    )
    # The covariance floor: never more certain than the model allows.
    assert est.sigma_xy_m > 0.005


def test_a_late_scan_is_applied_at_its_capture_time() -> None:
    """Driving at 1.5 m/s, a scan taken at 0.05 s arrives after the odometry of 0.1 and
    0.2 s: applied at its stamp and replayed, it gives what applying it in time gives, and
    not what it gives taken as current."""
    v = 1.5

    def truth_at(t: float) -> Pose2D:
        return Pose2D(-3.0 + v * t, 0.4, 0.0)

    def odo_at(t: float) -> Pose2D:
        return Pose2D(v * t, 0.0, 0.0)

    guess = Pose2D(-3.1, 0.45, 0.02)
    w = world_with(truth_at(0.05), [])
    r = scan(w, truth_at(0.05))
    # Both start driving at the same speed since -0.1 s (the odometry rate is known).
    first = Localizer.starting_at(guess, 0.1, math.radians(3.0), -0.1, odo_at(-0.1))
    first = predict_odometry(OdometryReading(odo_at(0.0), 0.0), first, SETUP)
    in_time = predict_odometry(OdometryReading(odo_at(0.05), 0.05), first, SETUP)
    in_time = correct_scan(LaserScan(r, ANGLES, 0.05), in_time, SETUP)
    late = as_current = first
    for t in (0.1, 0.2):
        in_time = predict_odometry(OdometryReading(odo_at(t), t), in_time, SETUP)
        late = predict_odometry(OdometryReading(odo_at(t), t), late, SETUP)
        as_current = predict_odometry(OdometryReading(odo_at(t), t), as_current, SETUP)
    late = correct_scan(LaserScan(r, ANGLES, 0.05), late, SETUP)
    as_current = correct_scan(LaserScan(r, ANGLES, 0.2), as_current, SETUP)
    a, b = in_time.estimate(), late.estimate()
    assert b.stamp_s == pytest.approx(0.2)
    assert b.pose.x_m == pytest.approx(a.pose.x_m, abs=1e-9)
    assert b.pose.y_m == pytest.approx(a.pose.y_m, abs=1e-9)
    assert b.covariance == pytest.approx(a.covariance, abs=1e-12)
    assert [e.stamp_s for e in in_time.history] == pytest.approx([-0.1, 0.0, 0.05, 0.1, 0.2])
    assert error_m(late, truth_at(0.2)) < 0.01
    # The same scan taken as current pulls the pose back to where it was 0.15 s ago.
    assert error_m(as_current, truth_at(0.2)) > 0.1


def test_a_scan_newer_than_the_odometry_is_placed_at_the_odometry_rate() -> None:
    v = 1.0
    state = start(Pose2D(-3.0, 0.4, 0.0))
    for t in (0.1, 0.2):
        state = predict_odometry(OdometryReading(Pose2D(v * t, 0.0, 0.0), t), state, SETUP)
    truth = Pose2D(-3.0 + v * 0.28, 0.4, 0.0)  # 80 ms after the newest odometry
    w = world_with(truth, [])
    ahead = correct_scan(LaserScan(scan(w, truth), ANGLES, 0.28), state, SETUP)
    assert ahead.dropped_scans == 0
    # The estimate is now for the scan's instant, 8 cm on from the newest odometry's.
    assert ahead.estimate().stamp_s == pytest.approx(0.28)
    assert error_m(ahead, truth) < 0.01
    ahead = predict_odometry(OdometryReading(Pose2D(v * 0.3, 0.0, 0.0), 0.3), ahead, SETUP)
    assert error_m(ahead, Pose2D(-3.0 + v * 0.3, 0.4, 0.0)) < 0.01
    far_scan = LaserScan(scan(w, truth), ANGLES, 0.5)
    too_far = correct_scan(far_scan, state, SETUP)
    assert too_far.dropped_scans == 1
    # Offered again by `step` once the odometry caught up, it is taken.
    _, caught_up = step(OdometryReading(Pose2D(v * 0.3, 0.0, 0.0), 0.3), far_scan, too_far, SETUP)
    assert caught_up.last_scan_s == 0.5
    assert caught_up.dropped_scans == 1


def test_a_scan_older_than_the_history_or_out_of_order_is_dropped() -> None:
    truth = Pose2D(-1.0, 0.0, 0.0)
    w = world_with(truth, [])
    state = start(truth)
    for k in range(1, 11):
        state = predict_odometry(OdometryReading(ORIGIN, 0.1 * k), state, SETUP)
    # The history reaches 0.5 s back from the newest odometry (1.0 s).
    too_old = correct_scan(LaserScan(scan(w, truth), ANGLES, 0.45), state, SETUP)
    assert too_old.dropped_scans == 1
    assert too_old.history == state.history
    state = correct_scan(LaserScan(scan(w, truth), ANGLES, 0.75), state, SETUP)
    assert state.dropped_scans == 0
    before = state
    state = correct_scan(LaserScan(scan(w, truth), ANGLES, 0.7), state, SETUP)  # out of order
    assert state.dropped_scans == 1
    assert state.history == before.history


def test_a_scan_without_walls_coasts_on_odometry() -> None:
    truth = Pose2D(-1.0, 0.0, 0.0)
    state = start(truth)
    sigma0 = state.estimate().sigma_xy_m
    for k in range(1, 6):
        odo = Pose2D(0.1 * k, 0.0, 0.0)
        state = predict_odometry(OdometryReading(odo, 0.1 * k), state, SETUP)
        blind = LaserScan(np.full(361, np.nan), ANGLES, 0.1 * k - 0.01)
        est, state = step(None, blind, state, SETUP)
    assert est.status is LocalizationStatus.COASTING
    assert est.pose.x_m == pytest.approx(-0.5, abs=1e-9)
    assert est.sigma_xy_m > sigma0


def test_only_parallel_walls_correct_only_across_them() -> None:
    """Facing along the field in the middle with the ends out of range: the side walls fix
    y and the heading, not x."""
    truth = Pose2D(0.0, 0.3, 0.0)
    w = world_with(truth, [])
    r = scan(w, truth)
    r[np.abs(ANGLES) < math.radians(60.0)] = np.nan  # the far end blocked
    guess = Pose2D(0.08, 0.36, 0.03)
    state = Localizer.starting_at(guess, 0.1, math.radians(3.0), 0.0, ORIGIN)
    state = predict_odometry(OdometryReading(ORIGIN, 0.1), state, SETUP)
    state = correct_scan(LaserScan(r, ANGLES, 0.05), state, SETUP)
    est = state.estimate()
    assert est.matched_lines == 2
    assert est.pose.y_m == pytest.approx(truth.y_m, abs=0.01)
    assert abs(est.pose.theta_rad) < math.radians(0.5)
    assert est.pose.x_m == pytest.approx(guess.x_m, abs=0.01)
    assert est.covariance[0] > 0.09**2  # x stays as uncertain as before


def test_continuity_keeps_the_right_half_on_a_route() -> None:
    """Every scan fits the mirror pose as well as the truth; driving all over the field the
    filter never swaps (it would show as metres of error)."""
    config = RouteConfig(duration_s=20.0, goal_cues=False, seed=3)
    run = drive(FIELD, FigureEight(FIELD, config.speed_m_s), config)
    assert run.localization.max_xy_m < 0.1


def test_the_camera_flips_a_wrong_half_and_confirms_a_right_one() -> None:
    truth = Pose2D(-2.0, 0.5, 0.3)
    w = world_with(truth, [])
    wrong = start(mirror(truth))
    right = start(truth)
    seen = expected_goal_bearing(truth, True, FIELD)  # the opponent goal, ahead
    for k in range(1, 4):
        t = 0.1 * k
        cue = GoalCue(True, seen + math.radians(1.0), t - 0.05)
        for name in ("wrong", "right"):
            state = wrong if name == "wrong" else right
            state = predict_odometry(OdometryReading(ORIGIN, t), state, SETUP)
            state = correct_scan(LaserScan(scan(w, truth, seed=k), ANGLES, t - 0.05), state, SETUP)
            state = apply_goal_cue(cue, state, SETUP)
            if name == "wrong":
                wrong = state
            else:
                right = state
        if k < 3:  # the mirror fits the laser as well: tracked, until the third cue
            assert error_m(wrong, mirror(truth)) < 0.02
    assert error_m(wrong, truth) < 0.02
    assert error_m(right, truth) < 0.02
    assert wrong.estimate().half_certain
    assert right.estimate().half_certain


def test_a_kidnap_is_detected_and_recovered() -> None:
    """Ten kidnaps (1 m, 90 deg, no odometry): each is flagged lost within a second and
    recovered in the run; the median recovery is within the issue's 2 s."""
    results = [kidnap_trial(FIELD, seed) for seed in range(10)]
    detected = [r.detected_s for r in results]
    assert all(d is not None and d <= 1.0 for d in detected), detected
    times = [r.recovery_s for r in results]
    assert all(t is not None for t in times), times
    assert statistics.median(t for t in times if t is not None) <= 2.0


def test_a_malformed_scan_is_dropped_with_one_warning(caplog: pytest.LogCaptureFixture) -> None:
    state = start(Pose2D(-1.0, 0.0, 0.0))
    state = predict_odometry(OdometryReading(ORIGIN, 0.1), state, SETUP)
    with caplog.at_level("WARNING"):
        after = correct_scan(LaserScan(np.full(181, 3.0), ANGLES, 0.05), state, SETUP)
    assert after.dropped_scans == 1
    assert after.history == state.history
    bad_angles = ANGLES.copy()
    bad_angles[7] = np.nan
    with caplog.at_level("WARNING"):
        after = correct_scan(LaserScan(np.full(361, 3.0), bad_angles, 0.06), after, SETUP)
    assert after.dropped_scans == 2
    assert after.history == state.history
    assert [r.getMessage() for r in caplog.records] == [
        "laser scan dropped: (181,) ranges for (361,) angles (0 not finite), stamp 0.05",
        "laser scan dropped: (361,) ranges for (361,) angles (1 not finite), stamp 0.06",
    ]


def test_an_odometry_reset_is_not_taken_as_motion() -> None:
    truth = Pose2D(-1.0, 0.0, 0.0)
    state = start(truth)
    state = predict_odometry(OdometryReading(Pose2D(0.05, 0.0, 0.0), 0.1), state, SETUP)
    # The base restarted: its odometry frame is back at 3.0 m away from where it was.
    state = predict_odometry(OdometryReading(Pose2D(3.05, 0.0, 0.0), 0.2), state, SETUP)
    state = predict_odometry(OdometryReading(Pose2D(3.10, 0.0, 0.0), 0.3), state, SETUP)
    assert state.estimate().pose.x_m == pytest.approx(-0.9, abs=1e-9)


def test_after_five_blind_seconds_the_walls_are_found_again() -> None:
    """7.5 m driven on odometry alone (the laser sees nothing), then the walls pull the
    estimate back, without a relocalization, to what the same route gives never blind."""
    config = RouteConfig(duration_s=15.0, blind_s=(5.0, 10.0))
    run = drive(FIELD, FigureEight(FIELD, config.speed_m_s), config)
    seeing = drive(FIELD, FigureEight(FIELD, config.speed_m_s), RouteConfig(duration_s=15.0))

    def error(r: RouteRun) -> np.ndarray:
        return np.hypot(r.estimate[:, 0] - r.truth[:, 0], r.estimate[:, 1] - r.truth[:, 1])

    blind = (run.time_s >= 5.0) & (run.time_s < 10.0)
    after = run.time_s >= 10.5
    assert error(run)[blind].max() > 0.1  # the odometry did drift
    assert not run.lost.any()
    assert error(run)[after].max() <= error(seeing)[after].max() + 0.005
    assert np.sqrt(np.mean(error(run)[after] ** 2)) < 0.03


def test_the_odometry_scale_error_is_learnt() -> None:
    """Driving at 1 m/s on odometry that counts 3 % too far, the filter learns the scale
    (1 / 1.03) from the walls."""
    w = world_with(Pose2D(-3.0, 0.5, 0.0), [])
    state = start(Pose2D(-3.0, 0.5, 0.0))
    for k in range(1, 61):
        t = 0.1 * k
        state = predict_odometry(OdometryReading(Pose2D(1.03 * t, 0.0, 0.0), t), state, SETUP)
        here = Pose2D(-3.0 + t, 0.5, 0.0)
        state = correct_scan(LaserScan(scan(w, here, seed=k), ANGLES, t), state, SETUP)
    assert state.latest.mean[3] == pytest.approx(1.0 / 1.03, abs=0.005)
    assert error_m(state, Pose2D(3.0, 0.5, 0.0)) < 0.01


def test_walls_cut_into_pieces_by_robots_do_not_count_against_the_estimate() -> None:
    """Facing along the field with robots in front of both side walls, each wall comes in
    several pieces: one per wall is matched, the other pieces fit the same lines. They are
    not walls seen from elsewhere: the filter keeps tracking (it was lost here, and so was
    the goalkeeper of a fast match, standing still in its goal)."""
    truth = Pose2D(-3.8, 0.0, 0.0)
    w = world_with(
        truth, [Point(-2.5, 1.8), Point(-1.0, 1.8), Point(-2.0, -1.8), Point(-0.5, -1.8)]
    )
    state = start(truth, 0.02)
    for k in range(1, 9):
        state = predict_odometry(OdometryReading(ORIGIN, 0.1 * k), state, SETUP)
        state = correct_scan(
            LaserScan(scan(w, truth, seed=k), ANGLES, 0.1 * k - 0.05), state, SETUP
        )
        assert state.status is LocalizationStatus.TRACKING
    assert error_m(state, truth) < 0.01


def test_a_corner_seen_with_its_walls_swapped_is_lost_and_found() -> None:
    """In a corner the two walls in view fit a pose turned by about a right angle too, one
    wall matched and the other explained by nothing. Found in a fast match: a robot pressed
    into the corner beside its own goal tracked such a pose (heading 1.7 rad off, 0.35 m)
    for a minute, because one unexplained wall did not count against it."""
    truth = Pose2D(-4.0644, -2.1324, -2.5195)
    w = world_with(truth, [])
    wrong = Pose2D(-3.7251, -2.0653, -0.8193)
    # Its uncertainty then (the heading's grown by a turn the wheels counted while stalled).
    state = Localizer.starting_at(wrong, 0.027, 0.125, 0.0, ORIGIN)
    statuses = []
    for k in range(1, 16):
        state = predict_odometry(OdometryReading(ORIGIN, 0.1 * k), state, SETUP)
        state = correct_scan(
            LaserScan(scan(w, truth, seed=k), ANGLES, 0.1 * k - 0.05), state, SETUP
        )
        statuses.append(state.status)
    assert LocalizationStatus.LOST in statuses
    assert state.status is LocalizationStatus.TRACKING
    assert error_m(state, truth) < 0.02
    assert abs(state.estimate().pose.theta_rad - truth.theta_rad) < math.radians(2.0)


@pytest.mark.parametrize(
    "truth",
    [Pose2D(-4.40, 0.55, 1.2), Pose2D(0.5, -1.0, 0.3), Pose2D(-3.9, -2.0, 2.4)],
)
def test_wheels_slipping_through_a_turn_without_a_stall_flag_keep_the_pose(truth: Pose2D) -> None:
    """The body turns at half the rate the wheels count, and the SIP says nothing (the
    wheels were not held, they slipped: a real base on carpet, or the goalkeeper's flippers
    dragging along its goal post in a fast match, where its heading ran 25 degrees off and
    it relocalized onto a wrong pose). The walls are the better witness: the filter keeps
    the pose the scans show, never lost."""
    w = world_with(truth, [])
    state = start(truth, 0.01)
    rate_rad_s = math.radians(60.0)  # what the odometry counts; the body turns half of it
    errors, headings, statuses = [], [], []
    for k in range(1, 41):
        t = 0.1 * k
        odo = Pose2D(0.0, 0.0, wrap_angle(rate_rad_s * t))
        state = predict_odometry(OdometryReading(odo, t), state, SETUP)
        here = Pose2D(truth.x_m, truth.y_m, wrap_angle(truth.theta_rad + 0.5 * rate_rad_s * t))
        w.set_robot_pose("me", here)
        state = correct_scan(LaserScan(scan(w, here, seed=k), ANGLES, t), state, SETUP)
        est = state.estimate().pose
        errors.append(est.point.distance_to(here.point))
        headings.append(abs(wrap_angle(est.theta_rad - here.theta_rad)))
        statuses.append(state.status)
    assert max(errors) < 0.05, max(errors)
    assert max(headings) < math.radians(5.0), math.degrees(max(headings))
    assert LocalizationStatus.LOST not in statuses


def test_a_robot_pushed_by_another_stays_tracking() -> None:
    """Pushed 25 cm and turned 6 degrees between two scans with no odometry at all (an
    opponent's push in a fast match; the walls then fit nothing near the prediction and the
    robot went lost and relocalized, once onto a wrong pose)."""
    before = Pose2D(-3.35, -0.44, -0.04)
    after = Pose2D(-3.45, -0.67, 0.06)
    w = world_with(before, [])
    state = start(before, 0.01)
    for k in range(1, 21):
        truth = before if k < 5 else after
        w.set_robot_pose("me", truth)
        state = predict_odometry(OdometryReading(ORIGIN, 0.1 * k), state, SETUP)
        state = correct_scan(LaserScan(scan(w, truth, seed=k), ANGLES, 0.1 * k), state, SETUP)
        assert state.status is LocalizationStatus.TRACKING
    assert error_m(state, after) < 0.01
    assert abs(state.estimate().pose.theta_rad - after.theta_rad) < math.radians(0.5)


@settings(max_examples=80, deadline=None)
@given(
    sigmas=st.lists(st.floats(1e-4, 1.0), min_size=4, max_size=4),
    corr=st.floats(-0.9, 0.9), theta=st.floats(-math.pi, math.pi),
    jac=st.lists(st.floats(-2.0, 2.0), min_size=4, max_size=4),
    qd=st.floats(0.0, 0.01), qt=st.floats(0.0, 0.01), walk=st.floats(0.0, 1e-5),
)  # fmt: skip
def test_the_compiled_covariance_step_is_the_matrix_products(
    sigmas: list[float], corr: float, theta: float, jac: list[float], qd: float, qt: float,
    walk: float,
) -> None:  # fmt: skip
    d = np.diag(sigmas)
    r = np.eye(4)
    r[0, 2] = r[2, 0] = r[1, 3] = r[3, 1] = corr
    cov = tuple((d @ r @ d).ravel().tolist())
    args = ((jac[0], jac[1]), (jac[2], jac[3]), (math.cos(theta), math.sin(theta)), (qd, qt, walk))
    fast = propagate_covariance(np.array(cov), *args)
    slow = predict_covariance_reference(cov, *args)
    assert fast.tolist() == pytest.approx(list(slow), rel=1e-12, abs=1e-15)


@settings(max_examples=60, deadline=None)
@given(
    x=st.floats(-4.0, 4.0), y=st.floats(-2.0, 2.0), theta=st.floats(-math.pi, math.pi),
    dx=st.floats(-0.1, 0.1), dy=st.floats(-0.1, 0.1), dtheta=st.floats(-0.05, 0.05),
    scale_sigma=st.floats(0.001, 0.1),
)  # fmt: skip
def test_the_compiled_update_is_the_matrix_one(
    x: float, y: float, theta: float, dx: float, dy: float, dtheta: float, scale_sigma: float
) -> None:
    truth = Pose2D(x, y, theta)
    segs = extract_lines(scan(world_with(truth, []), truth), ANGLES, MOUNT)
    guess = Pose2D(x + dx, y + dy, theta + dtheta)
    cov3 = np.diag([0.1**2, 0.1**2, 0.1**2])
    matches = associate(segs, guess, cov3, SETUP.model)
    assume(matches)
    cov = np.diag([0.1**2, 0.1**2, 0.1**2, scale_sigma**2])
    cov[0, 3] = cov[3, 0] = 0.3 * 0.1 * scale_sigma
    mean = (guess.x_m, guess.y_m, guess.theta_rad, 1.0)
    fast = _update(mean, tuple(cov.ravel().tolist()), matches)
    slow = update_reference(mean, tuple(cov.ravel().tolist()), matches)
    assert fast[0] == pytest.approx(slow[0], rel=1e-9, abs=1e-12)
    assert fast[1] == pytest.approx(slow[1], rel=1e-7, abs=1e-15)
