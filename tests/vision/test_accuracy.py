"""The paper's figure 3 on rendered images: both mapping methods against ground truth.

A reduced grid of the `csfd bench vision --accuracy` study (same set-up, fewer balls)."""

from __future__ import annotations

import pytest

from csfd.config import Config
from csfd.vision import accuracy

DISTANCES_M = (1.0, 2.0, 3.0, 4.0)
BEARINGS_DEG = (-25.0, -15.0, -5.0, 5.0, 15.0, 25.0)  # the bench's six per distance
Rows = list[accuracy.AccuracyRow]


@pytest.fixture(scope="module")
def study(config: Config) -> dict[float, Rows]:
    result, info = accuracy.evaluate_noise_levels(
        config.field,
        config.vision.cameras["front"].mount,
        dict(config.vision.colours),
        (0.0, 1.0),
        distances_m=DISTANCES_M,
        bearings_deg=BEARINGS_DEG,
        supersample=1,
        seed=7,
    )
    assert int(str(info["extrinsic_dots"])) >= 90  # the field target was found
    return result


@pytest.fixture(scope="module")
def exact(study: dict[float, Rows]) -> Rows:
    return study[0.0]


@pytest.fixture(scope="module")
def noisy(study: dict[float, Rows]) -> Rows:
    return study[1.0]


@pytest.fixture(params=["exact", "noisy"])
def rows(request: pytest.FixtureRequest) -> Rows:
    result: Rows = request.getfixturevalue(request.param)
    return result


def test_every_ball_is_seen_and_mapped(rows: Rows) -> None:
    assert [r.n for r in rows] == [len(BEARINGS_DEG)] * len(DISTANCES_M)
    assert all(r.delaunay_outside == 0 for r in rows)


def test_bearing_within_one_degree_for_both_methods(rows: Rows) -> None:
    for r in rows:
        assert r.delaunay_bearing_deg <= 1.0, r
        assert r.tsai_bearing_deg <= 1.0, r


def test_interpolation_distance_within_five_percent_up_to_4m(rows: Rows) -> None:
    for r in rows:
        assert r.delaunay_distance_pct <= 5.0, r


def test_exact_centroids_interpolation_within_2_percent_up_to_2m(exact: Rows) -> None:
    near = [r for r in exact if r.distance_m <= 2.0]
    assert near
    for r in near:
        assert r.delaunay_distance_pct <= 2.0, r
