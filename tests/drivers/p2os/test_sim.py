"""The simulated Pioneer, sans-IO: bytes in, bytes out, on a virtual clock."""

from __future__ import annotations

import itertools
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.p2os import codec
from drivers.p2os.codec import Identity, RawSip, encode_command, encode_packet
from drivers.p2os.commands import COMMAND_TABLE, ArgType, Command
from drivers.p2os.framer import Framer
from drivers.p2os.sim import FreeBody, PioneerSim, PioneerSimSettings, SimPose, SimState
from tests.drivers.clocks import ManualClock


class Wire:
    """The simulator's link: records what it writes; decodes it into packet bodies."""

    def __init__(self) -> None:
        self.raw = bytearray()
        self._framer = Framer()
        self.bodies: list[bytes] = []
        self.baud: int | None = None

    def write(self, data: bytes) -> None:
        self.raw += data
        self.bodies += self._framer.feed(data)

    def line_baud(self) -> int | None:
        return self.baud

    @property
    def connected(self) -> bool:
        return True

    def take(self) -> list[bytes]:
        out, self.bodies = self.bodies, []
        self.raw.clear()
        return out

    def sips(self) -> list[RawSip]:
        return [codec.decode_sip(b) for b in self.take() if b[0] in codec.STANDARD_SIP_TYPES]


DEFAULT = PioneerSimSettings()


def state(sim: PioneerSim) -> SimState:
    return sim.state  # through a function: mypy must not narrow it across feeds


def make(
    settings: PioneerSimSettings = DEFAULT, body: FreeBody | None = None
) -> tuple[PioneerSim, Wire, ManualClock]:
    clock = ManualClock(100.0)
    sim = PioneerSim(body or FreeBody(), settings, clock=clock)
    wire = Wire()
    sim.attach(wire)
    return sim, wire, clock


def run_for(sim: PioneerSim, clock: ManualClock, seconds: float, step: float = 0.1) -> None:
    end = clock.t + seconds
    while clock.t < end - 1e-9:
        clock.t += step
        sim.tick(clock.t)


def open_robot(sim: PioneerSim, wire: Wire, clock: ManualClock) -> None:
    for cmd in (Command.SYNC0, Command.SYNC1, Command.SYNC2, Command.OPEN):
        sim.feed(encode_command(cmd))
    wire.take()
    assert state(sim) is SimState.OPEN


def test_sync_replies_are_byte_exact() -> None:
    sim, wire, _ = make(PioneerSimSettings(identity=Identity("Robot", "Pioneer", "p2de")))
    sim.feed(encode_command(Command.SYNC0))
    assert bytes(wire.raw) == bytes.fromhex("FA FB 03 00 00 00")
    wire.take()
    sim.feed(encode_command(Command.SYNC1))
    assert bytes(wire.raw) == bytes.fromhex("FA FB 03 01 00 01")
    wire.take()
    sim.feed(encode_command(Command.SYNC2))
    assert bytes(wire.raw) == bytes.fromhex(
        "FA FB 16 02 52 6F 62 6F 74 00 50 69 6F 6E 65 65 72 00 70 32 64 65 00 B6 92"
    )
    assert state(sim) is SimState.SYNCED


def test_out_of_order_sync_is_ignored_and_no_sips_before_open() -> None:
    sim, wire, clock = make()
    sim.feed(encode_command(Command.SYNC1))
    sim.feed(encode_command(Command.SYNC2))
    run_for(sim, clock, 0.5)
    assert wire.take() == []
    assert state(sim) is SimState.WAIT


def test_open_streams_sips_with_motors_disabled_until_enable() -> None:
    sim, wire, clock = make()
    open_robot(sim, wire, clock)
    sim.feed(encode_command(Command.VEL, 300))
    run_for(sim, clock, 1.0)
    sips = wire.sips()
    assert len(sips) == 10  # one every 100 ms
    assert all(not s.motors_enabled and not s.moving for s in sips)
    assert sim.pose() == SimPose(0.0, 0.0, 0.0)
    sim.feed(encode_command(Command.ENABLE, 1))
    run_for(sim, clock, 1.0)
    sips = wire.sips()
    assert sips[-1].motors_enabled
    assert sips[-1].moving
    assert sips[-1].lvel == sips[-1].rvel == 300
    assert sim.pose().x_m > 0.1


