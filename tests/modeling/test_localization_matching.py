"""Scan segments matched to the field model: near a prediction and globally."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from csfd.model.geometry import Point, Pose2D
from csfd.modeling.localization.lines import (
    LineExtractionParams,
    extract_lines,
    scan_points_in_robot_frame,
)
from csfd.modeling.localization.matching import (
    associate,
    associate_counting,
    associate_counting_reference,
    global_candidates,
    mirror,
)
from tests.modeling.test_localization_lines import ANGLES, FIELD, MODEL, MOUNT, scan, world_with

PRIOR = np.diag([0.1**2, 0.1**2, math.radians(5.0) ** 2])
# Four robots, none within a robot's reach of the poses below.
CROWD = [Point(-0.5, 0.8), Point(0.8, -1.2), Point(1.5, 1.2), Point(2.0, -0.5)]


def test_a_pose_and_its_mirror_see_the_same_scan() -> None:
    pose = Pose2D(-1.3, 0.7, 0.4)
    a = scan(world_with(pose, []), pose, noise_m=0.0)
    b = scan(world_with(mirror(pose), []), mirror(pose), noise_m=0.0)
    assert np.allclose(a, b, equal_nan=True, atol=1e-9)


@pytest.mark.parametrize(
    ("truth", "offset"),
    [
        (Pose2D(-2.0, 0.5, 0.3), Pose2D(0.12, -0.08, math.radians(4.0))),
        (Pose2D(3.0, -1.5, 2.5), Pose2D(-0.1, 0.1, math.radians(-6.0))),
        (Pose2D(0.0, 0.0, -1.6), Pose2D(0.15, 0.0, math.radians(3.0))),
    ],
)
def test_matches_near_a_wrong_prediction_give_the_lines_the_truth_sees(
    truth: Pose2D, offset: Pose2D
) -> None:
    segs = extract_lines(scan(world_with(truth, CROWD), truth), ANGLES, MOUNT)
    guess = Pose2D(
        truth.x_m + offset.x_m, truth.y_m + offset.y_m, truth.theta_rad + offset.theta_rad
    )
    matches = associate(segs, guess, PRIOR, MODEL)
    at_truth = associate(segs, truth, PRIOR, MODEL)
    assert len(matches) >= 2
    assert {m.model_index for m in matches} == {m.model_index for m in at_truth}
    # The innovation at the truth is only the fit's noise (3 sigma of the segment's own).
    for m in at_truth:
        assert abs(m.innovation[0]) < 3.0 * math.sqrt(m.segment.var_alpha) + 1e-4
        assert abs(m.innovation[1]) < 3.0 * math.sqrt(m.segment.var_r) + 1e-3


def test_a_segment_on_a_model_line_but_off_its_segment_is_not_matched() -> None:
    truth = Pose2D(-2.0, 0.5, 0.3)
    segs = extract_lines(scan(world_with(truth, []), truth), ANGLES, MOUNT)
    (back,) = [s for s in segs if abs(s.r_m - 7.0) < 0.02]  # the opponent goal's back wall
    at_truth = {m.segment: m.model_index for m in associate(segs, truth, PRIOR, MODEL)}
    assert MODEL.length_m[at_truth[back]] == FIELD.goal_width_m
    # Predicted 0.5 m short of the truth, the back wall lies on the end walls' line (x = 4.5)
    # but in the goal mouth, where there is no wall: no match.
    short = Pose2D(truth.x_m - 0.5, truth.y_m, truth.theta_rad)
    sure = np.diag([0.01**2, 0.01**2, math.radians(0.5) ** 2])
    assert back not in {m.segment for m in associate(segs, short, sure, MODEL)}


@pytest.mark.parametrize(
    "truth",
    [
        Pose2D(-2.0, 0.5, 0.3),
        Pose2D(3.2, -1.4, 2.4),
        Pose2D(0.5, 1.5, -2.0),
        Pose2D(-3.5, -0.5, 2.5),
    ],
)
def test_the_global_search_finds_the_pose_and_its_mirror_among_robots(truth: Pose2D) -> None:
    r = scan(world_with(truth, CROWD, Point(truth.x_m + 1.0, truth.y_m)), truth)
    segs = extract_lines(r, ANGLES, MOUNT)
    pts, _, _ = scan_points_in_robot_frame(r, ANGLES, MOUNT, LineExtractionParams())
    cands = global_candidates(segs, pts, MODEL, FIELD.half_length_m, FIELD.half_width_m)

    def found(target: Pose2D) -> float | None:
        for c in cands:
            near = c.pose.point.distance_to(target.point) < 0.03
            if (
                near
                and abs(math.remainder(c.pose.theta_rad - target.theta_rad, 2 * math.pi)) < 0.01
            ):
                return c.score
        return None

    here, there = found(truth), found(mirror(truth))
    assert here is not None
    assert there is not None
    assert here == pytest.approx(there, abs=0.05)
    assert here >= 0.95 * cands[0].score


def test_a_scan_of_one_wall_gives_no_global_candidate() -> None:
    truth = Pose2D(0.0, 1.5, math.pi / 2)  # facing the left wall from 1 m, other walls out of view
    w = world_with(truth, [])
    r = scan(w, truth)
    r[np.abs(ANGLES) > math.radians(40.0)] = np.nan
    segs = extract_lines(r, ANGLES, MOUNT)
    pts, _, _ = scan_points_in_robot_frame(r, ANGLES, MOUNT, LineExtractionParams())
    assert len(segs) == 1
    assert global_candidates(segs, pts, MODEL, FIELD.half_length_m, FIELD.half_width_m) == ()


@settings(max_examples=60, deadline=None)
@given(
    x=st.floats(-4.2, 4.2), y=st.floats(-2.2, 2.2), theta=st.floats(-math.pi, math.pi),
    dx=st.floats(-0.4, 0.4), dy=st.floats(-0.4, 0.4), dtheta=st.floats(-0.5, 0.5),
    sigma=st.floats(0.005, 0.3),
)  # fmt: skip
def test_the_array_association_is_the_reference_loops(
    x: float, y: float, theta: float, dx: float, dy: float, dtheta: float, sigma: float
) -> None:
    """Every segment against every model line in arrays gives what the loop over segments
    gives: the same matches, innovations and counts, from right and wrong predictions."""
    truth = Pose2D(x, y, theta)
    others = [p for p in CROWD if p.distance_to(truth.point) > 0.6]
    segs = extract_lines(scan(world_with(truth, others), truth), ANGLES, MOUNT)
    guess = Pose2D(x + dx, y + dy, theta + dtheta)
    cov = np.diag([sigma**2, sigma**2, (2.0 * sigma) ** 2])
    fast, fast_fitting = associate_counting(segs, guess, cov, MODEL)
    slow, slow_fitting = associate_counting_reference(segs, guess, cov, MODEL)
    assert fast_fitting == slow_fitting
    assert [(m.model_index, m.segment) for m in fast] == [(m.model_index, m.segment) for m in slow]
    for a, b in zip(fast, slow, strict=True):
        assert a.innovation == pytest.approx(b.innovation, abs=1e-12)
        assert a.mahalanobis2 == pytest.approx(b.mahalanobis2, rel=1e-9)
        assert a.jacobian == b.jacobian
        assert a.noise == b.noise
