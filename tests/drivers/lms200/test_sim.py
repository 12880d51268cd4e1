"""The simulated LMS200 as a state machine, driven with explicit times (no I/O, no sleeping):
every answer, NAK, mode change, baud emulation, scan pacing and power cycle of protocols.md 8."""

from __future__ import annotations

import dataclasses
import math
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.errors import FrameError
from drivers.lms200 import codec
from drivers.lms200.codec import (
    ACK,
    NAK,
    Command,
    Mode,
    Response,
    Telegram,
    Units,
    Variant,
)
from drivers.lms200.framer import Framer, Signal
from drivers.lms200.sim import FixedRanges, SimulatedLms200
from tests.drivers.clocks import ManualClock


class Link:
    """Collects what the simulator writes; reports the host's line speed."""

    def __init__(self, baud: int | None = 9600) -> None:
        self.baud = baud
        self.out = bytearray()
        self.connected = True

    def write(self, data: bytes) -> None:
        self.out += data

    def line_baud(self) -> int | None:
        return self.baud

    def take(self) -> bytes:
        data = bytes(self.out)
        self.out.clear()
        return data


class Rig:
    def __init__(self, **kw: object) -> None:
        self.clock = ManualClock(0.0)
        self.link = Link()
        kw.setdefault("range_noise_m", 0.0)
        self.sim = SimulatedLms200(FixedRanges(2.0), clock=self.clock, **kw)  # type: ignore[arg-type]
        self.sim.attach(self.link)
        self.framer = Framer(from_device=True)

    def advance(self, dt: float) -> None:
        self.clock.t += dt
        self.sim.tick(self.clock.t)

    def send(self, t: Telegram | bytes) -> list[Telegram | Signal]:
        raw = t if isinstance(t, bytes) else t.to_bytes()
        # A host sends its next request once the previous answer has arrived.
        self.advance(max(0.0, self.sim.line_free_at_s - self.clock.t))
        self.sim.line_settings_changed(self.link.baud)
        self.sim.feed(raw)
        return self.events()

    def events(self) -> list[Telegram | Signal]:
        out = []
        for e in self.framer.feed(self.link.take()):
            assert isinstance(e, Telegram | Signal)
            out.append(e)
        return out

    def ask(self, t: Telegram) -> Telegram:
        events = self.send(t)
        if t.command != Command.REQUEST_VALUES:  # scans streaming meanwhile are not the answer
            events = [e for e in events if getattr(e, "command", None) != Response.VALUES]
        assert events[0] is Signal.ACK, events
        assert len(events) == 2, events
        reply = events[1]
        assert isinstance(reply, Telegram)
        assert reply.status == codec.HEALTHY_STATUS
        assert reply.address == 0x80
        return reply


@pytest.fixture
def rig() -> Rig:
    r = Rig()
    r.advance(0.0)
    assert r.events()[0].command == Response.POWER_ON  # type: ignore[union-attr]
    return r


def test_power_on_telegram_after_the_delay() -> None:
    r = Rig(power_on_delay_s=1.5)
    r.advance(1.0)
    assert r.link.take() == b""
    # While booting it hears nothing.
    r.sim.feed(codec.request(Command.TYPE).to_bytes())
    assert r.sim.counters.bytes_dropped_powered_off == 7
    r.advance(0.6)
    (t,) = r.events()
    assert isinstance(t, Telegram)
    assert t.command == Response.POWER_ON
    assert codec.parse_type(t).startswith("LMS200;30106")


def test_ack_then_answer_with_status_10(rig: Rig) -> None:
    assert codec.parse_type(rig.ask(codec.request(Command.TYPE))) == "LMS200;30106 "
    status = codec.parse_status_reply(rig.ask(codec.request(Command.STATUS)))
    assert status.operating_mode == Mode.ON_REQUEST
    assert status.variant == Variant(180, 50)
    assert status.units == Units.MM
    assert rig.ask(codec.request(Command.ERRORS)).command == Response.ERRORS


def test_bad_crc_gets_only_nak(rig: Rig) -> None:
    raw = bytearray(codec.request(Command.TYPE).to_bytes())
    raw[-1] ^= 0x40
    assert rig.send(bytes(raw)) == [Signal.NAK]
    assert rig.sim.counters.naks == 1


def test_other_address_gets_nothing(rig: Rig) -> None:
    assert rig.send(codec.request(Command.TYPE, address=3)) == []
    assert rig.sim.counters.foreign_address == 1


