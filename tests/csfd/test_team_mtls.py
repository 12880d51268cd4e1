"""The shipped etc/ with mutual TLS and access control on, certificates from `csfd team certs`:
two daemons link only through the team's certificates, and `csfd team watch` reads them with
its read-only certificate."""

from __future__ import annotations

import asyncio
import json
import re
from pathlib import Path

from tests.conftest import CLI_STEP_S, copy_etc, csfd_process
from tests.csfd.test_team import STATUS_TIMEOUT_S, TEAM_UP_TIMEOUT_S, statuses, team_process

ROBOTS = ("goalie", "alpha")
SECURE_TEAM = '[teamnet]\ntls = "mtls"\nacl = true\nreaders = ["watch"]\n'


def secure_etc(tmp_path: Path) -> Path:
    """etc/ with the switches a deployment flips: mtls + acl, and tls/ endpoints."""
    etc = copy_etc(tmp_path, SECURE_TEAM)
    for robot_file in (etc / "robots").glob("*.toml"):
        robot_file.write_text(robot_file.read_text().replace('"tcp/', '"tls/'))
    return etc


async def test_certs_make_the_team_pki_and_never_overwrite_a_key(tmp_path: Path) -> None:
    etc = copy_etc(tmp_path)
    pki = etc / "zenoh" / "pki"
    proc = await csfd_process("team", "certs", "--config-dir", str(etc), "--out", str(pki))
    async with asyncio.timeout(CLI_STEP_S):
        out, err = await proc.communicate()
    assert proc.returncode == 0, err.decode()
    for name in ("ca", "goalie", "alpha", "bravo", "charlie", "router", "watch"):
        key = pki / f"{name}.key"
        assert key.stat().st_mode & 0o777 == 0o600  # private keys: owner only
    before = (pki / "alpha.key").read_bytes()
    # Again: everything exists, so nothing is made and nothing replaced.
    again = await csfd_process("team", "certs", "--config-dir", str(etc), "--out", str(pki))
    async with asyncio.timeout(CLI_STEP_S):
        out, _ = await again.communicate()
    assert again.returncode == 0
    assert "alpha: " in out.decode()
    assert "(existing, kept)" in out.decode()
    assert (pki / "alpha.key").read_bytes() == before
    bad = await csfd_process(
        "team", "certs", "--config-dir", str(etc), "--out", str(pki), "--host", "mallory=1.2.3.4"
    )
    async with asyncio.timeout(CLI_STEP_S):
        _, err = await bad.communicate()
    assert bad.returncode == 2
    assert "'mallory' is not one of" in err.decode()


async def both_up_hearing_each_other(etc: Path) -> None:
    """Until goalie and alpha have each received data from the other (once their nodes are
    up) and each one's camera has delivered a frame. (A daemon stopped while its camera's
    first frame is still being made, which takes seconds on a loaded machine, waits for that
    frame before it exits: over the team's 5 s stop bound, so the team reports a kill.)"""
    async with asyncio.timeout(TEAM_UP_TIMEOUT_S):
        while True:
            snaps = await statuses(etc, ROBOTS)
            frames = [s["devices"]["camera-front"]["frames"] for s in snaps.values()]
            heard = {
                robot: snaps[robot]["devices"]["teamnet"]
                .get("teammates", {})
                .get(mate, {})
                .get("received", 0)
                for robot, mate in (("goalie", "alpha"), ("alpha", "goalie"))
                if robot in snaps
            }
            if len(heard) == 2 and min(heard.values()) > 0 and min(frames) > 0:
                return
            await asyncio.sleep(0.5)


async def test_the_team_links_and_is_watched_with_mutual_tls(tmp_path: Path) -> None:
    etc = secure_etc(tmp_path)
    certs = await csfd_process("team", "certs", "--config-dir", str(etc), "--out",
                               str(etc / "zenoh" / "pki"))  # fmt: skip
    async with asyncio.timeout(CLI_STEP_S):
        _, err = await certs.communicate()
    assert certs.returncode == 0, err.decode()
    log = tmp_path / "team.log"
    with log.open("wb") as log_file:
        async with team_process(etc, "--robots", *ROBOTS, stderr=log_file) as team:
            await both_up_hearing_each_other(etc)
            goalie_toml = (etc / "robots" / "goalie.toml").read_text()
            goalie_listen = re.search(r'^listen = \["(tls/[^"]+)"\]', goalie_toml, re.M)
            assert goalie_listen is not None
            watch = await csfd_process(
                "team", "watch", "--config-dir", str(etc), "--connect", goalie_listen.group(1),
                "--no-multicast", "--once", "--seconds", "1.5", "--json",
            )  # fmt: skip
            async with asyncio.timeout(CLI_STEP_S + STATUS_TIMEOUT_S):
                out, err = await watch.communicate()
            assert watch.returncode == 0, err.decode()
            robots = json.loads(out.splitlines()[-1])["robots"]  # after the {"run": ...} line
            # The watcher linked to goalie only; goalie's own data is what it can read there.
            assert robots["goalie"]["present"] is True
            assert robots["goalie"]["received"] > 0
            assert robots["goalie"]["pose"] is not None
    assert team.returncode == 0, log.read_text()[-2000:]