def test_open_and_close_accept_argument_forms_and_sync_is_ignored_while_open() -> None:
    sim, wire, clock = make()
    for cmd in (Command.SYNC0, Command.SYNC1, Command.SYNC2):
        sim.feed(encode_command(cmd))
    sim.feed(encode_packet(b"\x01\x3b\x01\x00"))  # ARIA's OPEN 1
    assert state(sim) is SimState.OPEN
    wire.take()
    sim.feed(encode_command(Command.SYNC0))  # PULSE while open: no echo
    sim.feed(encode_command(Command.SYNC1))  # OPEN again: ignored
    run_for(sim, clock, 0.3)
    bodies = wire.take()
    assert bodies
    assert all(b[0] in codec.STANDARD_SIP_TYPES for b in bodies)
    sim.feed(encode_packet(b"\x02\x3b\x01\x00"))  # ARIA's CLOSE 1
    assert state(sim) is SimState.WAIT
    run_for(sim, clock, 0.5)
    assert wire.take() == []


def test_watchdog_stops_keeps_setpoints_and_resumes_on_next_packet() -> None:
    sim, wire, clock = make(PioneerSimSettings(watchdog_s=2.0))
    open_robot(sim, wire, clock)
    sim.feed(encode_command(Command.ENABLE, 1))
    sim.feed(encode_command(Command.VEL, 200))
    run_for(sim, clock, 1.5)
    assert wire.sips()[-1].moving
    run_for(sim, clock, 2.0)  # silence: 3.5 s since the last packet
    assert sim.watchdog_tripped
    assert sim.velocity == (0.0, 0.0)
    assert sim.setpoints == (200.0, 0.0)
    assert not wire.sips()[-1].moving
    still = sim.pose()
    run_for(sim, clock, 0.5)
    assert sim.pose() == still
    sim.feed(encode_command(Command.PULSE))
    run_for(sim, clock, 1.0)
    assert sim.counters.packets > 0
    revived: bool = not sim.watchdog_tripped
    assert revived
    assert sim.velocity[0] == pytest.approx(0.2)
    assert sim.counters.watchdog_trips == 1


def test_bad_checksums_are_dropped_silently() -> None:
    sim, wire, clock = make()
    open_robot(sim, wire, clock)
    bad = bytearray(encode_command(Command.ENABLE, 1))
    bad[-1] ^= 0xFF
    sim.feed(bytes(bad))
    run_for(sim, clock, 0.3)
    assert not sim.motors_enabled
    assert sim.framer_counters["bad_checksums"] == 1
    assert all(b[0] in codec.STANDARD_SIP_TYPES for b in wire.take())


def test_unknown_commands_are_ignored() -> None:
    sim, wire, clock = make()
    open_robot(sim, wire, clock)
    sim.feed(encode_packet(b"\x63\x3b\x01\x00"))
    sim.feed(encode_command(Command.GRIPPER, 1))
    assert sim.counters.unknown_commands == 1
    assert state(sim) is SimState.OPEN


def test_digout_mask_and_value_echoed_in_sip() -> None:
    sim, wire, clock = make()
    open_robot(sim, wire, clock)
    sim.feed(encode_command(Command.DIGOUT, 0x1909))  # P2PB-MAN's example: mask 19, value 09
    run_for(sim, clock, 0.1)
    assert wire.sips()[-1].digout == 0x09
    sim.feed(encode_command(Command.DIGOUT, 0x0100))  # clear bit 0 only
    run_for(sim, clock, 0.1)
    assert wire.sips()[-1].digout == 0x08


def test_rotation_vel2_and_stop() -> None:
    sim, wire, clock = make(PioneerSimSettings(rot_accel_deg_s2=1000, rot_decel_deg_s2=1000))
    open_robot(sim, wire, clock)
    sim.feed(encode_command(Command.ENABLE, 1))
    sim.feed(encode_command(Command.RVEL, -45))
    run_for(sim, clock, 2.05, step=0.01)
    assert sim.pose().theta_rad == pytest.approx(-math.pi / 2, abs=0.05)
    sim.feed(encode_command(Command.STOP))
    run_for(sim, clock, 0.5)
    assert sim.velocity == (0.0, 0.0)
    # VEL2 left -10, right +10 units of 20 mm/s, as ARIA sends it (ARGNINT, 16-bit pattern).
    sim.feed(encode_packet(b"\x20\x1b\xf6\x09"))
    assert sim.setpoints[0] == 0.0
    assert sim.setpoints[1] == pytest.approx(math.degrees(400 * 0.0056 / 2))