def test_logically_wrong_requests_get_ack_and_92(rig: Rig) -> None:
    for bad in (
        codec.request(0x55),  # no such command
        codec.request(Command.SELECT_MODE, b"\x99"),  # no such mode
        codec.request(Command.SELECT_MODE, b"\x2e"),  # a mode the simulator does not stream
        codec.request(Command.REQUEST_VALUES, b"\x07"),
    ):
        assert rig.ask(bad).command == Response.NOT_ACKNOWLEDGED
    assert rig.sim.counters.not_acknowledged == 4


def test_password(rig: Rig) -> None:
    wrong = codec.select_mode(Mode.INSTALLATION, b"SICK_LMX")
    assert codec.parse_mode_reply(rig.ask(wrong)) == codec.ModeStatus.WRONG_PASSWORD
    assert rig.sim.mode == Mode.ON_REQUEST
    test = codec.select_mode(Mode.TEST_PASSWORD, b"SICK_LMS")
    assert codec.parse_mode_reply(rig.ask(test)) == codec.ModeStatus.OK
    assert rig.sim.mode == Mode.ON_REQUEST
    right = codec.select_mode(Mode.INSTALLATION, b"SICK_LMS")
    assert codec.parse_mode_reply(rig.ask(right)) == codec.ModeStatus.OK
    assert rig.sim.mode == Mode.INSTALLATION


def test_config_write_needs_installation_mode_and_updates_only_bytes_present() -> None:
    r = Rig(units=Units.CM)
    r.advance(0)
    r.events()
    block = codec.parse_config_reply(r.ask(codec.read_config()))
    assert block.units == Units.CM
    short = block.with_units(Units.MM).raw[:7]
    refused = r.ask(codec.request(Command.WRITE_CONFIG, short))
    ok, kept = codec.parse_write_config_reply(refused)
    assert not ok
    assert kept.units == Units.CM
    r.ask(codec.select_mode(Mode.INSTALLATION, b"SICK_LMS"))
    ok, new = codec.parse_write_config_reply(r.ask(codec.request(Command.WRITE_CONFIG, short)))
    assert ok
    assert new.units == Units.MM
    assert new.raw[7:] == block.raw[7:]
    assert r.sim.counters.eeprom_writes == 1
    # A bad units byte is refused and changes nothing.
    bad = bytearray(short)
    bad[6] = 9
    ok, _ = codec.parse_write_config_reply(r.ask(codec.request(Command.WRITE_CONFIG, bytes(bad))))
    assert not ok
    assert r.sim.counters.eeprom_writes == 1


def test_variants_accepted_and_refused(rig: Rig) -> None:
    v = codec.parse_variant_reply(rig.ask(codec.set_variant(Variant(100, 25))))
    assert v.accepted
    assert v.variant == Variant(100, 25)
    bad = codec.parse_variant_reply(rig.ask(codec.set_variant(Variant(180, 25))))
    assert not bad.accepted
    assert rig.sim.variant == Variant(100, 25)
    values = codec.parse_values_reply(rig.ask(codec.request_values()))
    assert len(values.values) == 401


def test_baud_change_answered_at_old_rate_then_wrong_rate_bytes_dropped(rig: Rig) -> None:
    reply = rig.ask(codec.set_baud(38400))  # host still at 9600: the answer is readable
    assert codec.parse_mode_reply(reply) == codec.ModeStatus.OK
    assert rig.sim.baud == 38400
    # The host forgot to switch: its bytes are dropped, nothing comes back.
    assert rig.send(codec.request(Command.TYPE)) == []
    assert rig.sim.counters.bytes_dropped_wrong_baud == 7
    rig.link.baud = 38400
    assert rig.ask(codec.request(Command.TYPE)).command == Response.TYPE


def test_output_at_the_wrong_rate_arrives_as_garbage(rig: Rig) -> None:
    rig.ask(codec.select_mode(Mode.CONTINUOUS_ALL))
    rig.link.baud = 500000  # host switched without telling the laser
    rig.advance(1.0)  # a B0 takes 763 ms at 9600
    assert rig.sim.counters.bytes_garbled_out > 0
    assert [e for e in rig.events() if isinstance(e, Telegram)] == []


