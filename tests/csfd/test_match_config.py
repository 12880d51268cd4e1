"""`csfd match`'s private configuration: its own sockets and team ports, the devices' and
cameras' endpoints, and nothing else changed (the robots load as before)."""

from __future__ import annotations

import re
from pathlib import Path

from csfd.config import load_config
from csfd.sim.launcher import private_config, set_endpoints, set_toml_key
from tests.conftest import copy_etc, run_csfd

ROBOTS = ("goalie", "alpha", "bravo", "charlie")


def test_set_toml_key_replaces_adds_under_the_header_or_appends() -> None:
    text = '[a]\nport = "x"\n\n[b]\nother = 1\n'
    assert set_toml_key(text, "a", "port", "/dev/y") == '[a]\nport = "/dev/y"\n\n[b]\nother = 1\n'
    assert set_toml_key(text, "b", "port", "z") == '[a]\nport = "x"\n\n[b]\nport = "z"\nother = 1\n'
    assert set_toml_key(text, "c", "on", False).endswith("\n[c]\non = false\n")


def test_the_private_config_has_its_own_sockets_ports_and_endpoints(tmp_path: Path) -> None:
    source = copy_etc(tmp_path / "src")
    run_dir = tmp_path / "run"
    etc = private_config(source, tmp_path / "match", run_dir, cameras=True)
    endpoints = {r: {"pioneer": f"/tmp/x/{r}-p", "laser": f"/tmp/x/{r}-l"} for r in ROBOTS}
    set_endpoints(etc, endpoints, "/tmp/x/truth.sock", dict.fromkeys(ROBOTS, ("front",)))
    ports = {r: _ports(source / "robots" / f"{r}.toml") for r in ROBOTS}
    for robot in ROBOTS:
        before, after = load_config(source, robot), load_config(etc, robot)
        assert after.status.socket_dir == str(run_dir)
        assert after.pioneer.port == endpoints[robot]["pioneer"]
        assert after.laser.port == endpoints[robot]["laser"]
        assert after.vision.cameras["front"].source == "truth:/tmp/x/truth.sock"
        assert after.vision.cameras["front"].mount == before.vision.cameras["front"].mount
        assert after.robot == before.robot
        mine = set(
            re.findall(r"127\.0\.0\.1:(\d+)", (etc / "robots" / f"{robot}.toml").read_text())
        )
        assert mine
        assert not mine & set().union(*ports.values())  # no port of the source's team mesh


def _ports(robot_file: Path) -> set[str]:
    return set(re.findall(r"127\.0\.0\.1:(\d+)", robot_file.read_text()))


def test_an_out_dir_that_holds_a_match_already_is_one_line_and_exit_2(tmp_path: Path) -> None:
    (tmp_path / "match" / "etc").mkdir(parents=True)
    done = run_csfd("match", "--duration", "5", "--out", str(tmp_path), "--no-cameras")
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert "already holds a match" in lines[0]