def test_head_and_move() -> None:
    sim, wire, clock = make(PioneerSimSettings(trans_accel_mm_s2=1000, trans_decel_mm_s2=1000))
    open_robot(sim, wire, clock)
    sim.feed(encode_command(Command.ENABLE, 1))
    sim.feed(encode_command(Command.HEAD, 90))
    run_for(sim, clock, 3.0, step=0.01)
    assert sim.pose().theta_rad == pytest.approx(math.pi / 2, abs=0.02)
    sim.feed(encode_command(Command.MOVE, 300))
    run_for(sim, clock, 3.0, step=0.01)
    p = sim.pose()
    assert p.y_m == pytest.approx(0.3, abs=0.01)
    assert sim.velocity[0] == 0.0


def test_blocked_move_stalls_the_wheels() -> None:
    body = FreeBody(blocked=lambda p: p.x_m > 0.2)
    sim, wire, clock = make(PioneerSimSettings(watchdog_s=10.0), body=body)
    open_robot(sim, wire, clock)
    sim.feed(encode_command(Command.ENABLE, 1))
    sim.feed(encode_command(Command.VEL, 400))
    run_for(sim, clock, 3.0)
    sip = wire.sips()[-1]
    assert sip.left_stalled
    assert sip.right_stalled
    assert sim.pose().x_m <= 0.2
    assert sim.counters.stalls >= 1


def test_counters_wrap_at_4096_when_asked() -> None:
    sim, wire, clock = make(PioneerSimSettings(counter_modulus=4096, trans_accel_mm_s2=2000))
    open_robot(sim, wire, clock)
    sim.feed(encode_command(Command.ENABLE, 1))
    sim.feed(encode_command(Command.SETV, 2000))
    sim.feed(encode_command(Command.VEL, 2000))
    xs = []
    for _ in range(30):
        run_for(sim, clock, 0.1)
        sim.feed(encode_command(Command.PULSE))
        xs += [s.xpos for s in wire.sips()]
    assert max(xs) < 4096
    odo = codec.Odometer(sim.params)
    for x in xs:
        odo.update(RawSip(0x33, x, 0, 0, 0, 0, 120, 0, 0, 1, 0))
    assert odo.x_mm / 1000.0 == pytest.approx(sim.odo.x_m, abs=0.002)
    assert sim.odo.x_m > 3.44  # at least one wrap happened


def test_start_open_and_seto() -> None:
    sim, wire, clock = make(PioneerSimSettings(start_open=True))
    assert state(sim) is SimState.OPEN
    sim.feed(encode_command(Command.VEL, 300))
    run_for(sim, clock, 1.0)
    assert sim.odo.x_m > 0.1
    sim.feed(encode_command(Command.SETO))
    run_for(sim, clock, 0.1)
    assert wire.sips()[-1].xpos < 40


def test_config_encoder_sonar_packets() -> None:
    sim, wire, clock = make()
    open_robot(sim, wire, clock)
    sim.feed(encode_command(Command.CONFIG, 1))
    cfg = codec.decode_config(wire.take()[0])
    assert (cfg.robot_type, cfg.subtype, cfg.watchdog_ms) == ("Pioneer", "p2dx", 2000)
    sim.feed(encode_command(Command.ENCODER, 1))
    assert codec.decode_encoder(wire.take()[0]) == codec.EncoderPac(0, 0)
    sim.feed(encode_command(Command.POLLING, bytes([1, 3])))
    run_for(sim, clock, 0.1)
    sip = wire.sips()[-1]
    assert [n for n, _ in sip.sonars] == [0, 2]
    assert sip.sonars[0][1] == round(5000 / 0.268)
    sim.feed(encode_command(Command.SONAR, 0))
    run_for(sim, clock, 0.1)
    assert wire.sips()[-1].sonars == ()


def test_wrong_line_speed_drops_every_byte() -> None:
    sim, wire, _ = make(PioneerSimSettings(line_baud=9600))
    wire.baud = 38400
    sim.feed(encode_command(Command.SYNC0))
    assert wire.take() == []
    assert sim.counters.bytes_dropped_wrong_baud == 6
    wire.baud = 9600
    sim.feed(encode_command(Command.SYNC0))
    assert wire.take() == [b"\x00"]