def test_reset_answers_91_then_90_at_9600(rig: Rig) -> None:
    rig.ask(codec.set_baud(19200))
    rig.link.baud = 19200
    rig.ask(codec.select_mode(Mode.CONTINUOUS_ALL))
    reply = rig.ask(codec.request(Command.INIT))
    assert reply.command == Response.RESET_ACK
    assert rig.sim.baud == 9600
    assert rig.sim.mode == Mode.ON_REQUEST
    rig.link.baud = 9600
    rig.advance(0.2)
    (power_on,) = rig.events()
    assert isinstance(power_on, Telegram)
    assert power_on.command == Response.POWER_ON


def b0_count(events: list[Telegram | Signal]) -> int:
    return sum(1 for e in events if isinstance(e, Telegram) and e.command == Response.VALUES)


@pytest.mark.parametrize(
    ("baud", "variant", "scans_per_s"),
    [
        (500000, Variant(180, 50), 37.5),  # every scan: 732 bytes take 14.6 ms < 26.7 ms
        (500000, Variant(180, 100), 75.0),
        (500000, Variant(100, 25), 18.75),
        # 732 bytes take 190.6 ms at 38400: 8 periods per telegram (7 lost; SICK-TL says 8).
        (38400, Variant(180, 50), 37.5 / 8),
        (19200, Variant(180, 50), 37.5 / 15),  # 381 ms: 15 periods
        (9600, Variant(180, 50), 37.5 / 29),  # 763 ms: 29 periods (SICK-TL: 29 lost)
    ],
)
def test_continuous_output_rate_by_variant_and_baud(
    rig: Rig, baud: int, variant: Variant, scans_per_s: float
) -> None:
    rig.ask(codec.set_variant(variant))
    if baud != 9600:
        rig.ask(codec.set_baud(baud))
        rig.link.baud = baud
    rig.ask(codec.select_mode(Mode.CONTINUOUS_ALL))
    seconds = 12.0
    n = 0
    for _ in range(int(seconds * 1000)):
        rig.advance(0.001)
        n += b0_count(rig.events())
    assert n == pytest.approx(scans_per_s * seconds, abs=1.5)
    assert rig.sim.counters.scans_sent - n in (0, 1)  # one may still be on the line
    if baud == 500000:
        assert rig.sim.counters.scans_lost_line_busy == 0
    else:
        assert rig.sim.counters.scans_lost_line_busy > 0


def test_scan_leaves_when_its_last_byte_would_have(rig: Rig) -> None:
    rig.ask(codec.set_baud(500000))
    rig.link.baud = 500000
    rig.ask(codec.select_mode(Mode.CONTINUOUS_ALL))
    period = codec.VARIANT_180_HALF.scan_period_s
    line = codec.line_time_s(732, 500000)
    rig.advance(period + line - 0.0005)
    assert b0_count(rig.events()) == 0
    rig.advance(0.001)
    assert b0_count(rig.events()) == 1


def test_stop_streaming_with_20_25(rig: Rig) -> None:
    rig.ask(codec.select_mode(Mode.CONTINUOUS_ALL))
    rig.advance(2.0)
    assert b0_count(rig.events()) > 0
    rig.ask(codec.select_mode(Mode.ON_REQUEST))
    rig.advance(2.0)
    assert b0_count(rig.events()) == 0


def test_ranges_and_codes_in_the_b0() -> None:
    class Room:
        def ranges_m(self, angles_rad: np.ndarray) -> np.ndarray:
            r = np.full(angles_rad.shape, 3.0)
            r[angles_rad < 0] = math.inf  # nothing on the right
            r[angles_rad > 1.0] = 9.5  # beyond the 8 m mode's reach
            return r

    clock = ManualClock(0.0)
    link = Link()
    sim = SimulatedLms200(Room(), clock=clock, range_noise_m=0.01, seed=3)
    sim.attach(link)
    sim.tick(0.0)
    link.take()
    sim.feed(codec.request_values().to_bytes())
    events = Framer(from_device=True).feed(link.take())
    values = codec.parse_values_reply(events[1])  # type: ignore[arg-type]
    words = np.array(values.values)
    angles = Variant(180, 50).angles_rad()
    assert (words[angles < 0] == 0x1FFF).all()
    assert (words[angles > 1.0] == 0x1FF7).all()
    mid = words[(angles >= 0) & (angles <= 1.0)] / 1000.0
    assert abs(mid.mean() - 3.0) < 0.005
    assert 0.005 < mid.std() < 0.015  # the noise is there, about 1 cm


