"""`csfd report` on logs with a known, scripted history gives the known figures.

Two matches of 10 s (kick-off at 0, final whistle at 10 s), four robots recording every
0.1 s starting 0.07 s before the kick-off: `goalie` keeps the goal; `bravo` is active, then
strategic from 4.03 s on; `charlie` is strategic, then active from `switch_s` on; `delta`
supports throughout. In the first match charlie switches one cycle early (3.93 s), so at
the grid point 4.0 both hold `active` and nobody `strategic`: one non-unique episode of one
grid period. The role targets are fixed, every robot truly stands at the centre spot, each
believes itself 0.5 m away (0.3, 0.4) and sees the ball 0.2 m off.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

import pytest

from csfd.gamelog.reader import find_matches, read_match
from csfd.gamelog.report import match_figures, pooled
from csfd.model.roles import Role
from tests import processes
from tests.conftest import REPO, run_csfd
from tests.gamelog.common import write_robot_log, write_world_log

TARGETS = {"goalkeeper": (-4.5, 0.0), "active": (1.0, 0.0), "strategic": (-2.0, 0.0),
           "support": (1.0, 3.0)}  # fmt: skip
BALL = (1.0, 1.0)
CYCLE_S, FIRST_S, LAST_S = 0.1, -0.07, 10.4  # the robots' records
POSE_ERROR = (0.3, 0.4)  # 0.5 m
BALL_ERROR = (0.0, 0.2)
# Two fast matches of the four daemons on a loaded 2-core machine: a bound against hangs.
BENCH_BOUND_S = 1800.0


def _role(robot: str, t_s: float, switch_s: float) -> str:
    if robot == "goalie":
        return "goalkeeper"
    if robot == "delta":
        return "support"
    if robot == "bravo":
        return "active" if t_s < 4.0 else "strategic"
    return "strategic" if t_s < switch_s else "active"


def _point(p: tuple[float, float]) -> dict[str, float]:
    return {"x_m": p[0], "y_m": p[1]}


def write_match(directory: Path, switch_s: float) -> None:
    n = round((LAST_S - FIRST_S) / CYCLE_S) + 1
    for robot in ("goalie", "bravo", "charlie", "delta"):
        records: list[tuple[str, dict[str, Any]]] = []
        for k in range(n):
            t = round(FIRST_S + k * CYCLE_S, 6)
            role = _role(robot, t, switch_s)
            target = _point(TARGETS[role]) | {"theta_rad": 0.0}
            records.append(("role", {"t_s": t, "cycle": k, "role": role, "target": target}))
            pose = {"x_m": POSE_ERROR[0], "y_m": POSE_ERROR[1], "theta_rad": 0.0}
            ball = _point((BALL[0] + BALL_ERROR[0], BALL[1] + BALL_ERROR[1]))
            records.append(("world_model", {"t_s": t, "cycle": k, "pose": pose, "ball": ball}))
        write_robot_log(directory, robot, records)
    world: list[tuple[str, dict[str, Any]]] = []
    robots = [{"name": r, "team": "us", "x_m": 0.0, "y_m": 0.0, "theta_rad": 0.0}
              for r in ("goalie", "bravo", "charlie", "delta")]  # fmt: skip
    for k in range(-10, 106):
        t = round(k * CYCLE_S, 6)
        phase = "waiting" if t < 0 else "finished" if t > 10.0 else "playing"
        world.append(("truth", {"t_s": t, "world_s": t, "played_s": max(0.0, t), "phase": phase,
                                "ball": _point(BALL), "robots": robots}))  # fmt: skip
    world.append(("summary", {"t_s": 10.6, "score": {"us": 2, "them": 1}, "goals": [{}, {}, {}],
                              "possession_share": 0.6, "shots": {"us": 5, "them": 2}}))  # fmt: skip
    write_world_log(directory, world)


@pytest.fixture
def two_matches(tmp_path: Path) -> Path:
    write_match(tmp_path / "runs" / "m1", switch_s=3.9)
    write_match(tmp_path / "runs" / "m2", switch_s=4.0)
    return tmp_path / "runs"


def test_one_match_gives_the_scripted_table(two_matches: Path) -> None:
    f = match_figures(read_match(two_matches / "m1"))
    assert f.stats.duration_s == pytest.approx(10.0)
    active, strategic = f.stats.role(Role.ACTIVE), f.stats.role(Role.STRATEGIC)
    # bravo active 0.0-4.0 (41 grid points), charlie from 4.0 to the end (60).
    assert active.kept_mean_s == pytest.approx((4.1 + 6.0) / 2)
    assert active.not_unique_share == pytest.approx(0.01)
    assert active.not_unique_mean_s == pytest.approx(0.1)
    assert active.not_unique_episodes == 1
    # charlie strategic 0.0-3.9 (40), bravo from 4.1 (59); nobody at 4.0.
    assert strategic.kept_mean_s == pytest.approx((4.0 + 5.9) / 2)
    assert strategic.not_unique_share == 0.0
    assert f.stats.role(Role.SUPPORT).kept_mean_s == pytest.approx(10.0)
    assert f.stats.role(Role.GOALKEEPER).kept_mean_s == pytest.approx(10.0)
    assert f.score == {"us": 2, "them": 1}


def test_csfd_report_json_pools_the_matches(two_matches: Path) -> None:
    done = run_csfd("report", str(two_matches), "--json")
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout.splitlines()[-1])
    t1 = result["table1"]
    assert t1["active"]["kept_mean_s"] == pytest.approx((4.1 + 6.0 + 4.1 + 5.9) / 4, abs=1e-3)
    assert t1["active"]["not_unique_share"] == pytest.approx(0.005)  # 0.1 s of 20 s
    assert t1["active"]["not_unique_mean_s"] == pytest.approx(0.1)
    assert t1["strategic"]["kept_mean_s"] == pytest.approx((4.0 + 5.9 + 4.1 + 5.9) / 4, abs=1e-3)
    assert t1["strategic"]["not_unique_share"] == 0.0
    assert t1["strategic"]["not_unique_mean_s"] == 0.0
    assert t1["support"] == t1["support"] | {"kept_mean_s": 10.0, "not_unique_share": 0.0}
    assert t1["goalkeeper"]["kept_mean_s"] == 10.0
    formation = result["formation"]
    spread = (3.0 + 3.0 + math.hypot(3.0, 3.0)) / 3
    assert formation["target_spread_mean_m"] == pytest.approx(spread, abs=1e-3)
    assert formation["distance_to_target_m"] == pytest.approx(
        {"active": 1.0, "strategic": 2.0, "support": math.hypot(1.0, 3.0)}, abs=1e-3
    )
    assert result["localization_rms_m"] == pytest.approx(0.5, abs=1e-4)
    assert result["ball_rms_m"] == pytest.approx(0.2, abs=1e-4)
    assert result["score"] == {"us": 4, "them": 2}
    assert result["matches"] == 2
    run = result["run"]
    assert {"commit", "seed", "config_digest", "load_avg"} <= set(run)


def test_csfd_report_draws_its_plots(two_matches: Path, tmp_path: Path) -> None:
    plots = tmp_path / "plots"
    done = run_csfd("report", str(two_matches / "m1"), "--plot", str(plots))
    assert done.returncode == 0, done.stderr
    assert "table 1" in done.stdout
    names = sorted(p.name for p in plots.iterdir())
    assert names == ["goal-trajectories.png", "role-heat-maps.png", "roles-00.png"]
    assert all((plots / n).stat().st_size > 10_000 for n in names)


def test_pooling_one_match_is_that_match(two_matches: Path) -> None:
    only = pooled([match_figures(read_match(two_matches / "m1"))])
    assert only["table1"]["active"]["not_unique_share"] == pytest.approx(0.01)


def test_no_logs_is_one_line_and_exit_2(tmp_path: Path) -> None:
    done = run_csfd("report", str(tmp_path))
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        f"csfd report: error: no MCAP files (.mcap) in or below {tmp_path}"
    ]


def test_find_matches_takes_a_match_or_its_parent(two_matches: Path) -> None:
    assert find_matches(two_matches) == [two_matches / "m1", two_matches / "m2"]
    assert find_matches(two_matches / "m2") == [two_matches / "m2"]


@pytest.mark.slow
def test_bench_roles_reads_table_1_from_the_daemons_logs(tmp_path: Path) -> None:
    keep = tmp_path / "kept"
    done = processes.run(
        [sys.executable, "-m", "csfd", "bench", "roles", "--seconds", "3", "--matches", "1",
         "--drop", "alpha:1:2", "--keep", str(keep), "--json"],
        timeout_s=BENCH_BOUND_S, cwd=REPO,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    assert result["source"] == "daemons"
    assert set(result["runs"]) == {"csfd", "art-baseline"}
    for label, run in result["runs"].items():
        assert run["matches"] == 1
        assert set(run["table1"]) == {"goalkeeper", "active", "strategic", "support"}
        assert run["table1"]["goalkeeper"]["runs"] >= 1
        again = run_csfd("report", str(keep / label), "--json")
        assert again.returncode == 0, again.stderr
        # The figures are those of the logs the matches left (alpha left out while off).
        plain = json.loads(again.stdout.splitlines()[-1])["table1"]
        assert plain["goalkeeper"] == run["table1"]["goalkeeper"]
        assert set(plain) == set(run["table1"])
        (drop,) = run["takeovers"]
        assert (drop["robot"], drop["match"]) == ("alpha", 0)
        assert set(drop) == {"robot", "role", "needed", "after_s", "match"}
        assert run["coordination_ms_per_cycle"][0] > 0.0
    assert {"commit", "seed", "load_avg"} <= set(result["run"])


def test_a_directory_of_garbage_is_one_line_and_exit_1(tmp_path: Path) -> None:
    (tmp_path / "alpha-000.mcap").write_bytes(b"not an mcap file")
    done = run_csfd("report", str(tmp_path))
    assert done.returncode == 1
    (line,) = done.stderr.strip().splitlines()
    assert line.startswith(f"csfd report: error: nothing readable in {tmp_path} (alpha-000.mcap")


def test_a_torn_file_is_read_as_far_as_it_goes(tmp_path: Path) -> None:
    records = [("role", {"t_s": k / 10, "cycle": k, "role": "active",
                         "target": {"x_m": 0.0, "y_m": 0.0, "theta_rad": 0.0}})
               for k in range(2000)]  # fmt: skip
    write_robot_log(tmp_path, "bravo", records, chunk_bytes=4096)
    path = tmp_path / "bravo-000.mcap"
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])  # a crash: no summary, the file cut short
    log = read_match(tmp_path)
    assert [u.split(":")[0] for u in log.unreadable] == ["bravo-000.mcap"]
    cycles = [round(s.t_s * 10) for s in log.robots["bravo"].roles]
    assert 0 < len(cycles) < 2000
    assert cycles == list(range(len(cycles)))  # the first part, whole and in order