_INT_COMMANDS = [d.number for d in COMMAND_TABLE if d.arg in (ArgType.INT, ArgType.TWO_BYTES)]


@given(
    st.lists(
        st.one_of(
            st.binary(max_size=40),
            st.tuples(st.sampled_from(_INT_COMMANDS), st.integers(-32767, 32767)).map(
                lambda c: encode_packet(bytes([c[0]]) + codec.int_arg(c[1]))
            ),
            st.sampled_from([d.number for d in COMMAND_TABLE]).map(
                lambda n: encode_packet(bytes([n]))
            ),
        ),
        max_size=40,
    )
)
@settings(max_examples=60, deadline=None)
def test_any_input_keeps_the_simulator_sane(chunks: list[bytes]) -> None:
    sim, wire, clock = make(PioneerSimSettings(start_open=True))
    for chunk in chunks:
        sim.feed(chunk)
        clock.t += 0.05
        sim.tick(clock.t)
    for body in wire.take():
        assert body[0] in (*codec.STANDARD_SIP_TYPES, codec.CONFIG_PAC, codec.ENCODER_PAC, 0, 1, 2)
        if body[0] in codec.STANDARD_SIP_TYPES:
            codec.decode_sip(body)
    v, w = sim.velocity
    assert abs(v) * 1000.0 <= sim.params.max_vel_mm_s
    assert abs(w) <= math.radians(sim.params.max_rvel_deg_s) + 1e-9


def test_thpos_is_signed_as_the_vendors_simulator_sends_it() -> None:
    # Issue 17.13: -2048..2047 (a -180..180 deg heading), so a client that accumulates THPOS
    # differences sees a jump only at +-180 deg, never at 0 deg.
    sim, wire, clock = make(body=FreeBody(SimPose(0.0, 0.0, 0.0)))
    open_robot(sim, wire, clock)
    sim.feed(encode_command(Command.ENABLE, 1))
    sim.feed(encode_command(Command.RVEL, -60))  # clockwise through 0 deg, towards -180 deg
    wire.take()
    headings: list[int] = []
    for _ in range(30):  # 3 s at 60 deg/s (less the ramp): to about -170 deg
        run_for(sim, clock, 0.1)
        sim.feed(encode_command(Command.RVEL, -60))  # keep the watchdog fed
        headings += [s.thpos for s in wire.sips()]
    assert min(headings) < -1024  # well past -90 deg ...
    assert max(headings) <= 0  # ... and never 4095-ish
    steps = [b - a for a, b in itertools.pairwise(headings)]
    assert all(-120 <= d <= 0 for d in steps), steps  # no jump on the way through -90 deg
    # At -90 deg exactly the SIP says -1024 (a 0..4095 encoding would say 3072).
    sim.odo = SimPose(0.0, 0.0, -math.pi / 2)
    assert sim.sip().thpos == -1024
    sim.odo = SimPose(0.0, 0.0, math.radians(179.9))
    assert sim.sip().thpos == 2047
    sim.odo = SimPose(0.0, 0.0, math.radians(-179.9))
    assert sim.sip().thpos == -2047
    sim.odo = SimPose(0.0, 0.0, math.pi)  # the jump lies at +-180 deg
    assert sim.sip().thpos == -2048


@pytest.mark.parametrize("thpos", [-1024, 3072])
def test_our_driver_reads_either_heading_encoding(thpos: int) -> None:
    # Signed (the vendor's simulator, ours) or 0..4095 (some firmware): both mean -90 deg.
    sip = RawSip(
        status=0x32, xpos=0, ypos=0, thpos=thpos, lvel=0, rvel=0, battery=125, stall_bump=0,
        control=thpos, flags=1, compass=0, sonars=(), anport=0, grip_state=0, analog=0,
        digin=0, digout=0,
    )  # fmt: skip
    params = PioneerSim(FreeBody()).params
    assert codec.sip_heading_rad(sip, params) == pytest.approx(-math.pi / 2, abs=1e-3)
    # And through the wire: the codec carries either value as it came.
    assert codec.decode_sip(codec.encode_sip(sip)).thpos == thpos
