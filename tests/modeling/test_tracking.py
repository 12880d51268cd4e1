"""Player tracking: birth after two hits, death after misses, association that keeps
identities, teammates told from opponents, a report taken once."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from hypothesis import given, settings
from hypothesis import strategies as st

from csfd.model.geometry import Point, Pose2D
from csfd.model.world import ObstacleEstimate, PoseEstimate
from csfd.modeling._tracking_kernels import cv_predict, position_update
from csfd.modeling.tracking import (
    DEFAULT_TRACKING,
    Tracks,
    associate,
    cv_predict_reference,
    labelled,
    labelled_with_sources,
    position_update_reference,
    step,
    update,
)

CYCLE_S = 0.1


def _det(x: float, y: float, t: float, sigma: float = 0.05) -> ObstacleEstimate:
    return ObstacleEstimate(Point(x, y), 0.25, sigma, t)


def test_a_track_is_born_on_its_second_hit_and_a_single_hit_fades() -> None:
    state, out = step(Tracks(), [("me", [_det(1.0, 0.0, 0.1)])], [], 0.1)
    assert out == ()  # one hit: tentative
    state, out = step(state, [("me", [_det(1.02, 0.0, 0.2)])], [], 0.2)
    assert len(out) == 1
    assert out[0].position.distance_to(Point(1.02, 0.0)) < 0.03
    assert out[0].teammate is None
    # A lone ghost: one hit, then nothing; gone once its birth window has passed.
    ghost, _ = step(Tracks(), [("me", [_det(-1.0, 0.0, 0.1)])], [], 0.1)
    t = 0.1 + DEFAULT_TRACKING.birth_window_s + 0.05
    ghost, out = step(ghost, [], [], t)
    assert ghost.tracks == ()


def test_a_track_dies_after_a_second_without_a_hit() -> None:
    state = Tracks()
    for k in range(1, 4):
        state, out = step(state, [("me", [_det(1.0, 0.0, k * CYCLE_S)])], [], k * CYCLE_S)
    assert len(out) == 1
    state, out = step(state, [], [], 0.3 + DEFAULT_TRACKING.death_s - 0.01)
    assert len(out) == 1  # still held, predicted
    state, out = step(state, [], [], 0.3 + DEFAULT_TRACKING.death_s + 0.01)
    assert out == ()
    assert state.tracks == ()


def test_association_keeps_each_player_on_its_track() -> None:
    # Two players 0.6 m apart walking towards each other's side at 1 m/s in y.
    state = Tracks()
    for k in range(1, 15):
        t = k * CYCLE_S
        dets = [_det(0.0, -1.0 + 1.0 * t, t), _det(0.6, 1.0 - 1.0 * t, t)]
        state, _ = step(state, [("me", list(reversed(dets)) if k % 2 else dets)], [], t)
    assert len(state.tracks) == 2
    by_x = sorted(state.tracks, key=lambda tr: tr.mean[0])
    assert by_x[0].mean[3] > 0.8  # the one at x=0 walks +y ...
    assert by_x[1].mean[3] < -0.8  # ... the one at x=0.6 walks -y
    assert {tr.ident for tr in state.tracks} == {1, 2}  # nobody was reborn


def test_the_hungarian_assignment_leaves_out_pairs_beyond_the_gate() -> None:
    state = update(Tracks(), [_det(0.0, 0.0, 0.0), _det(2.0, 0.0, 0.0)], 0.0)
    pairs = associate(list(state.tracks), [_det(2.05, 0.0, 0.0), _det(5.0, 5.0, 0.0)],
                      DEFAULT_TRACKING)  # fmt: skip
    assert pairs == [(1, 0)]


def test_teammates_are_told_from_opponents_by_their_own_poses() -> None:
    mates = [("bravo", PoseEstimate(Pose2D(1.0, 1.0, 0.0), 0.03, 0.02, 0.2)),
             ("alpha", PoseEstimate(Pose2D(-2.0, 0.0, 0.0), 0.03, 0.02, 0.2))]  # fmt: skip
    state = Tracks()
    for k in (1, 2):
        t = k * CYCLE_S
        batch = [_det(1.1, 0.95, t), _det(0.0, -1.5, t), _det(-1.9, 0.05, t)]
        state, out = step(state, [("charlie", batch)], mates, t)
    names = {o.teammate: o.position for o in out}
    assert set(names) == {None, "alpha", "bravo"}
    assert names[None].distance_to(Point(0.0, -1.5)) < 0.05
    assert names["bravo"].distance_to(Point(1.1, 0.95)) < 0.05


def test_a_report_is_taken_once_and_two_robots_sightings_make_one_track() -> None:
    report = [_det(1.0, 0.0, 0.08, sigma=0.1)]
    state, _ = step(Tracks(), [("bravo", report)], [], 0.1)
    state, out = step(state, [("bravo", report)], [], 0.2)  # read again: not a second hit
    assert out == ()
    # Our own laser and a teammate's report of the same player: one track, confirmed.
    state, out = step(state, [("me", [_det(1.03, 0.0, 0.2)])], [], 0.2)
    assert len(state.tracks) == 1
    assert len(out) == 1


def test_two_robots_reports_of_one_player_the_gate_kept_apart_are_one_track() -> None:
    state = Tracks()
    for k in (1, 2, 3):
        t = k * CYCLE_S
        # Two sharp reports 0.25 m apart (each robot's laser and pose err differently).
        batches = [("me", [_det(1.0, 0.0, t, sigma=0.02)]),
                   ("bravo", [_det(1.25, 0.0, t, sigma=0.02)])]  # fmt: skip
        state, out = step(state, batches, [], t)
    assert len(out) == 1


def test_the_players_seen_by_two_robots_are_those_with_two_sources() -> None:
    mates = [("bravo", PoseEstimate(Pose2D(1.0, 1.0, 0.0), 0.03, 0.02, 0.2))]
    state = Tracks()
    for k in (1, 2):
        t = k * CYCLE_S
        ours = [_det(1.1, 0.95, t), _det(0.0, -1.5, t)]
        theirs = [_det(0.02, -1.5, t - 0.02), _det(-2.0, 1.0, t - 0.02)]
        state, players = step(state, [("me", ours), ("bravo", theirs)], mates, t)
    with_sources = labelled_with_sources(state, mates, t)
    assert tuple(p for p, _ in with_sources) == players
    seconded = labelled(state, mates, t, min_sources=2)
    assert seconded == tuple(p for p, n in with_sources if n >= 2)
    # Only the player both saw, at (0, -1.5): the others came from one robot each.
    assert len(seconded) == 1
    assert seconded[0].position.distance_to(Point(0.0, -1.5)) < 0.05
    assert {p.teammate for p in players} == {None, "bravo"}


_STATE = st.lists(st.floats(-5.0, 5.0), min_size=4, max_size=4)
_ROOT = st.lists(st.floats(-1.0, 1.0), min_size=16, max_size=16)


def _covariance(root: list[float]) -> npt.NDArray[np.float64]:
    a = np.array(root, dtype=np.float64).reshape(4, 4)
    cov: npt.NDArray[np.float64] = a @ a.T + 1e-4 * np.eye(4)
    return cov


@settings(max_examples=60, deadline=None)
@given(mean=_STATE, root=_ROOT, dt=st.floats(1e-3, 2.0), sigma=st.floats(0.1, 3.0))
def test_the_compiled_prediction_matches_numpy(
    mean: list[float], root: list[float], dt: float, sigma: float
) -> None:
    m, p = np.array(mean), _covariance(root)
    got, want = cv_predict(m, p, dt, sigma), cv_predict_reference(m, p, dt, sigma)
    assert np.allclose(got[0], want[0], rtol=1e-12, atol=1e-12)
    assert np.allclose(got[1], want[1], rtol=1e-12, atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(
    mean=_STATE,
    root=_ROOT,
    z=st.tuples(st.floats(-5.0, 5.0), st.floats(-5.0, 5.0)),
    sigma=st.floats(0.01, 1.0),
    max_speed=st.floats(0.5, 10.0),
)
def test_the_compiled_update_matches_numpy(
    mean: list[float],
    root: list[float],
    z: tuple[float, float],
    sigma: float,
    max_speed: float,
) -> None:
    m, p = np.array(mean), _covariance(root)
    got = position_update(m, p, z[0], z[1], sigma**2, max_speed)
    want = position_update_reference(m, p, z[0], z[1], sigma**2, max_speed)
    assert np.allclose(got[0], want[0], rtol=1e-9, atol=1e-9)
    assert np.allclose(got[1], want[1], rtol=1e-9, atol=1e-9)
