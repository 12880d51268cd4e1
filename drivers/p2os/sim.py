"""A simulated Pioneer 2: the P2OS server's side of the codec, byte for byte.

It implements the checklist of docs/reference/protocols.md section 8:

* the connection states WAIT -> SYNC0 -> SYNC1 -> SYNC2 -> OPEN (2.1); SYNC0/SYNC1 bytes are
  PULSE/OPEN while open and are ignored (the robot keeps streaming SIPs, 2.6), CLOSE goes back
  to WAIT with the motors off; optionally it starts up already OPEN (a client that died);
* OPEN and CLOSE bare or with an int argument; a bare type byte with no value (1.3);
* one standard SIP every cycle (100 ms), 0x32 stopped / 0x33 moving, laid out as 4.2 and ending
  at DIGOUT; XPOS/YPOS wrap at 32768 (or 4096); FLAGS bit 0 = motors enabled;
* the watchdog (2 s): with no packet for that long the wheels stop but the setpoints stay, and
  the next packet revives the robot towards its last setpoints (2.3);
* motors disabled after OPEN until ENABLE 1 (2.1, 2.4);
* VEL, RVEL, ROTATE, VEL2 (ARGNINT negated in 16 bits, then split), SETV, SETRV, SETA, SETRA,
  HEAD, DHEAD, DCHEAD, MOVE, STOP, E_STOP, ENABLE, SETO, DIGOUT (mask/value, echoed in the SIP),
  SONAR and POLLING (sonar readings in the SIP), ADSEL, CONFIG (a CONFIGpac) and ENCODER
  (ENCODERpacs); other commands are accepted and have no effect; unknown ones are ignored;
* bad checksums are dropped silently (the framer counts them), as the real server does;
* unicycle kinematics with the speed and acceleration limits; the robot's true pose lives
  outside (`SimBody`, injected): each step asks the body to move, and a refused move (a wall,
  another robot) stalls the wheels (stall bits set, odometry does not advance); a body with
  dynamics of its own (`DrivenBody`, a physics world) is driven instead: its wheels get the
  velocity, the odometry integrates the wheels, DIGOUT changes reach it (the kicker, the
  flippers) and the SIP's DIGIN is its inputs (the ball sensor); DIGIN idles at 0xFF;
* an optional line speed: when the pty host reports the client's rate and it differs from the
  robot's (`settings.line_baud`), every byte is dropped, as a UART at the wrong rate reads
  garbage (7.1.4).

Byte-level faults (bit flips, loss, garbage, byte-at-a-time) are applied by
csfd.sim.device_hosts.FaultySim around this simulator, and unplugging by the host.

Time: `clock` (injected, drivers.clock; the daemon's clock, real or virtual) stamps received
packets for the watchdog; `tick(now)` integrates the motion up to `now` and sends the SIP when
one is due; `run()` calls tick every cycle, sleeping on the same clock.
"""

from __future__ import annotations

import enum
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

from drivers.clock import SYSTEM_CLOCK, Clock
from drivers.p2os import codec
from drivers.p2os.codec import ClientCommand, ConfigPac, EncoderPac, Identity, RawSip
from drivers.p2os.commands import Command
from drivers.p2os.config import PioneerSimConfig
from drivers.p2os.framer import Framer
from drivers.p2os.models import RobotParams, params_for
from drivers.simlink import SimLink

_LOGGER = logging.getLogger(__name__)

# Physics sub-step: the SIP cycle is 100 ms; integrating in 10 ms steps keeps the unicycle
# arcs and the collision checks fine enough for a 0.25 m robot at 2 m/s (2 cm per step).
PHYSICS_STEP_S = 0.01
# The robot's receiver gives up a packet whose bytes stop coming for this long (checked every
# tick), so that a false header in line noise cannot hold the real packet behind it.
RX_SILENCE_S = 0.05
# Sonar readings per SIP (P2OS reports only the new ones; 16 sonars at ~25 Hz = 4 per SIP).
SONARS_PER_SIP = 4
# The digital inputs with nothing connected: P2OS's inputs idle high.
IDLE_DIGIN = 0xFF
# Heading mode reaches its target within this much (rad); then it holds it.
HEADING_DONE_RAD = math.radians(0.5)