def test_power_cycle_keeps_eeprom_loses_rate_mode_and_variant(rig: Rig) -> None:
    rig.ask(codec.select_mode(Mode.INSTALLATION, b"SICK_LMS"))
    block = rig.sim.config.with_units(Units.CM)
    rig.ask(codec.write_config(block))
    rig.ask(codec.set_variant(Variant(100, 50)))
    rig.ask(codec.set_baud(500000))
    rig.link.baud = 500000
    rig.ask(codec.select_mode(Mode.CONTINUOUS_ALL))
    rig.advance(0.5)
    rig.events()
    rig.sim.power_cycle(off_s=0.3)
    rig.advance(0.2)
    assert rig.events() == []  # off: nothing
    rig.link.baud = 9600
    rig.advance(0.2)
    (power_on,) = rig.events()
    assert isinstance(power_on, Telegram)
    assert power_on.command == Response.POWER_ON
    assert rig.sim.baud == 9600
    assert rig.sim.mode == Mode.ON_REQUEST
    assert rig.sim.variant == Variant(180, 50)
    assert rig.sim.config.units == Units.CM
    rig.advance(1.0)
    assert b0_count(rig.events()) == 0


def test_tcp_has_no_line_speed_so_no_baud_emulation() -> None:
    clock = ManualClock(0.0)
    link = Link(baud=None)
    sim = SimulatedLms200(FixedRanges(1.0), clock=clock)
    sim.attach(link)
    sim.tick(0)
    sim.feed(codec.set_baud(500000).to_bytes())
    clock.t = sim.line_free_at_s
    sim.feed(codec.request(Command.TYPE).to_bytes())
    sim.tick(sim.line_free_at_s)
    events = Framer(from_device=True).feed(link.take())
    assert [e.command for e in events if isinstance(e, Telegram)] == [
        Response.POWER_ON,
        Response.MODE,
        Response.TYPE,
    ]


# State x input: every operating state against every command (h2-style table).
STATES = ["on_request", "installation", "continuous"]
INPUTS: dict[str, tuple[Telegram, int]] = {
    "type": (codec.request(Command.TYPE), Response.TYPE),
    "status": (codec.request(Command.STATUS), Response.STATUS),
    "errors": (codec.request(Command.ERRORS), Response.ERRORS),
    "read_config": (codec.read_config(), Response.CONFIG),
    "variant": (codec.set_variant(Variant(180, 50)), Response.VARIANT),
    "values": (codec.request_values(), Response.VALUES),
    "stop": (codec.select_mode(Mode.ON_REQUEST), Response.MODE),
    "start": (codec.select_mode(Mode.CONTINUOUS_ALL), Response.MODE),
    "install": (codec.select_mode(Mode.INSTALLATION, b"SICK_LMS"), Response.MODE),
    "write_config": (codec.request(Command.WRITE_CONFIG, bytes(7)), Response.WRITE_CONFIG),
    "permanent_baud": (codec.request(Command.PERMANENT_BAUD, b"\x00"), Response.PERMANENT_BAUD),
    "reset": (codec.request(Command.INIT), Response.RESET_ACK),
    "unknown": (codec.request(0x45), Response.NOT_ACKNOWLEDGED),
}
NEXT_MODE = {"stop": Mode.ON_REQUEST, "start": Mode.CONTINUOUS_ALL, "install": Mode.INSTALLATION}


@pytest.mark.parametrize("state", STATES)
@pytest.mark.parametrize("name", sorted(INPUTS))
def test_state_by_input(rig: Rig, state: str, name: str) -> None:
    if state == "installation":
        rig.ask(codec.select_mode(Mode.INSTALLATION, b"SICK_LMS"))
    elif state == "continuous":
        rig.ask(codec.select_mode(Mode.CONTINUOUS_ALL))
    before = rig.sim.mode
    telegram, expected = INPUTS[name]
    events = rig.send(telegram)
    if name != "values":  # scans streaming meanwhile are not the answer
        events = [e for e in events if getattr(e, "command", None) != Response.VALUES]
    assert Signal.ACK in events
    answers = [e for e in events if isinstance(e, Telegram)]
    assert answers[0].command == expected
    if name == "write_config":
        ok, _ = codec.parse_write_config_reply(answers[0])
        assert ok == (state == "installation")
    if name in NEXT_MODE:
        assert rig.sim.mode == NEXT_MODE[name]
    elif name == "reset":
        assert rig.sim.mode == Mode.ON_REQUEST
    else:
        assert rig.sim.mode == before
    assert bytes((ACK,)) != bytes((NAK,))


