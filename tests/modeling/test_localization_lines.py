"""Wall segments from scans ray-cast in the simulated world at known poses."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import example, given, settings
from hypothesis import strategies as st

from csfd.config import load_config
from csfd.model.geometry import Point, Pose2D
from csfd.modeling.localization._kernels import run_bounds
from csfd.modeling.localization.field_model import field_model
from csfd.modeling.localization.lines import (
    LineExtractionParams,
    LineSegment,
    Sweep,
    _runs,
    extract_lines,
    extract_lines_reference,
    scan_points_in_robot_frame,
)
from csfd.sim.world import World, field_segments
from tests.conftest import ETC

FIELD = load_config(ETC, "alpha").field
MODEL = field_model(FIELD)
ANGLES = np.radians(np.arange(-90.0, 90.25, 0.5))
MOUNT = Pose2D(0.1, 0.0, 0.0)


def scan(world: World, pose: Pose2D, noise_m: float = 0.005, seed: int = 0) -> np.ndarray:
    laser = pose.compose(MOUNT)
    hits = world.cast_rays(laser.point, ANGLES + laser.theta_rad, 8.0, ignore="me")
    r = hits.range_m + np.random.default_rng(seed).normal(0.0, noise_m, hits.range_m.shape)
    r[~np.isfinite(hits.range_m)] = np.nan
    return r


def off_model_m(seg: LineSegment, pose: Pose2D) -> float:
    """How far the segment's end points lie from the nearest model segment, seen from the
    true pose."""
    ends = [pose.to_field(seg.start), pose.to_field(seg.end)]
    pts = np.array([[p.x_m, p.y_m] for p in ends])
    return float(MODEL.distance_to_nearest(pts).max())


def world_with(pose: Pose2D, others: list[Point], ball: Point | None = None) -> World:
    w = World(FIELD)
    w.add_robot("me", pose)
    for i, p in enumerate(others):
        w.add_robot(f"o{i}", Pose2D(p.x_m, p.y_m, 0.0))
    w.ball = ball or Point(20.0, 20.0)
    return w


def test_the_model_is_the_simulators_outline() -> None:
    sim = np.array([[s.x0_m, s.y0_m, s.x1_m, s.y1_m] for s in field_segments(FIELD)])
    ours = np.concatenate([MODEL.start, MODEL.end], axis=1)
    assert np.allclose(np.sort(sim, axis=0), np.sort(ours, axis=0))


def test_an_empty_field_gives_its_walls_at_their_distances() -> None:
    pose = Pose2D(-2.0, 0.5, 0.3)
    segs = extract_lines(scan(world_with(pose, []), pose), ANGLES, MOUNT)
    # (normal angle in the robot frame, distance): both side walls, the opponent end walls
    # beside the mouth, the goal's back wall through it.
    expected = [(-math.pi / 2 - 0.3, 3.0), (math.pi / 2 - 0.3, 2.0), (-0.3, 6.5), (-0.3, 7.0)]
    found = []
    for seg in segs:
        match = [
            k
            for k, (a, r) in enumerate(expected)
            if abs(math.remainder(seg.alpha_rad - a, 2 * math.pi)) < math.radians(0.5)
            and abs(seg.r_m - r) < 0.01
        ]
        assert match, seg
        found += match
        assert seg.n_points >= 8
        assert seg.residual_m < 0.01
        assert 0.0 < seg.var_r < 0.01**2
        assert 0.0 < seg.var_alpha < math.radians(0.5) ** 2
    assert sorted(found) == [0, 1, 2, 2, 3]  # the end wall either side of the mouth


@settings(max_examples=80, deadline=None)
# Found by hypothesis: returns beyond range between two far points left a 7 m "line" through
# the gap (missing beams now always break a run).
@example(x=-3.453125, y=0.0, heading=-1.109375, seed=743)
@given(
    x=st.floats(-3.5, 3.5),
    y=st.floats(-1.8, 1.8),
    heading=st.floats(-math.pi, math.pi),
    seed=st.integers(0, 1000),
)
def test_robots_and_the_ball_in_view_make_no_segment(
    x: float, y: float, heading: float, seed: int
) -> None:
    pose = Pose2D(x, y, heading)
    rng = np.random.default_rng(seed)
    others: list[Point] = []
    while len(others) < 6:
        p = Point(rng.uniform(-4.0, 4.0), rng.uniform(-2.0, 2.0))
        if p.distance_to(pose.point) > 0.6 and all(p.distance_to(o) > 0.55 for o in others):
            others.append(p)
    ball = pose.to_field(Point(rng.uniform(0.4, 3.0), rng.uniform(-1.0, 1.0)))
    segs = extract_lines(scan(world_with(pose, others, ball), pose, seed=seed), ANGLES, MOUNT)
    for seg in segs:
        # Every segment is a wall piece: on the model, not on a robot's face or the ball.
        assert off_model_m(seg, pose) < 0.03, seg


def test_a_robot_right_in_front_of_a_wall_does_not_bend_it() -> None:
    pose = Pose2D(0.0, 0.0, math.pi / 2)  # facing the left side wall, 2.5 m away
    segs = extract_lines(scan(world_with(pose, [Point(0.0, 2.0)]), pose), ANGLES, MOUNT)
    wall = [s for s in segs if abs(s.r_m - 2.5) < 0.02]
    assert len(wall) == 2  # the wall either side of the robot's shadow
    assert all(off_model_m(s, pose) < 0.02 for s in segs)


def test_a_scan_without_returns_or_with_bad_values_gives_no_segments() -> None:
    assert extract_lines(np.full(361, np.nan), ANGLES, MOUNT) == ()
    junk = np.where(np.arange(361) % 2 == 0, np.inf, -1.0)
    assert extract_lines(junk, ANGLES, MOUNT) == ()
    assert extract_lines(np.array([]), np.array([]), MOUNT) == ()


def test_a_181_beam_scan_gives_the_same_walls_but_the_shortest() -> None:
    pose = Pose2D(1.0, -0.5, 2.0)
    w = world_with(pose, [])
    full = extract_lines(scan(w, pose, noise_m=0.0), ANGLES, MOUNT)
    coarse = extract_lines(scan(w, pose, noise_m=0.0)[::2], ANGLES[::2], MOUNT)
    # At 1 deg the 0.85 m of the right side wall at the edge of the view has fewer than the
    # 8 points required.
    assert len(full) == 6
    assert len(coarse) == 5
    for b in coarse:
        assert any(
            abs(a.r_m - b.r_m) < 1e-3 and abs(a.alpha_rad - b.alpha_rad) < 1e-3 for a in full
        )


@settings(max_examples=60, deadline=None)
@given(
    x=st.floats(-4.2, 4.2), y=st.floats(-2.2, 2.2), heading=st.floats(-math.pi, math.pi),
    seed=st.integers(0, 1000), noise=st.sampled_from([0.0, 0.005, 0.03]),
    turning=st.floats(-3.0, 3.0),
)  # fmt: skip
def test_the_compiled_extraction_is_the_reference_steps(
    x: float, y: float, heading: float, seed: int, noise: float, turning: float
) -> None:
    """The runs, split, merge and fits in one compiled pass give the reference's segments
    exactly, among robots and the ball, with holes in the scan, swept while turning."""
    pose = Pose2D(x, y, heading)
    rng = np.random.default_rng(seed)
    others = [p for p in (Point(rng.uniform(-4, 4), rng.uniform(-2, 2)) for _ in range(6))
              if p.distance_to(pose.point) > 0.6]  # fmt: skip
    ranges = scan(world_with(pose, others, Point(x + 1.0, y)), pose, noise_m=noise, seed=seed)
    ranges[rng.random(len(ranges)) < 0.05] = np.nan  # dropped returns
    sweep = Sweep(np.linspace(-0.02, 0.0, len(ANGLES)), (0.5, 0.0, turning))
    params = LineExtractionParams()
    pts, r, beam = scan_points_in_robot_frame(ranges, ANGLES, MOUNT, params, sweep)
    bounds = run_bounds(
        np.ascontiguousarray(pts[:, 0]), np.ascontiguousarray(pts[:, 1]), r, beam,
        params.break_gap_m, params.break_incidence_rad, params.range_sigma_m,
        params.max_missing_beams,
    )  # fmt: skip
    assert bounds.tolist() == _runs(pts, r, beam, params)
    fast = extract_lines(ranges, ANGLES, MOUNT, params, sweep)
    slow = extract_lines_reference(ranges, ANGLES, MOUNT, params, sweep)
    assert fast == slow