@dataclass(frozen=True, slots=True)
class SimPose:
    """A pose in the simulated world: metres and radians (counter-clockwise)."""

    x_m: float
    y_m: float
    theta_rad: float


class SimBody(Protocol):
    """Where the simulated robot really is (the ground truth lives outside the simulator)."""

    def pose(self) -> SimPose: ...

    def move_to(self, pose: SimPose) -> bool:
        """Put the robot there; False (and stay) if it would collide."""
        ...


@runtime_checkable
class DrivenBody(SimBody, Protocol):
    """A body with dynamics of its own (a physics world): the simulator commands its wheels
    instead of moving it, and its odometry integrates the wheels, so a body pushed, or held
    against a wall while the wheels spin, is odometry error, as on a real robot."""

    def drive(self, v_m_s: float, omega_rad_s: float) -> bool:
        """The wheels' velocity from now on; True while the body does not follow (stalled)."""
        ...

    def outputs(self, digout: int) -> None:
        """The digital outputs (DIGOUT) changed to `digout` (the kicker and the flippers hang
        on bits of it)."""
        ...

    def inputs(self) -> int:
        """The digital inputs (the SIP's DIGIN) now: a ball sensor reads the world."""
        ...


class FreeBody:
    """A body in empty space (for tests and the stand-alone simulator without a world),
    optionally with a predicate saying which poses are blocked."""

    def __init__(
        self,
        start: SimPose = SimPose(0.0, 0.0, 0.0),
        blocked: Callable[[SimPose], bool] | None = None,
    ) -> None:
        self._pose = start
        self._blocked = blocked

    def pose(self) -> SimPose:
        return self._pose

    def move_to(self, pose: SimPose) -> bool:
        if self._blocked is not None and self._blocked(pose):
            return False
        self._pose = pose
        return True


class SimState(enum.Enum):
    WAIT = "wait"
    SYNC0 = "sync0"  # SYNC0 answered, waiting for SYNC1
    SYNC1 = "sync1"  # SYNC1 answered, waiting for SYNC2
    SYNCED = "synced"  # SYNC2 answered, waiting for OPEN
    OPEN = "open"


@dataclass(frozen=True, slots=True)
class PioneerSimSettings:
    """The simulated robot's FLASH and hardware (defaults: a stock P2-DX)."""

    identity: Identity = Identity("csfd-sim", "Pioneer", "p2dx")
    sip_cycle_s: float = 0.1  # SipCycleTime (4.5)
    watchdog_s: float = 2.0  # Watchdog (2.3)
    counter_modulus: int = 32768  # XPOS/YPOS wrap (4.3): 32768 as documented, or 4096
    start_open: bool = False  # a client died and left the robot OPEN (2.6)
    battery_v: float = 12.5
    # The robot's line speed; None: any rate the client sets is fine (2.7: baud is
    # meaningless on a pty unless a test asks for a mismatch).
    line_baud: int | None = None
    # FLASH defaults the client may change with SETV/SETA/SETRV/SETRA.
    trans_vel_max_mm_s: int = 400
    trans_accel_mm_s2: int = 300
    trans_decel_mm_s2: int = 300
    rot_vel_max_deg_s: int = 100
    rot_accel_deg_s2: int = 100
    rot_decel_deg_s2: int = 100
    # Sonar range when no sonar model is given (nothing within reach).
    sonar_free_range_m: float = 5.0
    # The robot's motor switch: off, ENABLE 1 has no effect (the motors stay disabled).
    motor_switch_on: bool = True


def settings_from_config(
    cfg: PioneerSimConfig, identity: Identity, *, line_baud: int | None = None
) -> PioneerSimSettings:
    """Simulator settings from the [pioneer.sim] section."""
    return PioneerSimSettings(
        identity=identity,
        sip_cycle_s=cfg.sip_cycle_s,
        watchdog_s=cfg.watchdog_s,
        counter_modulus=cfg.counter_modulus,
        start_open=cfg.start_open,
        battery_v=cfg.battery_v,
        line_baud=line_baud,
    )


class _Mode(enum.Enum):
    VELOCITY = "velocity"  # VEL / RVEL setpoints
    HEADING = "heading"  # HEAD / DHEAD / DCHEAD
    MOVE = "move"  # MOVE distance