def test_a_request_cuts_short_the_scan_on_the_line(rig: Rig) -> None:
    rig.ask(codec.select_mode(Mode.CONTINUOUS_ALL))  # at 9600 a B0 takes 763 ms
    rig.advance(codec.VARIANT_180_HALF.scan_period_s + 0.3)
    assert rig.events() == []
    rig.sim.feed(codec.select_mode(Mode.ON_REQUEST).to_bytes())
    raw = rig.link.take()
    # About 0.3 s of the B0 (~290 bytes at 9600), then ACK and the answer.
    assert 250 < len(raw) - 1 - 10 < 330
    assert raw[:5] == bytes.fromhex("02 80 D6 02 B0")
    assert rig.framer.feed(raw) == []
    assert rig.framer.abandon_partial() == [Signal.ACK, codec.reply(Response.MODE, b"\x00")]
    assert rig.sim.counters.scans_truncated == 1
    assert rig.sim.counters.scans_sent == 0


REQUESTS = (
    [t for t, _ in INPUTS.values()]
    + [codec.set_baud(b) for b in (9600, 19200, 38400, 500000)]
    + [codec.set_variant(Variant(100, 25)), codec.select_mode(Mode.INSTALLATION, b"WRONG_PW")]
)


@given(
    st.lists(
        st.one_of(
            st.sampled_from(REQUESTS).map(lambda t: ("request", t)),
            st.binary(min_size=1, max_size=20).map(lambda b: ("garbage", b)),
            st.floats(0.0, 0.2).map(lambda dt: ("wait", dt)),
        ),
        max_size=40,
    )
)
@settings(max_examples=60, deadline=None)
def test_any_sequence_of_requests_garbage_and_time(steps: list[tuple[str, object]]) -> None:
    clock = ManualClock(0.0)
    link = Link(baud=None)  # no line speed: every request is heard
    sim = SimulatedLms200(FixedRanges(1.0), clock=clock, range_noise_m=0.0)
    sim.attach(link)
    sim.tick(0.0)
    host = Framer(from_device=True)
    acks = requests = 0
    for kind, value in steps:
        if kind == "wait":
            assert isinstance(value, float)
            clock.t += value
            sim.tick(clock.t)
        elif kind == "request":
            assert isinstance(value, Telegram)
            # Host discipline: whole telegrams, after the previous answer has left.
            clock.t = max(clock.t, sim.line_free_at_s)
            sim.tick(clock.t)
            listening = sim.ready  # after a reset it reboots and hears nothing for a while
            sim.feed(value.to_bytes())
            requests += listening
        else:
            assert isinstance(value, bytes)
            sim.feed(value.replace(b"\x02", b"\x03"))  # garbage without a start byte
        events = host.feed(link.take())
        acks += sum(1 for e in events if e is Signal.ACK)
        for e in events:
            if isinstance(e, Telegram):
                assert e.status == codec.HEALTHY_STATUS
    # Let everything pending leave, then give up partials cut short by later requests.
    clock.t += 2.0
    sim.tick(clock.t)
    events = host.feed(link.take()) + host.abandon_partial()
    acks += sum(1 for e in events if e is Signal.ACK)
    assert acks == requests == sim.counters.acks
    assert host.counters.crc_errors == 0 or sim.counters.scans_truncated > 0


def with_indices(block: codec.ConfigBlock) -> bytes:
    raw = bytearray(block.raw)
    raw[4] |= codec.AVAILABILITY_REALTIME_INDICES
    return bytes(raw)


