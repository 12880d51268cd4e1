"""The referee on teamnet: its message on the wire, its reader's checks, and that only the
referee's credential can put a decision a robot accepts (mtls + acl, real zenoh on loopback).
"""

from __future__ import annotations

import asyncio
import dataclasses
from pathlib import Path

import msgpack
import pytest

from csfd.clock import MonotonicClock, VirtualClock
from csfd.model.geometry import Pose2D
from csfd.model.referee import GamePhase, RefereeDecision, Side
from teamnet import keys
from teamnet.errors import DropReason, MessageError
from teamnet.membus import MemoryNetwork
from teamnet.messages import Header, RefereeMessage, decode, encode
from teamnet.pki import TeamCA
from teamnet.referee import RefereeReader, RefereeSender
from teamnet.zconfig import SecurityConfigError, acl_rules, zenoh_config
from tests.conftest import copy_etc, run_csfd
from tests.teamnet.helpers import (
    ETC_DIR,
    ROSTER,
    TEAM,
    free_port,
    make_node,
    put_until_linked,
    running,
    session,
    wait_until,
)
from tests.teamnet.test_security import mtls

DECISION = RefereeDecision(
    GamePhase.KICKOFF_PREPARE, Side.THEM, 1, 2, 2, 12.5, 312.5,
    (Pose2D(-4.0, 0.0, 0.0), Pose2D(-1.0, 0.5, 0.25)),
)  # fmt: skip


def referee_bytes(
    decision: RefereeDecision, seq: int, sender: str = "referee", ep: int = 1
) -> bytes:
    return encode(RefereeMessage(Header(sender, seq, 3.0, ep), decision))


def test_a_decision_goes_through_the_wire_unchanged() -> None:
    for phase in GamePhase:
        for side in (Side.US, Side.THEM, None):
            d = dataclasses.replace(DECISION, phase=phase, kickoff=side)
            msg = decode(referee_bytes(d, 7))
            assert isinstance(msg, RefereeMessage)
            assert msg.decision == d
            assert msg.header == Header("referee", 7, 3.0, 1)


def test_the_wire_form_is_the_declared_map() -> None:
    raw = msgpack.unpackb(referee_bytes(DECISION, 7))
    assert raw == {
        "v": 2, "k": "referee", "src": "referee", "ep": 1, "seq": 7, "t_ms": 3000,
        "ph": "kickoff_prepare", "ko": "them", "score": {"us": 1, "them": 2}, "half": 2,
        "clock_s": 12.5, "played_s": 312.5,
        "kop": {"x_m": [-4.0, -1.0], "y_m": [0.0, 0.5], "th_rad": [0.0, 0.25]},
    }  # fmt: skip


@pytest.mark.parametrize(
    ("field", "value", "reason"),
    [
        ("ph", "celebrating", DropReason.BAD_VALUE),
        ("ko", "neither", DropReason.BAD_VALUE),
        ("half", 0, DropReason.BAD_VALUE),
        ("score", {"us": -1, "them": 0}, DropReason.BAD_VALUE),
        ("played_s", float("nan"), DropReason.BAD_VALUE),
        ("kop", {"x_m": [0.0], "y_m": [], "th_rad": [0.0]}, DropReason.BAD_VALUE),
    ],
)
def test_a_bad_field_is_named(field: str, value: object, reason: DropReason) -> None:
    raw = msgpack.unpackb(referee_bytes(DECISION, 1))
    raw[field] = value
    with pytest.raises(MessageError) as e:
        decode(msgpack.packb(raw))
    assert e.value.reason is reason


def test_the_reader_takes_only_the_referees_news_on_its_key() -> None:
    reader = RefereeReader(TEAM)
    key = keys.referee_key(TEAM)
    assert key == "csf/csf/referee"
    assert reader.receive(key, referee_bytes(DECISION, 5), 1.0) is not None
    assert reader.receive(key, referee_bytes(DECISION, 5), 1.1) is None  # not news
    assert reader.receive(key, referee_bytes(DECISION, 4), 1.2) is None  # older
    assert reader.receive(key, referee_bytes(DECISION, 9, sender="alpha"), 1.3) is None
    assert reader.receive("csf/other/referee", referee_bytes(DECISION, 9), 1.4) is None
    assert reader.receive(key, b"\x93junk", 1.5) is None
    assert reader.receive(key, 99999, 1.6) is None
    later = dataclasses.replace(DECISION, phase=GamePhase.PLAYING)
    assert reader.receive(key, referee_bytes(later, 0, ep=2), 2.0) is not None  # restarted
    heard = reader.latest(2.5)
    assert heard is not None
    assert (heard.decision, heard.seq, heard.age_s) == (later, 0, 0.5)
    assert reader.received == 2
    assert reader.dropped == {
        "out_of_order": 2, "forged": 1, "bad_key": 1, "not_msgpack": 1, "oversized": 1,
    }  # fmt: skip


