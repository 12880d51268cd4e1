"""Security: outsiders can neither publish nor read; a teammate cannot speak for another.

Certificates come from a throw-away team CA made per test (teamnet.pki).
"""

from __future__ import annotations

import asyncio
import dataclasses
import json
import shutil
from pathlib import Path

import pytest
import zenoh

from csfd.clock import MonotonicClock
from csfd.config import Config, load_team
from teamnet import keys
from teamnet.config import TeamnetConfig
from teamnet.errors import TeamnetError
from teamnet.node import TeamNode
from teamnet.pki import TeamCA
from teamnet.zconfig import SecurityConfigError, zenoh_config
from tests.conftest import copy_etc
from tests.teamnet.helpers import (
    ETC_DIR,
    ROSTER,
    TEAM,
    free_port,
    loopback,
    make_node,
    net_config,
    obs_bytes,
    observation,
    pose_x_arrived,
    put_until_linked,
    reads_the_team,
    running,
    session,
    status_barrier,
    wait_until,
)

T = 10.0


def credentials(tmp_path: Path, **override: str) -> Path:
    """The test credentials with some passwords replaced (an outsider's guesses)."""
    lines = (ETC_DIR / "zenoh" / "test-credentials.txt").read_text().splitlines()
    users = dict(line.split(":", 1) for line in lines)
    users.update(override)
    path = tmp_path / "creds.txt"
    path.write_text("".join(f"{u}:{p}\n" for u, p in users.items()))
    return path


async def eavesdrop(
    outsider: zenoh.Session, claims: str, *, listener: TeamNode, speaker: TeamNode
) -> list[str]:
    """The outsider subscribes to every csf key and puts observations in `claims`'s name
    while two members talk, until `listener` has 20 from `speaker`; what it heard."""
    heard: list[str] = []
    sub = outsider.declare_subscriber(
        "csf/**", lambda s: heard.append(str(s.key_expr)), allowed_origin=zenoh.Locality.REMOTE
    )
    n = 0

    def traffic() -> bool:
        nonlocal n
        n += 1
        outsider.put(keys.topic_key(TEAM, claims, "obs"), obs_bytes(claims, n, 1.0))
        listener.publish_observation(observation(listener.robot, T))
        speaker.publish_observation(observation(speaker.robot, T))
        return bool(listener.status()["teammates"][speaker.robot]["received"] >= 20)

    await wait_until(traffic)
    sub.undeclare()  # type: ignore[no-untyped-call]
    return heard


@pytest.mark.parametrize(
    ("user", "password"),
    [("charlie", "guessed-wrong"), ("mallory", "mallory-pw")],
    ids=["wrong-password", "unknown-user"],
)
async def test_wrong_credentials_can_neither_publish_nor_read(
    tmp_path: Path, user: str, password: str
) -> None:
    port = free_port()
    good = net_config([loopback(port)])
    bad_creds = credentials(tmp_path, **{user: password})
    outsider_cfg = dataclasses.replace(
        net_config([], [loopback(port)]), credentials_file=str(bad_creds)
    )
    async with (
        running(make_node("bravo", good)) as bravo,
        running(make_node("alpha", net_config([], [loopback(port)]))) as alpha,
        session(
            zenoh_config(outsider_cfg, team=TEAM, user=user, roster=ROSTER, base_dir=ETC_DIR)
        ) as outsider,
    ):
        # The members talk all along ...
        heard = await eavesdrop(outsider, "charlie", listener=bravo, speaker=alpha)
        tokens = await asyncio.to_thread(
            lambda: [r for r in outsider.liveliness().get("csf/**", timeout=1.0) if r.ok]
        )
        assert tokens == []  # ... the outsider sees no one,
        assert heard == []  # hears nothing,
        assert bravo.status()["teammates"]["charlie"]["received"] == 0  # and is not heard,
        assert outsider.info.peers_zid() == []  # because it has no link at all.
        assert "alpha" in bravo.teammates()


async def test_wrong_credentials_in_client_mode_fail_at_once(tmp_path: Path) -> None:
    port = free_port()
    bad = dataclasses.replace(
        net_config([], [loopback(port)]),
        mode="client",
        credentials_file=str(credentials(tmp_path, alpha="guessed-wrong")),
    )
    async with running(make_node("bravo", net_config([loopback(port)]))):
        with pytest.raises(TeamnetError, match="cannot open the zenoh session"):
            async with make_node("alpha", bad):
                pass