def test_no_telegram_over_812_bytes_401_values_with_indices_are_refused(rig: Rig) -> None:
    # Issue 17.10: 401 values and the two real-time index bytes would make an 814-byte B0
    # (the LMS's limit is 812, protocols.md 5.1). The LMS refuses the combination either way.
    assert codec.values_telegram_bytes(361) == 732
    assert codec.values_telegram_bytes(401) == 812
    assert codec.values_telegram_bytes(401, realtime_indices=True) == 814
    rig.ask(codec.select_mode(Mode.INSTALLATION, b"SICK_LMS"))
    block = codec.parse_config_reply(rig.ask(codec.read_config()))
    ok, block = codec.parse_write_config_reply(
        rig.ask(codec.request(Command.WRITE_CONFIG, with_indices(block)))
    )
    assert ok
    assert block.realtime_indices
    # Indices on: 100/0.25 is refused, the old variant kept (BB 00).
    v = codec.parse_variant_reply(rig.ask(codec.set_variant(Variant(100, 25))))
    assert not v.accepted
    assert rig.sim.variant == codec.VARIANT_180_HALF
    # At 100/0.25 without indices, switching them on is refused (F7 00).
    off = bytearray(block.raw)
    off[4] &= ~codec.AVAILABILITY_REALTIME_INDICES
    ok, block = codec.parse_write_config_reply(rig.ask(codec.request(Command.WRITE_CONFIG, off)))
    assert ok
    assert codec.parse_variant_reply(rig.ask(codec.set_variant(Variant(100, 25)))).accepted
    ok, kept = codec.parse_write_config_reply(
        rig.ask(codec.request(Command.WRITE_CONFIG, with_indices(block)))
    )
    assert not ok
    assert not kept.realtime_indices
    values = codec.parse_values_reply(rig.ask(codec.request_values()))
    assert len(values.values) == 401


def test_401_values_with_indices_set_behind_the_protocol_stream_without_indices() -> None:
    # The state set directly (a test, a saved EEPROM image): it must stream, never die.
    r = Rig(power_on_variant=Variant(100, 25))
    r.sim.config = dataclasses.replace(r.sim.config, raw=with_indices(r.sim.config))
    r.advance(0.0)
    r.events()
    r.ask(codec.select_mode(Mode.CONTINUOUS_ALL))
    r.sim.line_settings_changed(None)
    for _ in range(2000):
        r.advance(0.001)
    scans = [e for e in r.events() if getattr(e, "command", None) == Response.VALUES]
    assert scans
    for t in scans:
        assert isinstance(t, Telegram)
        assert len(t.to_bytes()) == 812
        values = codec.parse_values_reply(t)
        assert len(values.values) == 401
        assert values.scan_index is None
    assert r.sim.counters.indices_dropped == r.sim.counters.scans_sent


def test_the_other_behaviour_finishes_the_scan_then_answers() -> None:
    # Issue 17.11: a host library that reads a cut B0 as the start of a scan swallows the
    # answer. `interrupt_on_request=False` lets such hosts be tested: the B0 completes first.
    r = Rig(interrupt_on_request=False)
    r.advance(0.0)
    r.events()
    r.ask(codec.select_mode(Mode.CONTINUOUS_ALL))  # at 9600 a B0 takes 763 ms
    r.advance(codec.VARIANT_180_HALF.scan_period_s + 0.3)
    assert r.events() == []
    r.sim.feed(codec.select_mode(Mode.ON_REQUEST).to_bytes())
    assert r.link.take() == b""  # nothing yet: the B0 is still on the line
    r.advance(0.5)
    events = r.events()
    assert [getattr(e, "command", e) for e in events] == [
        Response.VALUES, Signal.ACK, Response.MODE,
    ]  # fmt: skip
    assert r.sim.counters.scans_truncated == 0
    assert r.sim.counters.scans_sent == 1
    assert r.sim.mode == Mode.ON_REQUEST


# Modes 26h, 27h and 2Ah (issue 17.12). protocols.md lists the modes but not their telegrams;
# the layouts below are written out by hand from a public host library's parser (STB
# SickLMS2xx.cc _parseSickScanProfileB6/B7/B0, _switchSickOperatingMode), so the codec is
# checked against bytes it did not make. Only the CRC comes from our crc16, which is pinned by
# the manual's vectors in tests/vectors/lms200.toml.


def framed(body: bytes, address: int = 0x80) -> bytes:
    head = bytes((0x02, address)) + struct.pack("<H", len(body)) + body
    return head + struct.pack("<H", codec.crc16(head))


def test_mode_requests_byte_for_byte() -> None:
    assert codec.select_mean_mode(4).to_bytes() == framed(bytes.fromhex("20 26 04"), 0x00)
    # 180/0.5: the values over 0..10.5 deg are 1..22 (STB's own example).
    assert codec.select_subrange_mode(1, 22).to_bytes() == framed(
        bytes.fromhex("20 27 01 00 16 00"), 0x00
    )
    with pytest.raises(ValueError, match="scans"):
        codec.select_mean_mode(1)
    with pytest.raises(ValueError, match="subrange"):
        codec.select_subrange_mode(5, 4)