async def test_the_sender_puts_changes_at_once_and_repeats_the_rest() -> None:
    """On an in-memory bus (as a fast match publishes): a change goes out in the same call,
    an unchanged decision (clocks aside) only every period."""
    clock = VirtualClock()
    net = MemoryNetwork(clock, seed=1)
    ref_bus, robot_bus = net.bus(4096), net.bus(4096)
    await ref_bus.open()
    await robot_bus.open()
    sub = robot_bus.subscribe(keys.referee_key(TEAM), 64, False)
    sender = RefereeSender(ref_bus, TEAM, period_s=0.5)
    puts = []
    step_s = 0.125  # exact in binary: the periods fall on steps
    for i in range(13):  # 1.5 s: the clocks run, nothing else changes ...
        clock.advance(step_s if i else 0.0)
        running_clock = dataclasses.replace(DECISION, played_s=100.0 + step_s * i)
        puts.append(sender.offer(running_clock, clock.now_s()))
    clock.advance(step_s)  # ... then a change, 0.125 s after the last put
    stopped = dataclasses.replace(DECISION, phase=GamePhase.STOPPED)
    puts.append(sender.offer(stopped, clock.now_s()))
    clock.advance(1.0)
    reader = RefereeReader(TEAM)
    for key, payload, rx_s in sub.take():
        reader.receive(key, payload, rx_s)
    assert [i for i, put in enumerate(puts) if put] == [0, 4, 8, 12, 13]
    heard = reader.latest(clock.now_s())
    assert heard is not None
    assert heard.decision.phase is GamePhase.STOPPED
    assert (reader.received, sender.sent) == (5, 5)
    await ref_bus.close()
    await robot_bus.close()


def test_no_robot_may_be_named_referee() -> None:
    with pytest.raises(SecurityConfigError, match="referee"):
        acl_rules(TEAM, ["goalie", "referee"], [])


@pytest.mark.parametrize("acl", [True, False], ids=["acl", "no-acl"])
async def test_only_the_referees_certificate_puts_a_decision_a_robot_accepts(
    tmp_path: Path, acl: bool
) -> None:
    """alpha, a member with its own valid certificate, puts perfect referee messages on the
    referee key (src = referee, higher sequence numbers) while the referee puts its own.
    With the shipped access control the goalie's reader accepts only the referee's; without
    it (the control case) alpha's forgery gets through: the ACL is what stops it."""
    ca = TeamCA.create(tmp_path)
    ep = f"tls/127.0.0.1:{free_port()}"
    connect = [ep.replace("127.0.0.1", "localhost")]
    goalie_cfg = mtls(ca, "goalie", [ep], [], acl=acl)
    alpha_cfg = mtls(ca, "alpha", [], connect, acl=False)
    referee_cfg = mtls(ca, "referee", [], connect, acl=False)
    zc = {
        name: zenoh_config(cfg, team=TEAM, user=name, roster=ROSTER, base_dir=ETC_DIR)
        for name, cfg in (("alpha", alpha_cfg), ("referee", referee_cfg))
    }
    forged = dataclasses.replace(DECISION, phase=GamePhase.STOPPED, score_us=99)
    honest = dataclasses.replace(DECISION, phase=GamePhase.PLAYING)
    async with (
        running(make_node("goalie", goalie_cfg, clock=MonotonicClock())) as goalie,
        session(zc["alpha"]) as alpha,
        session(zc["referee"]) as referee,
    ):
        await put_until_linked(alpha, "alpha", [goalie])  # alpha's link is up and heard
        sub = goalie.subscribe(keys.referee_key(TEAM))
        reader = RefereeReader(TEAM)
        accepted: list[RefereeDecision] = []
        seq = 0

        def exchange() -> bool:
            nonlocal seq
            seq += 1
            alpha.put(keys.referee_key(TEAM), referee_bytes(forged, 10_000 + seq, ep=7))
            referee.put(keys.referee_key(TEAM), referee_bytes(honest, seq, ep=3))
            for key, payload, rx_s in sub.take():
                msg = reader.receive(key, payload, rx_s)
                if msg is not None:
                    accepted.append(msg.decision)
            honest_heard = accepted.count(honest) >= 20
            return honest_heard and (acl or forged in accepted)

        await wait_until(exchange)
        await asyncio.sleep(0)
        if acl:
            assert set(accepted) == {honest}  # not one of alpha's forgeries
            assert reader.dropped == {}  # dropped inside zenoh, before any Python saw it
        else:
            assert forged in accepted


def test_team_certs_issues_the_referees_certificate(tmp_path: Path) -> None:
    etc = copy_etc(tmp_path)
    pki = tmp_path / "pki"
    done = run_csfd("team", "certs", "--config-dir", str(etc), "--out", str(pki))
    assert done.returncode == 0, done.stderr
    assert "referee: " in done.stdout
    assert (pki / "referee.key").stat().st_mode & 0o777 == 0o600
    assert (pki / "referee.crt").is_file()
