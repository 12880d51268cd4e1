"""`csfd bench localization` as a user runs it (a short run): the issue's JSON line, the
three estimators measured in the same run, the plots; and its particle filter baseline on
its own."""

from __future__ import annotations

import json
import math
from pathlib import Path

from csfd.bench.localization import median_recovery_s
from csfd.bench.particle_filter import ParticleFilter
from csfd.model.geometry import Point, Pose2D
from csfd.model.sensing import LaserScan
from tests.cli.helpers import csfd
from tests.modeling.test_localization_lines import ANGLES, FIELD, MOUNT, scan, world_with

FIGURES = {"rms_xy_m", "rms_theta_deg", "max_xy_m", "lost_share", "scan_ms_mean",
           "scan_ms_p99", "kidnap_recovery_s"}  # fmt: skip


async def test_the_bench_prints_the_issues_json_line_and_plots(tmp_path: Path) -> None:
    r = await csfd(
        "bench", "localization", "--robots", "2", "--duration", "6", "--kidnaps", "1",
        "--json", "--plot", str(tmp_path / "plots"),
    )  # fmt: skip
    assert r.code == 0, r.err
    doc = json.loads(r.out.strip().splitlines()[-1])
    for name in ("localization", "odometry", "particle_filter"):
        assert set(doc[name]) == FIGURES, name
    loc, odo, pf = doc["localization"], doc["odometry"], doc["particle_filter"]
    # Measured, not made up: the localizer keeps centimetres where the odometry drifts.
    assert 0.0 < loc["rms_xy_m"] < 0.05
    assert odo["rms_xy_m"] > loc["rms_xy_m"]
    assert loc["scan_ms_mean"] > 0.0
    assert pf["scan_ms_mean"] > 0.0
    assert odo["scan_ms_mean"] is None
    assert loc["kidnap_recovery_s"] is not None
    assert odo["kidnap_recovery_s"] is None  # the odometry never sees the kidnap
    assert doc["setup"]["robots"] == 2
    plots = sorted(p.name for p in (tmp_path / "plots").iterdir())
    assert plots == ["localization-figure-eight-0.png", "localization-tour-0.png"]


async def test_bad_options_are_one_line_and_exit_2() -> None:
    r = await csfd("bench", "localization", "--robots", "0")
    assert r.code == 2
    assert "must be at least 1" in r.err


def test_the_particle_filter_converges_on_a_standing_robot() -> None:
    truth = Pose2D(-2.0, 0.5, 0.3)
    w = world_with(truth, [Point(0.0, 0.0)])
    pf = ParticleFilter(FIELD, MOUNT, Pose2D(-1.93, 0.45, 0.33), seed=1)
    odo = Pose2D(0.0, 0.0, 0.0)
    for k in range(10):
        pf.scan(LaserScan(scan(w, truth, seed=k), ANGLES, 0.1 * k), 0.1 * k, odo)
    guess = pf.pose(odo)
    assert guess.point.distance_to(truth.point) < 0.02
    assert abs(guess.theta_rad - truth.theta_rad) < math.radians(1.0)


def test_the_median_recovery_counts_failures_as_never() -> None:
    assert median_recovery_s([1.0, None, 2.0]) == 2.0
    assert median_recovery_s([1.0, None, None]) is None
    assert median_recovery_s([]) is None