def mtls(ca: TeamCA, name: str, listen: list[str], connect: list[str], acl: bool) -> TeamnetConfig:
    files = ca.issue(name)
    return net_config(
        listen,
        connect,
        tls="mtls",
        tls_root_ca=str(ca.root),
        tls_certificate=str(files.certificate),
        tls_private_key=str(files.private_key),
        acl=acl,
    )


@pytest.mark.parametrize("member_listens", [False, True], ids=["goalie-listens", "bravo-listens"])
async def test_a_teammate_cannot_send_in_another_robots_name(
    tmp_path: Path, member_listens: bool
) -> None:
    """mtls + acl: bravo (a member with its own valid certificate) tries to speak for alpha."""
    ca = TeamCA.create(tmp_path)
    g_ep, b_ep = f"tls/127.0.0.1:{free_port()}", f"tls/localhost:{free_port()}"
    if member_listens:
        goalie_cfg = mtls(ca, "goalie", [], [b_ep], acl=True)
        bravo_cfg = mtls(ca, "bravo", [b_ep.replace("localhost", "127.0.0.1")], [], acl=False)
    else:
        goalie_cfg = mtls(ca, "goalie", [g_ep], [], acl=True)
        bravo_cfg = mtls(ca, "bravo", [], [g_ep.replace("127.0.0.1", "localhost")], acl=False)
    bravo_zc = zenoh_config(bravo_cfg, team=TEAM, user="bravo", roster=ROSTER, base_dir=ETC_DIR)
    async with session(bravo_zc) as bravo, running(make_node("goalie", goalie_cfg)) as goalie:
        seq = await put_until_linked(bravo, "bravo", [goalie])
        await asyncio.sleep(0.05)
        before = goalie.status()["dropped"]
        # 1. alpha's key, a perfect alpha message: zenoh's access control drops it.
        bravo.put(keys.topic_key(TEAM, "alpha", "obs"), obs_bytes("alpha", 1, 99.0))
        # 2. bravo's own key, a message claiming to be alpha's: our check drops it.
        bravo.put(keys.topic_key(TEAM, "bravo", "obs"), obs_bytes("alpha", 2, 98.0))
        # 3. then bravo's honest message, on the same link and priority (so it comes last).
        bravo.put(keys.topic_key(TEAM, "bravo", "obs"), obs_bytes("bravo", seq + 1, 7.0))

        await wait_until(pose_x_arrived([goalie], "bravo", 7.0))
        st = goalie.status()
        assert st["teammates"]["alpha"]["received"] == 0
        assert "alpha" not in goalie.teammates()
        assert st["dropped"].get("forged", 0) == before.get("forged", 0) + 1
        assert sum(st["dropped"].values()) == sum(before.values()) + 1  # only the forged one


async def test_certificates_from_another_ca_get_no_link(tmp_path: Path) -> None:
    team_ca = TeamCA.create(tmp_path / "team")
    rogue_ca = TeamCA.create(tmp_path / "rogue", "rogue-ca")
    ep = free_port()
    goalie_cfg = mtls(team_ca, "goalie", [f"tls/127.0.0.1:{ep}"], [], acl=True)
    alpha_cfg = mtls(team_ca, "alpha", [], [f"tls/localhost:{ep}"], acl=True)
    # A rogue certificate with a member's name, signed by the wrong CA.
    rogue_cfg = mtls(rogue_ca, "bravo", [], [f"tls/localhost:{ep}"], acl=False)
    rogue_zc = zenoh_config(rogue_cfg, team=TEAM, user="bravo", roster=ROSTER, base_dir=ETC_DIR)
    async with (
        running(make_node("goalie", goalie_cfg)) as goalie,
        running(make_node("alpha", alpha_cfg)) as alpha,
        session(rogue_zc) as rogue,
    ):
        heard = await eavesdrop(rogue, "bravo", listener=goalie, speaker=alpha)
        assert heard == []
        assert goalie.status()["teammates"]["bravo"]["received"] == 0
        assert rogue.info.peers_zid() == []


