"""`csfd bench worldmodel` as a process: a short run prints the figures as JSON on its last
line, the team's fusion knows the ball more often than a robot's own camera, and it fuses
with the team nodes' latency estimates."""

from __future__ import annotations

import json

from tests.conftest import ETC, run_csfd


def test_a_short_run_prints_its_figures_and_fusion_helps() -> None:
    done = run_csfd("bench", "worldmodel", "--seconds", "8", "--json", "--config-dir", str(ETC))
    assert done.returncode == 0, done.stderr
    figures = json.loads(done.stdout.strip().splitlines()[-1])["ball"]
    for key in ("own", "fused"):
        assert set(figures[key]) >= {"rms_m", "velocity_rms_m_s", "known_share"}
        assert figures[key]["samples"] > 0
    assert figures["fused"]["known_share"] > figures["own"]["known_share"]
    assert 0.0 <= figures["all_know_share"] <= 1.0
    # The robots' poses are the daemon's localizer's, on slipping odometry: it keeps track.
    assert figures["pose"]["source"] == "localizer"
    assert figures["pose"]["rms_xy_m"] < 0.05
    # The fusion moves teammates' balls back by the nodes' round-trip estimates (after their
    # first second), which land within the links' 5-55 ms.
    assert figures["fused_with_estimate_share"] > 0.5
    latency = figures["latency_estimate_ms"]
    assert 5.0 <= latency["min"] <= latency["max"] <= 55.0
