"""`csfd view --replay`: a match's MCAP logs, written by the game log's own writer in its
channel layout (docs/logs.md), merged by time and served as the live view's scene."""

from __future__ import annotations

from pathlib import Path

import pytest

from csfd.config import load_config
from csfd.gamelog.channels import robot_channels, robot_topic, world_channels
from csfd.gamelog.records import encode, field_scene
from csfd.gamelog.writer import RotatingMcap
from csfd.view.errors import ViewError
from csfd.view.replay import (
    Player,
    declared_channels,
    file_messages,
    log_files,
    merged,
    replay_field,
)
from csfd.view.server import ViewServer
from tests.conftest import ETC, run_csfd
from tests.view import protowire as pw
from tests.view.helpers import view_process
from tests.view.wsclient import connected, gather

FG = load_config(ETC, "alpha").field
T0_NS = 1_800_000_000_000_000_000  # a match in 2027
PERIOD_NS = 100_000_000
CYCLES = 30
# Small files: the robot's log rotates several times in three seconds.
ROTATE_BYTES = 6_000


def robot_records(cycle: int) -> dict[str, dict[str, object]]:
    """alpha's records of one cycle, as the daemon's recorder writes them."""
    t_s = cycle * 0.1
    x = -1.0 + 0.05 * cycle
    cov = [0.04, 0.01, 0.0, 0.01, 0.02, 0.0, 0.0, 0.0, 0.01]
    return {
        "world_model": {
            "t_s": t_s, "cycle": cycle,
            "pose": {"x_m": x, "y_m": 0.5, "theta_rad": 0.2, "sigma_xy_m": 0.2,
                     "sigma_theta_rad": 0.1, "covariance": cov, "stamp_s": t_s},
            "ball": {"x_m": 2.0, "y_m": -0.5, "vx_m_s": 0.0, "vy_m_s": 0.0, "sigma_m": 0.1,
                     "covariance": [0.01, 0.0, 0.0, 0.01], "stamp_s": t_s},
            "teammates": [],
            "opponents": [{"x_m": 3.0, "y_m": 1.0, "radius_m": 0.25, "sigma_m": 0.1,
                           "teammate": None},
                          {"x_m": -2.0, "y_m": 0.0, "radius_m": 0.25, "sigma_m": 0.1,
                           "teammate": "bravo"}],
        },
        "role": {"t_s": t_s, "cycle": cycle, "role": "active", "wanted": "active",
                 "at_target": False, "target": None, "utilities": {}, "positions": {},
                 "assignment": {}, "skill": "dribble"},
        "plan": {"t_s": t_s, "cycle": cycle, "manoeuvre": "drive",
                 "target": {"x_m": 2.0, "y_m": -0.5, "theta_rad": 0.0}, "at_target": False,
                 "waypoints": [{"x_m": 0.5, "y_m": 0.0}]},
    }  # fmt: skip


def truth(cycle: int) -> dict[str, object]:
    return {"t_s": cycle * 0.1, "world_s": cycle * 0.1, "played_s": cycle * 0.1,
            "phase": "playing", "ball": {"x_m": 2.05, "y_m": -0.5},
            "robots": [{"name": "alpha", "team": "us", "x_m": -1.0 + 0.05 * cycle, "y_m": 0.52,
                        "theta_rad": 0.2},
                       {"name": "them-1", "team": "them", "x_m": 3.0, "y_m": 1.0,
                        "theta_rad": 3.1}]}  # fmt: skip


def write_match(directory: Path) -> int:
    """alpha's and the world's logs of three seconds; the number of messages written."""
    alpha = RotatingMcap(directory, "alpha", robot_channels("alpha"), max_bytes=ROTATE_BYTES,
                         preamble=field_scene(FG))  # fmt: skip
    world = RotatingMcap(directory, "world", world_channels(), max_bytes=1 << 20,
                         preamble=field_scene(FG))  # fmt: skip
    for cycle in range(CYCLES):
        t_ns = T0_NS + cycle * PERIOD_NS
        for channel, record in robot_records(cycle).items():
            alpha.write(robot_topic("alpha", channel), t_ns, encode(record))
        world.write("/world/truth", t_ns + 1, encode(truth(cycle)))
        status = {"t_s": cycle * 0.1, "phase": "playing", "half": 1, "played_s": cycle * 0.1,
                  "score": {"us": 0, "them": 1}}  # fmt: skip
        world.write("/world/status", t_ns + 2, encode(status))
    alpha.close()
    world.close()
    assert alpha.counters.write_errors == world.counters.write_errors == 0
    return alpha.counters.messages + world.counters.messages


def test_the_files_of_a_match_merge_by_time(tmp_path: Path) -> None:
    written = write_match(tmp_path)
    files = log_files(tmp_path)
    assert len([f for f in files if f.name.startswith("alpha-")]) > 1  # rotated
    messages = list(merged(files))
    times = [m.log_time_ns for m in messages]
    assert times == sorted(times)
    # Every message written, plus the field each file begins with.
    assert len(messages) == written + len(files)
    assert sum(m.topic == "/world/truth" for m in messages) == CYCLES
    assert sum(m.topic == "/world/status" for m in messages) == CYCLES