def test_inconsistent_security_settings_are_refused() -> None:
    base = net_config(["tcp/127.0.0.1:1"])
    with pytest.raises(SecurityConfigError, match="not tls/"):
        zenoh_config(
            dataclasses.replace(base, tls="tls"),
            team=TEAM,
            user="alpha",
            roster=ROSTER,
            base_dir=ETC_DIR,
        )
    with pytest.raises(SecurityConfigError, match="acl needs"):
        zenoh_config(
            dataclasses.replace(base, acl=True),
            team=TEAM,
            user="alpha",
            roster=ROSTER,
            base_dir=ETC_DIR,
        )
    with pytest.raises(SecurityConfigError, match="no line for user"):
        zenoh_config(base, team=TEAM, user="mallory", roster=ROSTER, base_dir=ETC_DIR)


def test_every_robot_of_etc_gets_a_zenoh_config() -> None:
    """The committed etc/ builds: credentials and mutual TLS with access control for each
    member, explicit loopback mesh."""
    team = load_team(ETC_DIR)
    assert sorted(team) == sorted(ROSTER)
    listens: set[str] = set()
    for name, cfg in team.items():
        zc = zenoh_config(
            cfg.teamnet, team=cfg.team.name, user=name, roster=ROSTER, base_dir=ETC_DIR
        )
        assert json.loads(zc.get_json("transport/auth/usrpwd/user")) == name
        assert json.loads(zc.get_json("transport/link/tx/lease")) == 1200
        # Identity binding is on as shipped: mutual TLS and access control.
        assert json.loads(zc.get_json("transport/link/tls/enable_mtls")) is True
        acl = json.loads(zc.get_json("access_control"))
        assert acl["enabled"] is True
        assert acl["default_permission"] == "deny"
        subjects = {s["id"]: s["cert_common_names"] for s in acl["subjects"]}
        assert subjects["readers"] == ["watch", "observer"]  # the zenoh CLI and csfd view
        assert subjects["referee"] == ["referee"]
        assert subjects[f"robot-{name}"] == [name]
        assert all(e.startswith("tls/") for e in (*cfg.teamnet.listen, *cfg.teamnet.connect))
        listens.update(cfg.teamnet.listen)
        # Each robot connects to every other robot's listener (a full mesh).
        others = {e for n, c in team.items() if n != name for e in c.teamnet.listen}
        assert set(cfg.teamnet.connect) == others
    assert len(listens) == len(ROSTER)


@pytest.mark.parametrize("auth", ["usrpwd", "mtls", "mtls+acl"])
async def test_a_reader_cannot_publish(tmp_path: Path, auth: str) -> None:
    """The read-only `watch` login (csfd team watch, the zenoh CLI) reads the team but every
    robot refuses what it writes, in every auth mode (it used to get 320 junk messages
    accepted)."""
    port = free_port()
    if auth == "usrpwd":
        alpha_cfg = net_config([loopback(port)], readers=("watch",))
        watch_cfg = net_config([], [loopback(port)], mode="client", readers=("watch",))
    else:
        ca = TeamCA.create(tmp_path)
        acl = auth == "mtls+acl"
        alpha_cfg = dataclasses.replace(
            mtls(ca, "alpha", [f"tls/127.0.0.1:{port}"], [], acl=acl), readers=("watch",)
        )
        watch_cfg = dataclasses.replace(
            mtls(ca, "watch", [], [f"tls/localhost:{port}"], acl=False), mode="client"
        )
    watch_zc = zenoh_config(watch_cfg, team=TEAM, user="watch", roster=ROSTER, base_dir=ETC_DIR)
    async with running(make_node("alpha", alpha_cfg)) as alpha, session(watch_zc) as watch:
        await reads_the_team(watch, alpha, T)  # the reader reads ...
        before = alpha.status()
        for seq in range(1, 321):  # ... and tries to write: a perfect bravo message each time
            watch.put(keys.topic_key(TEAM, "bravo", "obs"), obs_bytes("bravo", seq, 1.0))
        replies = await status_barrier(watch, "alpha")
        after = alpha.status()
    assert len(replies) == 1  # the barrier was answered
    assert replies[0] is not None
    assert after["queries_served"] == before["queries_served"] + 1
    assert after["teammates"].get("bravo", {}).get("received", 0) == 0
    assert after["dropped"] == before["dropped"]  # refused inside zenoh: not even a drop