@dataclass(slots=True)
class _Motion:
    v_set_mm_s: float = 0.0
    rv_set_deg_s: float = 0.0
    trans_mode: _Mode = _Mode.VELOCITY
    rot_mode: _Mode = _Mode.VELOCITY
    heading_target_rad: float = 0.0
    move_left_mm: float = 0.0
    v_mm_s: float = 0.0  # actual
    w_rad_s: float = 0.0  # actual


@dataclass(slots=True)
class SimCounters:
    packets: int = 0
    sips_sent: int = 0
    unknown_commands: int = 0
    ignored_in_state: int = 0
    bytes_dropped_wrong_baud: int = 0
    watchdog_trips: int = 0
    stalls: int = 0
    commands: dict[str, int] = field(default_factory=dict)


class PioneerSim:
    """The P2OS server side (see the module doc). A `DeviceSim` (drivers.simlink)."""

    def __init__(
        self,
        body: SimBody,
        settings: PioneerSimSettings = PioneerSimSettings(),
        clock: Clock = SYSTEM_CLOCK,
        sonar_range_m: Callable[[SimPose, int], float] | None = None,
    ) -> None:
        self.settings = settings
        self.params: RobotParams = params_for(settings.identity.subclass)
        self._body = body
        self._driven = body if isinstance(body, DrivenBody) else None
        self._clock = clock
        self._sonar_range = sonar_range_m
        self._link: SimLink | None = None
        self._framer = Framer()
        self.counters = SimCounters()
        self.state = SimState.WAIT
        self.motors_enabled = False
        self.watchdog_tripped = False
        self.stalled = False
        self.digout = 0
        self.anport = 5
        self.sonar_on = True
        self.polling: list[int] = list(range(self.params.sonar_num))
        self._sonar_next = 0
        self.encoder_stream = False
        self._encoders = [0.0, 0.0]
        self.odo = SimPose(0.0, 0.0, 0.0)  # odometry frame, metres
        self.m = _Motion()
        s = settings
        self.max_vel_mm_s = float(min(s.trans_vel_max_mm_s, self.params.max_vel_mm_s))
        self.accel_mm_s2, self.decel_mm_s2 = float(s.trans_accel_mm_s2), float(s.trans_decel_mm_s2)
        self.max_rvel_deg_s = float(min(s.rot_vel_max_deg_s, self.params.max_rvel_deg_s))
        self.rot_accel_deg_s2 = float(s.rot_accel_deg_s2)
        self.rot_decel_deg_s2 = float(s.rot_decel_deg_s2)
        t = clock.now_s()
        self._last_byte_s = t
        self._last_rx_s = t
        self._last_tick_s = t
        self._next_sip_s = t
        if settings.start_open:
            self._open()
            self.motors_enabled = True

    @property
    def body(self) -> SimBody:
        """The body this simulator moves (or drives)."""
        return self._body

    # -- DeviceSim --------------------------------------------------------------------------

    def attach(self, link: SimLink) -> None:
        self._link = link

    def line_settings_changed(self, baud: int | None) -> None:
        _LOGGER.debug("sim pioneer: client line speed now %s baud", baud)

    def _line_ok(self) -> bool:
        want = self.settings.line_baud
        if want is None or self._link is None:
            return True
        baud = self._link.line_baud()  # the rate of the chunk being fed
        return baud is None or baud == want

    def feed(self, data: bytes) -> None:
        if not self._line_ok():
            self.counters.bytes_dropped_wrong_baud += len(data)
            return
        self._last_byte_s = self._clock.now_s()
        for body in self._framer.feed(data):
            self._packet(body)

    # -- observation (tests, the CLI) --------------------------------------------------------

    @property
    def framer_counters(self) -> dict[str, int]:
        return self._framer.counters()

    @property
    def velocity(self) -> tuple[float, float]:
        """The actual (v m/s, omega rad/s)."""
        return self.m.v_mm_s / 1000.0, self.m.w_rad_s

    @property
    def setpoints(self) -> tuple[float, float]:
        """The commanded (v mm/s, rv deg/s)."""
        return self.m.v_set_mm_s, self.m.rv_set_deg_s

    def pose(self) -> SimPose:
        return self._body.pose()

    # -- time --------------------------------------------------------------------------------

    async def run(self) -> None:
        """Tick every SIP cycle on the clock until cancelled."""
        clock = self._clock
        next_s = clock.now_s()
        while True:
            self.tick(clock.now_s())
            next_s += self.settings.sip_cycle_s
            await clock.sleep_until(next_s)

    def tick(self, now_s: float) -> None:
        """Integrate the motion up to `now_s`; send the SIP (and ENCODERpac) when due."""
        if self._framer.pending and now_s - self._last_byte_s > RX_SILENCE_S:
            # A false header (line noise) held the bytes behind it: give it up, rescan.
            for body in self._framer.abandon_partial():
                self._packet(body)
        if (
            self.state is SimState.OPEN
            and not self.watchdog_tripped
            and now_s - self._last_rx_s > self.settings.watchdog_s
        ):
            self.watchdog_tripped = True
            self.counters.watchdog_trips += 1
            _LOGGER.info(
                "sim pioneer: watchdog: no packet for %.1f s, stopping", self.settings.watchdog_s
            )
        self._advance_to(now_s)
        if self.state is SimState.OPEN and now_s >= self._next_sip_s:
            self._next_sip_s = max(self._next_sip_s + self.settings.sip_cycle_s, now_s)
            self._send(codec.encode_sip(self.sip()))
            self.counters.sips_sent += 1
            if self.encoder_stream:
                self._send_encoders()

    def _advance_to(self, now_s: float) -> None:
        """Integrate the motion from the last step up to `now_s` under the current setpoints."""
        dt_total = now_s - self._last_tick_s
        if dt_total <= 0:
            return
        self._last_tick_s = now_s
        steps = max(1, math.ceil(dt_total / PHYSICS_STEP_S))
        for _ in range(steps):
            self._step(dt_total / steps)

    # -- packets -----------------------------------------------------------------------------

    def _send(self, body: bytes) -> None:
        if self._link is not None:
            self._link.write(codec.encode_packet(body))

    def _packet(self, body: bytes) -> None:
        self.counters.packets += 1
        now_s = self._clock.now_s()
        # The motion so far under the old setpoints first: a command takes effect when it
        # arrives, not from the last SIP cycle on (that made a leg driven for 0.6 s come out
        # 0.08 m longer or shorter depending on where the commands fell in the cycle).
        self._advance_to(now_s)
        self._last_rx_s = now_s
        if self.watchdog_tripped:
            # Any packet revives the robot, towards its last setpoints (2.3).
            self.watchdog_tripped = False
        cmd = codec.decode_command(body)
        if self.state is SimState.OPEN:
            self._open_command(cmd)
        else:
            self._sync_command(cmd)

    def _sync_command(self, cmd: ClientCommand) -> None:
        n, st = cmd.number, self.state
        if n == Command.SYNC0:
            self.state = SimState.SYNC0
            self._send(b"\x00")
        elif n == Command.SYNC1 and st is SimState.SYNC0:
            self.state = SimState.SYNC1
            self._send(b"\x01")
        elif n == Command.SYNC2 and st in (SimState.SYNC1, SimState.SYNCED):
            self.state = SimState.SYNCED
            self._send(codec.encode_identity(self.settings.identity))
        elif n == Command.OPEN and st is SimState.SYNCED:
            self._open()
        else:
            self.counters.ignored_in_state += 1

    def _open(self) -> None:
        self.state = SimState.OPEN
        self.motors_enabled = False  # after OPEN, whatever the earlier state (2.1)
        self.m = _Motion(heading_target_rad=self.odo.theta_rad)
        self.watchdog_tripped = False
        now = self._clock.now_s()
        self._last_rx_s = now
        self._next_sip_s = now
        _LOGGER.info("sim pioneer: open")

    def _close(self) -> None:
        self.state = SimState.WAIT
        self.motors_enabled = False
        self.m = _Motion()
        self.encoder_stream = False
        _LOGGER.info("sim pioneer: closed")

    def _open_command(self, cmd: ClientCommand) -> None:
        n, v, m = cmd.number, cmd.value, self.m
        name = Command(n).name if n in Command._value2member_map_ else None
        if name is None:
            self.counters.unknown_commands += 1
            return
        self.counters.commands[name] = self.counters.commands.get(name, 0) + 1
        if n == Command.PULSE or n == Command.OPEN:
            return
        if n == Command.CLOSE:
            self._close()
        elif n == Command.ENABLE:
            if v is not None:
                self.motors_enabled = v != 0 and self.settings.motor_switch_on
        elif n == Command.SETO:
            self.odo = SimPose(0.0, 0.0, 0.0)
            m.heading_target_rad = 0.0
        elif n == Command.STOP or n == Command.E_STOP:
            m.v_set_mm_s = m.rv_set_deg_s = 0.0
            m.trans_mode = m.rot_mode = _Mode.VELOCITY
            if n == Command.E_STOP:
                m.v_mm_s = m.w_rad_s = 0.0
        elif n == Command.CONFIG:
            self._send(codec.encode_config(self.config_pac()))
        elif n == Command.ENCODER:
            if v == 1:
                self._send_encoders()
            self.encoder_stream = v is not None and v > 1
        elif n == Command.SONAR:
            if v is not None:
                self.sonar_on = v != 0
        elif n == Command.POLLING:
            text = cmd.text or b""
            self.polling = [b - 1 for b in text if 1 <= b <= self.params.sonar_num]
            self._sonar_next = 0
        elif n == Command.ADSEL:
            if v is not None and 1 <= v <= 5:
                self.anport = v
        elif n == Command.DIGOUT:
            if cmd.raw16 is not None:
                mask, value = cmd.raw16 >> 8, cmd.raw16 & 0xFF
                self.digout = (self.digout & ~mask & 0xFF) | (value & mask)
                if self._driven is not None:
                    self._driven.outputs(self.digout)
        elif v is None:
            return  # a motion command without its value (a bare type byte): nothing to do
        elif n == Command.VEL:
            m.v_set_mm_s, m.trans_mode = float(v), _Mode.VELOCITY
        elif n in (Command.RVEL, Command.ROTATE):
            m.rv_set_deg_s, m.rot_mode = float(v), _Mode.VELOCITY
        elif n == Command.VEL2:
            raw = v & 0xFFFF
            right = _s8(raw & 0xFF) * self.params.vel2_divisor_mm_s
            left = _s8(raw >> 8) * self.params.vel2_divisor_mm_s
            m.v_set_mm_s, m.trans_mode = (left + right) / 2.0, _Mode.VELOCITY
            w = (right - left) * self.params.diff_conv / 2.0
            m.rv_set_deg_s, m.rot_mode = math.degrees(w), _Mode.VELOCITY
        elif n == Command.SETV:
            self.max_vel_mm_s = float(min(max(v, 0), self.params.max_vel_mm_s))
        elif n == Command.SETRV:
            self.max_rvel_deg_s = float(min(max(v, 0), self.params.max_rvel_deg_s))
        elif n == Command.SETA:
            if v > 0:
                self.accel_mm_s2 = float(v)
            elif v < 0:
                self.decel_mm_s2 = float(-v)
        elif n == Command.SETRA:
            if v > 0:
                self.rot_accel_deg_s2 = float(v)
            elif v < 0:
                self.rot_decel_deg_s2 = float(-v)
        elif n == Command.HEAD:
            m.heading_target_rad, m.rot_mode = _wrap(math.radians(v)), _Mode.HEADING
        elif n == Command.DHEAD:
            m.heading_target_rad = _wrap(self.odo.theta_rad + math.radians(v))
            m.rot_mode = _Mode.HEADING
        elif n == Command.DCHEAD:
            m.heading_target_rad = _wrap(m.heading_target_rad + math.radians(v))
            m.rot_mode = _Mode.HEADING
        elif n == Command.MOVE:
            m.move_left_mm, m.trans_mode = float(v), _Mode.MOVE

    # -- motion ------------------------------------------------------------------------------

    def _targets(self) -> tuple[float, float]:
        m = self.m
        if self.state is not SimState.OPEN or not self.motors_enabled or self.watchdog_tripped:
            return 0.0, 0.0
        if m.trans_mode is _Mode.MOVE:
            rem = m.move_left_mm
            v = math.copysign(
                min(self.max_vel_mm_s, math.sqrt(2 * self.decel_mm_s2 * abs(rem))), rem
            )
        else:
            v = max(-self.max_vel_mm_s, min(self.max_vel_mm_s, m.v_set_mm_s))
        wmax = math.radians(self.max_rvel_deg_s)
        if m.rot_mode is _Mode.HEADING:
            err = _wrap(m.heading_target_rad - self.odo.theta_rad)
            if abs(err) < HEADING_DONE_RAD:
                w = 0.0
            else:
                w = math.copysign(
                    min(wmax, math.sqrt(2 * math.radians(self.rot_decel_deg_s2) * abs(err))), err
                )
        else:
            w = max(-wmax, min(wmax, math.radians(m.rv_set_deg_s)))
        return v, w

    def _step(self, dt: float) -> None:
        m = self.m
        if not self.motors_enabled or self.state is not SimState.OPEN:
            m.v_mm_s = m.w_rad_s = 0.0
            self.stalled = False
            if self._driven is not None:
                self._driven.drive(0.0, 0.0)
            return
        v_t, w_t = self._targets()
        m.v_mm_s = _ramp(m.v_mm_s, v_t, self.accel_mm_s2 * dt, self.decel_mm_s2 * dt)
        m.w_rad_s = _ramp(
            m.w_rad_s,
            w_t,
            math.radians(self.rot_accel_deg_s2) * dt,
            math.radians(self.rot_decel_deg_s2) * dt,
        )
        if m.v_mm_s == 0.0 and m.w_rad_s == 0.0:
            self.stalled = False
            if self._driven is not None:
                self._driven.drive(0.0, 0.0)
            return
        dist_m = m.v_mm_s / 1000.0 * dt
        dth = m.w_rad_s * dt
        if self._driven is not None:
            if self._driven.drive(m.v_mm_s / 1000.0, m.w_rad_s):
                self._stall()
            else:
                self.stalled = False
            self._integrate(dist_m, dth)  # the wheels turned, whatever the body did
            return
        here = self._body.pose()
        mid = here.theta_rad + dth / 2.0
        there = SimPose(
            here.x_m + dist_m * math.cos(mid),
            here.y_m + dist_m * math.sin(mid),
            _wrap(here.theta_rad + dth),
        )
        if self._body.move_to(there):
            moved, turned = dist_m, dth
            self.stalled = False
        elif dth != 0.0 and self._body.move_to(SimPose(here.x_m, here.y_m, there.theta_rad)):
            # Blocked ahead but free to turn on the spot: the drive wheels stall.
            moved, turned = 0.0, dth
            m.v_mm_s = 0.0
            self._stall()
        else:
            moved, turned = 0.0, 0.0
            m.v_mm_s = m.w_rad_s = 0.0
            self._stall()
        self._integrate(moved, turned)

    def _integrate(self, moved: float, turned: float) -> None:
        """Odometry and encoders after the wheels moved `moved` m and turned `turned` rad."""
        m = self.m
        o = self.odo
        omid = o.theta_rad + turned / 2.0
        self.odo = SimPose(
            o.x_m + moved * math.cos(omid),
            o.y_m + moved * math.sin(omid),
            _wrap(o.theta_rad + turned),
        )
        half_track_m = self.params.track_mm / 2000.0
        self._encoders[0] += (moved - turned * half_track_m) * 1000.0 / self.params.dist_conv_mm
        self._encoders[1] += (moved + turned * half_track_m) * 1000.0 / self.params.dist_conv_mm
        if m.trans_mode is _Mode.MOVE:
            m.move_left_mm -= moved * 1000.0
            if abs(m.move_left_mm) < 1.0 or m.move_left_mm * (m.move_left_mm + moved * 1000.0) < 0:
                m.move_left_mm, m.v_set_mm_s, m.trans_mode = 0.0, 0.0, _Mode.VELOCITY

    def _stall(self) -> None:
        if not self.stalled:
            self.counters.stalls += 1
        self.stalled = True

    # -- outgoing packets ---------------------------------------------------------------------

    def sip(self) -> RawSip:
        """The standard SIP describing the robot now."""
        p, m, o = self.params, self.m, self.odo
        units = p.angle_units_per_rev
        mod = self.settings.counter_modulus
        half_track = p.track_mm / 2.0
        left = m.v_mm_s - m.w_rad_s * half_track
        right = m.v_mm_s + m.w_rad_s * half_track
        # Signed, -units/2 .. units/2 - 1 (a -180..180 deg heading), as the vendor's simulator
        # sends it: a client that accumulates THPOS differences then sees a jump only at
        # +-180 deg (protocols.md 4.2), never at 0 deg.
        th = _signed_angle(round(o.theta_rad / p.angle_conv_rad), units)
        control = th
        if m.rot_mode is _Mode.HEADING:
            control = _signed_angle(round(m.heading_target_rad / p.angle_conv_rad), units)
        moving = m.v_mm_s != 0.0 or m.w_rad_s != 0.0
        return RawSip(
            status=codec.SIP_MOVING if moving else codec.SIP_STOPPED,
            xpos=round(o.x_m * 1000.0 / p.dist_conv_mm) % mod & codec.POSITION_MASK,
            ypos=round(o.y_m * 1000.0 / p.dist_conv_mm) % mod & codec.POSITION_MASK,
            thpos=th,
            lvel=_clamp16(round(left / p.vel_conv_mm_s)),
            rvel=_clamp16(round(right / p.vel_conv_mm_s)),
            battery=max(0, min(255, round(self.settings.battery_v * 10))),
            stall_bump=0x0101 if self.stalled else 0,
            control=control,
            flags=0x01 if self.motors_enabled else 0,
            compass=0,
            sonars=self._sonar_readings(),
            anport=self.anport,
            grip_state=0,
            analog=0,
            digin=IDLE_DIGIN if self._driven is None else self._driven.inputs() & 0xFF,
            digout=self.digout,
        )

    def _sonar_readings(self) -> tuple[tuple[int, int], ...]:
        if not self.sonar_on or not self.polling:
            return ()
        out = []
        pose = self._body.pose()
        for _ in range(min(SONARS_PER_SIP, len(self.polling))):
            n = self.polling[self._sonar_next % len(self.polling)]
            self._sonar_next += 1
            r_m = (
                self._sonar_range(pose, n)
                if self._sonar_range is not None
                else self.settings.sonar_free_range_m
            )
            out.append((n, max(0, min(0xFFFF, round(r_m * 1000.0 / self.params.range_conv_mm)))))
        return tuple(out)

    def _send_encoders(self) -> None:
        left, right = (int(e) for e in self._encoders)
        self._send(codec.encode_encoder(EncoderPac(_clamp32(left), _clamp32(right))))

    def config_pac(self) -> ConfigPac:
        p, s = self.params, self.settings
        return ConfigPac(
            robot_type=s.identity.robot_class, subtype=s.identity.subclass,
            serial_number="SIM0001", reserved=0, rot_vel_top=p.max_rvel_deg_s,
            trans_vel_top=p.max_vel_mm_s, rot_accel_top=300, trans_accel_top=2000,
            pwm_max=1000, name=s.identity.name, sip_cycle_ms=round(s.sip_cycle_s * 1000),
            host_baud=0, aux1_baud=0, has_gripper=0, front_sonar=1, rear_sonar=0,
            low_battery=110, rev_count=16570, watchdog_ms=round(s.watchdog_s * 1000),
            normal_mpacs=0, stall_val=200, stall_count=1, joy_vel=400, joy_rot_vel=100,
            rot_vel_max=round(self.max_rvel_deg_s), trans_vel_max=round(self.max_vel_mm_s),
            rot_accel=round(self.rot_accel_deg_s2), rot_decel=round(self.rot_decel_deg_s2),
            rot_kp=100, rot_kv=50, rot_ki=0, trans_accel=round(self.accel_mm_s2),
            trans_decel=round(self.decel_mm_s2), trans_kp=40, trans_kv=10, trans_ki=0,
        )  # fmt: skip


def _signed_angle(units_value: int, units_per_rev: int) -> int:
    """An angle in robot units folded into -units_per_rev/2 .. units_per_rev/2 - 1."""
    half = units_per_rev // 2
    return (units_value + half) % units_per_rev - half


def _s8(b: int) -> int:
    return b - 256 if b >= 128 else b


def _clamp16(v: int) -> int:
    return max(-0x8000, min(0x7FFF, v))


def _clamp32(v: int) -> int:
    return max(-(2**31), min(2**31 - 1, v))


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _ramp(current: float, target: float, up: float, down: float) -> float:
    """Move `current` towards `target`, by at most `up` when speeding up, `down` when slowing."""
    if current == target:
        return current
    speeding_up = abs(target) > abs(current) and (current == 0 or (target > 0) == (current > 0))
    step = up if speeding_up else down
    if target > current:
        return min(target, current + step)
    return max(target, current - step)