def test_b6_and_b7_decode_from_hand_written_bytes() -> None:
    # B6: scans averaged (1 byte), the count word (3 values, mm: 0x4003), the values, status.
    b6 = framed(bytes.fromhex("B6 04 03 40 D0 07 E8 03 FF 1F 10"))
    (t,) = Framer(from_device=True).feed(b6)
    assert isinstance(t, Telegram)
    mean = codec.parse_mean_reply(t)
    assert mean.scans == 4
    assert mean.values.values == (2000, 1000, 0x1FFF)
    assert mean.values.units == Units.MM
    assert codec.reply(Response.MEAN_VALUES, mean.to_data()).to_bytes() == b6
    # B7: first and last index (LE16), the count word (2 values, cm: 0x0002), the values.
    b7 = framed(bytes.fromhex("B7 0A 00 0B 00 02 00 C8 00 C9 00 10"))
    (t,) = Framer(from_device=True).feed(b7)
    assert isinstance(t, Telegram)
    sub = codec.parse_subrange_reply(t)
    assert (sub.first, sub.last, sub.values.values) == (10, 11, (200, 201))
    assert sub.values.units == Units.CM
    assert codec.reply(Response.SUBRANGE_VALUES, sub.to_data()).to_bytes() == b7
    bad = codec.reply(Response.SUBRANGE_VALUES, bytes.fromhex("0A 00 0C 00 02 00 C8 00 C9 00"))
    with pytest.raises(FrameError, match="10..12"):
        codec.parse_subrange_reply(bad)


def stream(rig: Rig, seconds: float) -> list[Telegram]:
    out: list[Telegram] = []
    for _ in range(round(seconds * 1000)):
        rig.advance(0.001)
        out += [e for e in rig.events() if isinstance(e, Telegram)]
    return out


def fast(rig: Rig) -> None:
    rig.ask(codec.set_baud(500000))
    rig.link.baud = 500000


def test_mode_26_sends_the_mean_of_n_scans(rig: Rig) -> None:
    fast(rig)
    assert rig.ask(codec.select_mean_mode(4)).data == b"\x00"
    telegrams = stream(rig, 1.0)
    assert {t.command for t in telegrams} == {Response.MEAN_VALUES}
    # One every 4 scans of 26.67 ms: 9 in a second (the 10th is due at 1.067 s).
    assert len(telegrams) == 9
    for t in telegrams:
        mean = codec.parse_mean_reply(t)
        assert mean.scans == 4
        assert len(mean.values.values) == 361
        assert set(mean.values.values) == {2000}  # noise-free: the mean is the range


def test_mode_27_sends_the_subrange_every_scan(rig: Rig) -> None:
    fast(rig)
    assert rig.ask(codec.select_subrange_mode(1, 22)).data == b"\x00"
    telegrams = stream(rig, 0.5)
    assert len(telegrams) == 18  # every 26.67 ms
    for t in telegrams:
        sub = codec.parse_subrange_reply(t)
        assert (sub.first, sub.last) == (1, 22)
        assert len(sub.values.values) == 22


def test_mode_2a_sends_each_revolution_as_a_partial_scan(rig: Rig) -> None:
    fast(rig)
    assert rig.ask(codec.select_mode(Mode.PARTIAL_SCANS)).data == b"\x00"
    telegrams = stream(rig, 0.2)
    # One per 13.33 ms mirror revolution, each on the line for 7.3 ms (361 bytes at 500k).
    assert len(telegrams) == 14
    parts = [codec.parse_values_reply(t) for t in telegrams]
    assert all(p.partial for p in parts)
    # 0.5 deg: x.00 deg (181 values, index 00) and x.50 deg (180 values, index 10) in turn.
    assert [(len(p.values), p.partial_index) for p in parts[:4]] == [
        (181, 0), (180, 2), (181, 0), (180, 2),
    ]  # fmt: skip


def test_mode_parameters_out_of_range_get_92(rig: Rig) -> None:
    for data in ("26 01", "26", "27 00 00 05 00", "27 05 00 04 00", "27 01 00 6A 01"):
        events = rig.send(codec.request(Command.SELECT_MODE, bytes.fromhex(data)))
        assert [getattr(e, "command", e) for e in events] == [
            Signal.ACK, Response.NOT_ACKNOWLEDGED,
        ], data  # fmt: skip
    assert rig.sim.mode == Mode.ON_REQUEST