def test_a_file_cut_short_is_read_as_far_as_it_goes(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    write_match(tmp_path / "logs")
    whole = tmp_path / "logs" / "world-000.mcap"
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(whole.read_bytes()[: whole.stat().st_size // 2])
    got = list(file_messages(cut))  # no exception
    assert "read as far as it goes" in caplog.text
    assert len(got) < CYCLES + 1


async def test_a_client_is_told_of_every_logged_channel_when_it_connects(tmp_path: Path) -> None:
    """The logs' channels are made before the replay serves, so a client that connects
    first is told of all of them at once (see the live view's test of the same)."""
    write_match(tmp_path)
    files = log_files(tmp_path)
    logged = {m.topic for m in merged(files)}
    server = ViewServer("127.0.0.1", 0, channels=declared_channels(files))
    try:
        async with connected(server.port) as client:
            advertised = await client.first_advertised()
    finally:
        server.close()
    assert logged | {"/field/scene"} <= advertised


def test_nothing_to_replay_is_one_clear_error(tmp_path: Path) -> None:
    with pytest.raises(ViewError, match="no .mcap files"):
        log_files(tmp_path)
    with pytest.raises(ViewError, match="no such file"):
        log_files(tmp_path / "missing")


async def test_the_replay_serves_the_scene_and_the_logged_channels(tmp_path: Path) -> None:
    """A Foxglove client of `csfd view --replay DIR` gets the live view's scene (alpha with
    role, skill, target, its ellipse; the ground truth) and the logs' own channels."""
    write_match(tmp_path / "match")
    async with (
        view_process("--replay", str(tmp_path / "match"), "--rate", "2") as port,
        connected(port) as client,
    ):
        await client.subscribe("/field/scene")
        await client.subscribe("/robot/alpha/world_model")
        want = {"robot/alpha", "target/alpha", "truth/ball", "field/lines", "match/state"}
        got = await gather(client, lambda g: g.has(want, frozenset({"/robot/alpha/world_model"})))
    seen = got.entities
    assert pw.texts(seen["robot/alpha"]) == ["alpha\nactive / dribble"]
    assert {"truth/robot/alpha", "truth/robot/them-1", "ball/alpha", "ball/fused",
            "opponents/alpha"} <= set(seen)  # fmt: skip
    assert len(seen["opponents/alpha"][pw.ENTITY_LINES]) == 1  # the teammate is not one
    (scoreboard,) = pw.texts(seen["match/state"])
    assert scoreboard.startswith("playing, half 1, ")
    assert scoreboard.endswith(": us 0 - 1 them")
    assert got.records["/robot/alpha/world_model"]["pose"]["y_m"] == 0.5
    assert got.log_times_ns["/robot/alpha/world_model"] >= T0_NS  # the logs' own times
    assert client.channels["/robot/alpha/world_model"]["schemaName"] == "csfd.WorldModel"


class VirtualTime:
    """The replay's clock and sleep on virtual time: a sleep moves the clock on."""

    def __init__(self) -> None:
        self.now_s = 0.0
        self.slept_s = 0.0

    def clock(self) -> float:
        return self.now_s

    async def sleep(self, delay_s: float) -> None:
        self.now_s += delay_s
        self.slept_s += delay_s


@pytest.mark.parametrize("rate", [1.0, 4.0])
async def test_the_replay_keeps_the_logs_pace_at_its_rate(tmp_path: Path, rate: float) -> None:
    """Through a real server: the 2.9 s of logs take 2.9 s / rate, and a scene goes out
    every 0.1 s of log time."""
    write_match(tmp_path)
    time = VirtualTime()
    server = ViewServer("127.0.0.1", 0)
    try:
        player = Player(server, replay_field(tmp_path, ETC), rate, time.clock, time.sleep)
        await player.play(merged(log_files(tmp_path)))
    finally:
        server.close()
    span_s = ((CYCLES - 1) * PERIOD_NS + 1) / 1e9
    assert time.slept_s == pytest.approx(span_s / rate)
    assert player.scenes == CYCLES + 1  # one per 0.1 s, and the last records once more
    assert player.forwarded == sum(1 for _ in merged(log_files(tmp_path)))
    shown = player.snapshot()
    assert shown is not None
    assert {"field/lines", "robot/alpha", "truth/ball"} <= {e.id for e in shown.entities}


def test_a_replay_snapshot_draws_the_last_scene_with_the_team(tmp_path: Path) -> None:
    write_match(tmp_path / "logs")
    png = tmp_path / "scene.png"
    done = run_csfd("view", "--replay", str(tmp_path / "logs"), "--rate", "10", "--port", "0",
                    "--snapshot", str(png))  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "end of the logs" in done.stdout
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
