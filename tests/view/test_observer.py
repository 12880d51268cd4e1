"""The view's `observer` credential reads the team and can publish nothing a robot accepts
(the shipped mtls + acl; the certificate made as `csfd team certs` makes it)."""

from __future__ import annotations

import asyncio
import subprocess
from pathlib import Path

import pytest
from cryptography import x509
from cryptography.x509.oid import NameOID

from csfd.clock import MonotonicClock
from csfd.config import load_team
from csfd.model.reports import UtilityReport
from csfd.status import request_status, socket_path
from csfd.view.live import OBSERVER_NAME, LiveOptions, member_endpoints, observer_config
from teamnet import keys
from teamnet.messages import Header, UtilMessage, encode
from teamnet.node import TeamNode
from teamnet.zconfig import zenoh_config
from tests.conftest import copy_etc, csfd_spawned, first_status, run_csfd
from tests.teamnet.helpers import (
    ROSTER,
    TEAM,
    WAIT_S,
    obs_bytes,
    reads_the_team,
    running,
    session,
    status_barrier,
    wait_until,
)

T = 10.0
# A daemon's start on a loaded 2-core machine; a bound against hangs.
DAEMON_BOUND_S = 300.0


def test_the_shipped_readers_include_the_observer() -> None:
    etc_team = load_team(Path(__file__).resolve().parents[2] / "etc")
    assert all(OBSERVER_NAME in c.teamnet.readers for c in etc_team.values())


@pytest.mark.parametrize("mode", ["client", "peer"])
async def test_the_observer_reads_the_team_and_cannot_publish(tmp_path: Path, mode: str) -> None:
    """The view's own zenoh configuration (client of alpha, or the view's default: a peer
    linked to every member) reads alpha, then puts perfect messages of every kind on bravo's,
    alpha's and its own keys and declares bravo's liveliness token: alpha accepts none,
    counts none as dropped (zenoh refused them), and never sees bravo."""
    etc = copy_etc(tmp_path)
    alpha_cfg = load_team(etc)["alpha"].teamnet
    connect = alpha_cfg.listen if mode == "client" else member_endpoints(etc)
    cfg, team, roster = observer_config(LiveOptions(etc, connect=connect, multicast=False))
    assert cfg.mode == mode
    zc = zenoh_config(cfg, team=team, user=OBSERVER_NAME, roster=roster, base_dir=etc)
    alpha_node = TeamNode.from_config(alpha_cfg, team=TEAM, robot="alpha", roster=ROSTER,
                                      base_dir=etc, clock=MonotonicClock())  # fmt: skip
    async with running(alpha_node) as alpha, session(zc) as observer:
        await reads_the_team(observer, alpha, T)  # the observer reads ...
        before = alpha.status()
        token = observer.liveliness().declare_token(keys.alive_key(TEAM, "bravo"))
        for seq in range(1, 101):  # ... and writes: perfect messages, each kind, several keys
            for robot in ("bravo", "alpha", OBSERVER_NAME):
                observer.put(keys.topic_key(TEAM, robot, "obs"), obs_bytes(robot, seq, 1.0))
                util = UtilMessage(Header(robot, seq, T), UtilityReport(robot, {}, "active",
                                                                        None, T))  # fmt: skip
                observer.put(keys.topic_key(TEAM, robot, "util"), encode(util))
        replies = await status_barrier(observer, "alpha")
        after = alpha.status()
        present = alpha.present()
        token.undeclare()  # type: ignore[no-untyped-call]
    assert len(replies) == 1  # the barrier was answered: the link carried the puts
    assert replies[0] is not None
    assert after["teammates"]["bravo"]["received"] == 0
    assert OBSERVER_NAME not in after["teammates"]
    assert after["dropped"] == before["dropped"]  # refused inside zenoh: not even a drop
    assert "bravo" not in present


def test_team_certs_issues_the_observer_its_certificate(tmp_path: Path) -> None:
    etc = copy_etc(tmp_path)
    out = tmp_path / "pki"
    done = run_csfd("team", "certs", "--config-dir", str(etc), "--out", str(out))
    assert done.returncode == 0, done.stderr
    cert = x509.load_pem_x509_certificate((out / f"{OBSERVER_NAME}.crt").read_bytes())
    (cn,) = cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)
    assert cn.value == OBSERVER_NAME
    assert (out / f"{OBSERVER_NAME}.key").stat().st_mode & 0o077 == 0  # the key: owner only


async def test_a_running_daemon_accepts_nothing_the_observer_puts(tmp_path: Path) -> None:
    """`csfd run --sim --robot alpha` as a process: the observer (the view's own zenoh
    configuration) reads its observations, then puts bravo's messages and alpha's own and
    declares bravo's token; the daemon's status (its socket) counts none of it."""
    etc = copy_etc(tmp_path)
    cfg, team, roster = observer_config(
        LiveOptions(etc, connect=load_team(etc)["alpha"].teamnet.listen, multicast=False)
    )
    zc = zenoh_config(cfg, team=team, user=OBSERVER_NAME, roster=roster, base_dir=etc)
    status_socket = socket_path(str(tmp_path / "run"), "alpha")
    with (tmp_path / "alpha.log").open("wb") as log:
        async with csfd_spawned("run", "--sim", "--robot", "alpha", "--config-dir", str(etc),
                                stdout=log, stderr=subprocess.STDOUT):  # fmt: skip
            # The observer is a client: alpha must listen.
            await first_status(status_socket, DAEMON_BOUND_S, WAIT_S)
            async with session(zc) as observer:
                heard: list[str] = []
                obs_key = keys.topic_key(TEAM, "alpha", "obs")
                sub = observer.declare_subscriber(obs_key, lambda s: heard.append(str(s.key_expr)))
                await wait_until(lambda: bool(heard), DAEMON_BOUND_S)  # the observer reads
                sub.undeclare()  # type: ignore[no-untyped-call]
                before = (await request_status(status_socket, WAIT_S))["devices"]["teamnet"]
                token = observer.liveliness().declare_token(keys.alive_key(TEAM, "bravo"))
                for seq in range(1, 101):
                    for robot in ("bravo", "alpha"):
                        observer.put(keys.topic_key(TEAM, robot, "obs"), obs_bytes(robot, seq, 1.0))
                status_key = keys.topic_key(TEAM, "alpha", "status")
                replies = await asyncio.to_thread(
                    lambda: [r.ok for r in observer.get(status_key, timeout=WAIT_S)]
                )  # the barrier: answered after the daemon took in what came before
                after = (await request_status(status_socket, WAIT_S))["devices"]["teamnet"]
                token.undeclare()  # type: ignore[no-untyped-call]
    assert len(replies) == 1
    assert after["teammates"]["bravo"]["received"] == before["teammates"]["bravo"]["received"] == 0
    assert after["dropped"] == before["dropped"]
    assert "bravo" not in after["present"]