def shipped_team(tmp_path: Path) -> tuple[Path, dict[str, Config]]:
    """The shipped etc/ on private loopback ports, with a fresh team PKI made the way set-up
    makes it (one certificate per member and reader, CN = the name)."""
    etc = copy_etc(tmp_path)
    pki = etc / "zenoh" / "pki"
    shutil.rmtree(pki, ignore_errors=True)  # the working tree's own, if any: not used here
    ca = TeamCA.create(pki)
    for name in (*ROSTER, "watch"):
        ca.issue(name)
    return etc, load_team(etc)


@pytest.mark.parametrize("bravo_listens", [False, True], ids=["bravo-connects", "bravo-listens"])
async def test_the_shipped_configuration_binds_each_robots_data_to_that_robot(
    tmp_path: Path, bravo_listens: bool
) -> None:
    """Issue 17 item 1: a session holding all of bravo's credentials (its certificate, key
    and password) cannot make teammates accept data on alpha's keys, whichever side opens
    the link."""
    etc, team = shipped_team(tmp_path)
    assert {c.teamnet.tls for c in team.values()} == {"mtls"}
    assert all(c.teamnet.acl for c in team.values())

    def member(name: str) -> TeamNode:
        return TeamNode.from_config(
            team[name].teamnet, team=TEAM, robot=name, roster=ROSTER, base_dir=etc,
            clock=MonotonicClock(),
        )  # fmt: skip

    shipped = team["bravo"].teamnet
    # The attacker runs its own zenoh, without access control of its own.
    bravo_cfg = dataclasses.replace(
        shipped,
        acl=False,
        listen=shipped.listen if bravo_listens else (),
        connect=() if bravo_listens else shipped.connect,
    )
    bravo_zc = zenoh_config(bravo_cfg, team=TEAM, user="bravo", roster=ROSTER, base_dir=etc)
    async with (
        running(member("goalie")) as goalie,
        running(member("charlie")) as charlie,
        session(bravo_zc) as bravo,
    ):
        seq = await put_until_linked(bravo, "bravo", [goalie, charlie])
        before = {n.robot: n.status()["dropped"] for n in (goalie, charlie)}
        # alpha's key, perfect alpha messages: zenoh's access control drops them.
        for forged_seq in range(1, 11):
            bravo.put(keys.topic_key(TEAM, "alpha", "obs"), obs_bytes("alpha", forged_seq, 99.0))
        # bravo's own key, a message claiming to be alpha's: the node's check drops it.
        bravo.put(keys.topic_key(TEAM, "bravo", "obs"), obs_bytes("alpha", 11, 98.0))
        # Then an honest message on the same link and priority, so it arrives last.
        bravo.put(keys.topic_key(TEAM, "bravo", "obs"), obs_bytes("bravo", seq + 1, 7.0))

        await wait_until(pose_x_arrived([goalie, charlie], "bravo", 7.0))
        for n in (goalie, charlie):
            st = n.status()
            assert st["teammates"]["alpha"]["received"] == 0
            assert "alpha" not in n.teammates()
            dropped = st["dropped"]
            assert dropped.get("forged", 0) == before[n.robot].get("forged", 0) + 1
            assert sum(dropped.values()) == sum(before[n.robot].values()) + 1


def test_a_node_without_its_certificate_is_refused_before_zenoh_starts(tmp_path: Path) -> None:
    """A connecting-only node (csfd team watch) without its files used to link to no one,
    silently; a listening one failed inside zenoh."""
    ca = TeamCA.create(tmp_path)
    cfg = mtls(ca, "alpha", [], ["tls/localhost:7447"], acl=True)
    cfg = dataclasses.replace(
        cfg,
        tls_certificate=str(tmp_path / "{name}.crt"),
        tls_private_key=str(tmp_path / "{name}.key"),
    )
    zenoh_config(cfg, team=TEAM, user="alpha", roster=ROSTER, base_dir=ETC_DIR)  # its own: fine
    with pytest.raises(SecurityConfigError) as info:
        zenoh_config(cfg, team=TEAM, user="watch", roster=ROSTER, base_dir=ETC_DIR)
    assert str(info.value).startswith(
        f"teamnet.tls_certificate: no such file: {tmp_path / 'watch.crt'} (make the team's"
    )
