"""The Pioneer 2 client: P2OS over a byte stream, supervised, reconnecting.

    client = PioneerClient(config, clock=clock)
    async with asyncio.TaskGroup() as tg:
        tg.create_task(client.run(), name="pioneer")
        await client.wait_connected(5.0)
        client.set_velocity(0.3, 0.0)      # m/s, rad/s; clamped; raises when disconnected
        odo = client.latest                # newest Odometry (or None)
        async for odo in client.odometry(): ...
        client.kick()
        client.set_flippers(closed=True)   # the flipper bit; resent until a SIP echoes it
        await client.stop()
        status = client.status()
    # cancelling run() stops the robot, disables the motors and sends CLOSE.

`run()` never returns by itself: it opens the port, synchronises (SYNC0/1/2 with echo checks
and retries; a robot still OPEN from a dead client answers SYNC0 with SIPs: CLOSE, wait, sync
again), sends OPEN, the limits (SETV/SETRV/SETA/SETRA), zero velocity, kicker off, flippers open and
ENABLE 1,
then reads SIPs and keeps the link alive: every keepalive period the current setpoints go out
again (VEL, RVEL), which is both the watchdog keepalive and the resend P2OS's lack of
acknowledgements calls for (protocols.md 2.8). When the link fails (device unplugged, no SIP
for `sip_timeout_s`, sync impossible) it closes the port and tries again with capped
exponential backoff; meanwhile motion commands are refused (DeviceUnavailable), not queued.

Watchdog (2.3): P2OS stops after 2 s without a packet and, on the next packet, accelerates
back to its last setpoints. So when the client suspects a watchdog stop (its own transmissions
paused for longer than the watchdog, or SIPs say stopped while a motion is commanded, the
motors are on and nothing stalls), it drops the setpoints, so that what goes out next is STOP
(zero setpoints are always sent as STOP: one packet that zeroes both, so whichever packet
revives the robot cannot leave half of the old setpoint in place). Motion resumes only when the
caller commands it again. Setpoints also expire after `command_timeout_s` without renewal.

Time: every stamp and every wait is on the injected `clock` (drivers.clock; the daemon's own,
real or virtual), so the client runs unchanged in a fast simulated match.
"""

from __future__ import annotations

import asyncio
import contextlib
import enum
import logging
import math
from collections import deque
from collections.abc import AsyncIterator
from dataclasses import dataclass
from typing import Any

import serial

from drivers.clock import SYSTEM_CLOCK, Clock, sleep, timeout
from drivers.errors import DeviceTimeout, DeviceUnavailable, DriverError, FrameError
from drivers.p2os import codec
from drivers.p2os.codec import Identity, Odometer, RawSip
from drivers.p2os.commands import Command
from drivers.p2os.config import PioneerConfig
from drivers.p2os.framer import Framer
from drivers.p2os.models import RobotParams, params_for
from drivers.transport import ByteStream, arrival_ends, open_stream

_LOGGER = logging.getLogger(__name__)

# Each sync packet waits this long for its echo. ARIA uses 1000 ms; a SIP cycle is 100 ms and
# a 25-byte SYNC2 reply takes 26 ms at 9600 baud, so 0.5 s is ample and keeps retries quick.
SYNC_REPLY_TIMEOUT_S = 0.5
# Whole SYNC0..SYNC2 attempts before the connect fails (ARIA gives up after 10 silent tries).
SYNC_ATTEMPTS = 8
# Line speeds a robot may have been left at by another client (HOSTBAUD, 2.7), in the order
# Player probes them (7.1.4).
PROBE_BAUDRATES = (9600, 38400, 19200, 115200, 57600)
# After CLOSE to a robot left open: Player sleeps ~400 ms and flushes before SYNC0 again (2.6).
CLOSE_SETTLE_S = 0.4
# After OPEN the first SIP must arrive within a few cycles (100 ms each).
FIRST_SIP_TIMEOUT_S = 1.0
# ENABLE 1 must show up as FLAGS bit 0 within this long; ENABLE is resent every
# ENABLE_RETRY_S meanwhile (commands can be lost, 2.8). If the motors stay off (the robot's
# motor switch), we carry on connected and report it.
ENABLE_TIMEOUT_S = 1.0
ENABLE_RETRY_S = 0.3
# A robot sends a packet's bytes back to back (a 200-byte packet takes 0.21 s at 9600 baud,
# byte after byte); a USB adapter may hold them up to its 16 ms latency timer. Silence longer
# than this with a packet incomplete means its header was garbage.
PARTIAL_PACKET_TIMEOUT_S = 0.05
# Motors still off this long after ENABLE, SIP after SIP: they really stay off (the motor
# switch); warn once. Lost SIPs on a noisy line must not raise a false alarm.
MOTORS_OFF_WARN_S = 3.0
# At most one command every 3-5 ms, "or be prepared to recover from lost commands" (2.8).
COMMAND_SPACING_S = 0.005
# The robot's watchdog default (2.3): a gap in our transmissions longer than this may have
# stopped the robot, and it would resume its last setpoint on our next packet.
P2OS_WATCHDOG_S = 2.0
# SIPs reporting "stopped" for this long while a motion is commanded, the motors are on and
# no wheel stalls mean the robot's watchdog stopped it (the link towards the robot failed).
WATCHDOG_SUSPECT_S = 0.5
# ... counting only commands clearly above the servo's dead band (a crawl of a few mm/s may
# legitimately be reported as "stopped").
WATCHDOG_SUSPECT_MIN_V_MM_S = 50
WATCHDOG_SUSPECT_MIN_RV_DEG_S = 5
# Shutdown (stop, motors off, CLOSE) must not hang the daemon's exit.
SHUTDOWN_TIMEOUT_S = 1.0
# stop() waits this long for its STOP to go out: one keepalive cycle and the command spacing,
# with margin for a loaded event loop.
STOP_SENT_TIMEOUT_S = 0.5
# Odometry subscribers get at most this many unread values; older ones are dropped.
ODOMETRY_QUEUE_LEN = 16

LINK_ERRORS = (DriverError, OSError, serial.SerialException)


class LinkState(enum.Enum):
    DISCONNECTED = "disconnected"
    CONNECTING = "connecting"
    CONNECTED = "connected"
    CLOSED = "closed"


@dataclass(frozen=True, slots=True)
class Odometry:
    """One SIP in SI units, in the robot's odometry frame (its pose at power-up or SETO)."""

    stamp_s: float
    seq: int
    x_m: float
    y_m: float
    theta_rad: float
    v_m_s: float
    omega_rad_s: float
    left_m_s: float
    right_m_s: float
    battery_v: float
    left_stalled: bool
    right_stalled: bool
    front_bumpers: int
    rear_bumpers: int
    motors_enabled: bool
    moving: bool
    digout: int
    digin: int
    sonar_m: tuple[tuple[int, float], ...]

    @property
    def stalled(self) -> bool:
        return self.left_stalled or self.right_stalled

    def to_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self.__slots__}


def odometry_from_sip(
    sip: RawSip, params: RobotParams, odometer: Odometer, stamp_s: float, seq: int
) -> Odometry:
    x_mm, y_mm = odometer.update(sip)
    v, w = codec.sip_velocity(sip, params)
    left, right = codec.sip_wheels_m_s(sip, params)
    return Odometry(
        stamp_s=stamp_s, seq=seq, x_m=x_mm / 1000.0, y_m=y_mm / 1000.0,
        theta_rad=codec.sip_heading_rad(sip, params), v_m_s=v, omega_rad_s=w, left_m_s=left,
        right_m_s=right, battery_v=sip.battery / 10.0, left_stalled=sip.left_stalled,
        right_stalled=sip.right_stalled, front_bumpers=sip.front_bumpers,
        rear_bumpers=sip.rear_bumpers, motors_enabled=sip.motors_enabled, moving=sip.moving,
        digout=sip.digout, digin=sip.digin, sonar_m=codec.sip_sonar_m(sip, params),
    )  # fmt: skip


class PioneerClient:
    """See the module doc. Not thread-safe: use it from the event loop that runs `run()`."""

    name = "pioneer"  # the daemon's component and task name

    def __init__(
        self,
        config: PioneerConfig,
        *,
        clock: Clock = SYSTEM_CLOCK,
        port: str | None = None,
    ) -> None:
        self.config = config
        self.port = port if port is not None else config.port
        self.params = params_for(config.model)
        self._clock = clock
        self._framer = Framer()
        self._odometer = Odometer(self.params, method=config.counter_unwrap)
        self._pending: deque[bytes] = deque()
        self._stream: ByteStream | None = None
        self._good_baud: int | None = None
        self._state = LinkState.DISCONNECTED
        self._connected = asyncio.Event()
        self._wake = asyncio.Event()
        self._stop_sent = asyncio.Event()
        self._subscribers: set[asyncio.Queue[Odometry]] = set()
        self.identity: Identity | None = None
        self.robot_config: codec.ConfigPac | None = None
        self.latest: Odometry | None = None
        self._seq = 0
        # setpoints in device units (mm/s, deg/s) and when they were set (clock time)
        self._v_mm_s = 0
        self._rv_deg_s = 0
        self._set_at = 0.0
        self._kick_requested = False
        self._kick_off_at: float | None = None
        self._flippers_closed = False  # what the caller wants
        self._flippers_sent_s = -math.inf  # when the flipper bit last went out
        self._last_tx = 0.0
        self._last_sip_t = 0.0
        self._stopped_since: float | None = None
        self._connected_at: float | None = None
        self._failing_since_s: float | None = None  # since when connecting fails (for the log)
        self._enable_sent_at: float | None = None
        self._last_enable_s = 0.0
        self._motors_warned = False
        self.last_error: str | None = None
        self.counters = {
            "connects": 0,
            "reconnects": 0,
            "connect_failures": 0,
            "sync_retries": 0,
            "resyncs": 0,
            "sips": 0,
            "bad_sips": 0,
            "other_packets": 0,
            "commands_sent": 0,
            "refused_commands": 0,
            "watchdog_stops": 0,
            "expired_setpoints": 0,
            "kicks": 0,
            "flipper_commands": 0,
            "sip_timeouts": 0,
            "motors_off_warnings": 0,
        }

    # -- the API for the daemon -----------------------------------------------------------------

    @property
    def state(self) -> LinkState:
        return self._state

    @property
    def connected(self) -> bool:
        return self._state is LinkState.CONNECTED

    async def wait_connected(self, timeout_s: float) -> None:
        """Wait until the robot is connected (DeviceTimeout after `timeout_s`)."""
        try:
            async with timeout(self._clock, timeout_s):
                await self._connected.wait()
        except TimeoutError:
            raise DeviceTimeout(f"{self.port}: not connected within {timeout_s} s") from None

    def set_velocity(self, v_m_s: float, omega_rad_s: float) -> None:
        """Command a translational (m/s, + forward) and rotational (rad/s, + counter-clockwise)
        velocity, clamped to the configured and the model's limits. It holds for
        `command_timeout_s`; renew it every cycle. Raises DeviceUnavailable while the robot is
        not connected (the command is refused, not queued)."""
        if not self.connected:
            self.counters["refused_commands"] += 1
            raise DeviceUnavailable(f"{self.port}: Pioneer not connected ({self._state.value})")
        if not (math.isfinite(v_m_s) and math.isfinite(omega_rad_s)):
            raise ValueError(f"velocity must be finite, got {v_m_s}, {omega_rad_s}")
        vmax = min(self.config.max_v_m_s * 1000.0, self.params.max_vel_mm_s)
        wmax = min(math.degrees(self.config.max_omega_rad_s), self.params.max_rvel_deg_s)
        v = round(max(-vmax, min(vmax, v_m_s * 1000.0)))
        rv = round(max(-wmax, min(wmax, math.degrees(omega_rad_s))))
        changed = (v, rv) != (self._v_mm_s, self._rv_deg_s)
        self._v_mm_s, self._rv_deg_s = v, rv
        self._set_at = self._clock.now_s()
        if changed:
            self._wake.set()

    async def stop(self) -> None:
        """Zero the setpoints and wait until the STOP packet has gone out (at most
        STOP_SENT_TIMEOUT_S). Never refused: with no robot there is nothing to stop, and it
        returns at once. P2OS acknowledges nothing; SIPs then show the robot slowing down."""
        self._stop_sent.clear()
        self._v_mm_s = self._rv_deg_s = 0
        self._wake.set()
        if not self.connected:
            return
        with contextlib.suppress(TimeoutError):
            async with timeout(self._clock, STOP_SENT_TIMEOUT_S):
                await self._stop_sent.wait()

    def kick(self) -> None:
        """Pulse the kicker's digital output (bit and pulse length from the config).
        Raises DeviceUnavailable while not connected."""
        if not self.connected:
            self.counters["refused_commands"] += 1
            raise DeviceUnavailable(f"{self.port}: Pioneer not connected ({self._state.value})")
        self._kick_requested = True
        self._wake.set()

    def set_flippers(self, *, closed: bool) -> None:
        """Close (hold the ball) or open the flippers: the `flipper_bit` DIGOUT output. The
        wish holds across reconnects; the bit is sent at once and again every keepalive
        period until a SIP echoes it (P2OS acknowledges nothing). Never refused: while
        disconnected it is sent on connecting."""
        if closed != self._flippers_closed:
            self._flippers_closed = closed
            self._flippers_sent_s = -math.inf
            self._wake.set()

    @property
    def flippers_closed(self) -> bool:
        """The flippers as the caller wants them (the SIP's DIGOUT says what the robot has)."""
        return self._flippers_closed

    async def odometry(self) -> AsyncIterator[Odometry]:
        """Every new Odometry from now on (a slow reader loses the oldest ones)."""
        q: asyncio.Queue[Odometry] = asyncio.Queue(ODOMETRY_QUEUE_LEN)
        self._subscribers.add(q)
        try:
            while True:
                yield await q.get()
        finally:
            self._subscribers.discard(q)

    def status(self) -> dict[str, Any]:
        now = self._clock.now_s()
        fr = self._framer.counters()
        return {
            "state": self._state.value,
            "port": self.port,
            "baudrate": None if self._stream is None else self._stream.baudrate,
            "model": self.config.model,
            "identity": None
            if self.identity is None
            else {
                "name": self.identity.name,
                "class": self.identity.robot_class,
                "subclass": self.identity.subclass,
            },
            "last_sip_age_s": None if self._last_sip_t == 0.0 else now - self._last_sip_t,
            "motors_enabled": None if self.latest is None else self.latest.motors_enabled,
            "stalled": None if self.latest is None else self.latest.stalled,
            "battery_v": None if self.latest is None else self.latest.battery_v,
            "setpoint": {"v_mm_s": self._v_mm_s, "rv_deg_s": self._rv_deg_s},
            "last_error": self.last_error,
            "packets": fr["packets"],
            "bad_checksums": fr["bad_checksums"],
            "bad_counts": fr["bad_counts"],
            "dropped_bytes": fr["dropped_bytes"],
            "odometry_jumps": self._odometer.jumps,
            **self.counters,
        }

    # -- supervision --------------------------------------------------------------------------

    async def run(self) -> None:
        """Connect, run, reconnect with capped backoff; until cancelled (then shut down)."""
        backoff = self.config.reconnect_initial_s
        try:
            while True:
                self._state = LinkState.CONNECTING
                try:
                    await self._session()
                except LINK_ERRORS as e:
                    self.last_error = f"{type(e).__name__}: {e}"
                    if self._connected_at is not None:
                        _LOGGER.warning("pioneer %s: link lost: %s", self.port, e)
                        backoff = self.config.reconnect_initial_s
                    else:
                        # The first failure of a run of them is the news; the retries are not.
                        self.counters["connect_failures"] += 1
                        log = _LOGGER.warning if self._failing_since_s is None else _LOGGER.debug
                        log("pioneer %s: cannot connect: %s (retrying)", self.port, e)
                        if self._failing_since_s is None:
                            self._failing_since_s = self._clock.now_s()
                finally:
                    self._set_disconnected()
                await sleep(self._clock, backoff)
                backoff = min(backoff * 2.0, self.config.reconnect_max_s)
        finally:
            self._state = LinkState.CLOSED

    def _set_disconnected(self) -> None:
        if self._connected_at is not None:
            self.counters["reconnects"] += 1
        self._connected_at = None
        self._state = LinkState.DISCONNECTED
        self._connected.clear()
        self._stop_sent.set()  # nobody waits for a STOP that cannot be sent
        self._v_mm_s = self._rv_deg_s = 0
        self._kick_requested = False
        self._kick_off_at = None
        self._enable_sent_at = None
        self._stream = None

    async def _session(self) -> None:
        stream = await open_stream(self.port, baudrate=self.config.baudrate, clock=self._clock)
        self._stream = stream
        try:
            await self._handshake(stream)
            self._state = LinkState.CONNECTED
            self._connected_at = self._clock.now_s()
            self.counters["connects"] += 1
            if self._failing_since_s is not None:
                _LOGGER.info(
                    "pioneer %s: found after %.1f s of retrying",
                    self.port, self._connected_at - self._failing_since_s,
                )  # fmt: skip
                self._failing_since_s = None
            self._connected.set()
            try:
                async with asyncio.TaskGroup() as tg:
                    tg.create_task(self._reader(stream), name="p2os-reader")
                    tg.create_task(self._writer(stream), name="p2os-writer")
            except* LINK_ERRORS as eg:
                raise eg.exceptions[0] from None
        except asyncio.CancelledError:
            if stream.is_open and self._state in (LinkState.CONNECTED, LinkState.CONNECTING):
                await self._shutdown(stream)
            raise
        finally:
            await stream.close()

    # -- packets in ---------------------------------------------------------------------------

    async def _next_packet(self, stream: ByteStream, timeout_s: float) -> bytes:
        """The next packet body during the handshake (DeviceTimeout after `timeout_s`).

        In the handshake one packet answers each request, and nothing follows it: a false
        header in garbage ahead of it would hold it until the next sync attempt. So a
        silence of PARTIAL_PACKET_TIMEOUT_S with a candidate pending abandons the candidate
        and rescans the bytes it had swallowed."""
        try:
            async with timeout(self._clock, timeout_s):
                while not self._pending:
                    if not self._framer.pending:
                        self._pending.extend(self._framer.feed(await stream.read()))
                        continue
                    try:
                        async with timeout(self._clock, PARTIAL_PACKET_TIMEOUT_S):
                            data = await stream.read()
                    except TimeoutError:
                        self._pending.extend(self._framer.abandon_partial())
                        continue
                    self._pending.extend(self._framer.feed(data))
        except TimeoutError:
            raise DeviceTimeout(f"{self.port}: no packet within {timeout_s} s") from None
        return self._pending.popleft()

    def _on_packet(self, body: bytes, arrived_s: float | None = None) -> None:
        kind = body[0]
        if kind in codec.STANDARD_SIP_TYPES:
            try:
                sip = codec.decode_sip(body)
            except FrameError:
                self.counters["bad_sips"] += 1
                return
            self._on_sip(sip, self._arrival_s() if arrived_s is None else arrived_s)
        elif kind == codec.CONFIG_PAC:
            try:
                self.robot_config = codec.decode_config(body)
            except FrameError:
                self.counters["bad_sips"] += 1
        else:
            self.counters["other_packets"] += 1

    def _arrival_s(self) -> float:
        """When the bytes being decoded arrived (stamped by the stream, not when we looked)."""
        stream = self._stream
        arrived = None if stream is None else stream.last_arrival_s
        return self._clock.now_s() if arrived is None else arrived

    def _on_sip(self, sip: RawSip, now: float) -> None:
        self._last_sip_t = now
        self._seq += 1
        self.counters["sips"] += 1
        odo = odometry_from_sip(sip, self.params, self._odometer, now, self._seq)
        self.latest = odo
        for q in self._subscribers:
            if q.full():
                q.get_nowait()
            q.put_nowait(odo)
        # Watchdog suspicion: stopped while we command motion, motors on, nothing stalled.
        commanded = (
            abs(self._v_mm_s) >= WATCHDOG_SUSPECT_MIN_V_MM_S
            or abs(self._rv_deg_s) >= WATCHDOG_SUSPECT_MIN_RV_DEG_S
        )
        if commanded and not sip.moving and sip.motors_enabled and not odo.stalled:
            if self._stopped_since is None:
                self._stopped_since = now
            elif now - self._stopped_since > WATCHDOG_SUSPECT_S:
                _LOGGER.warning(
                    "pioneer %s: stopped while commanded for %.1f s: watchdog stop; zeroing",
                    self.port,
                    now - self._stopped_since,
                )
                self._watchdog_stop()
        else:
            self._stopped_since = None

    def _watchdog_stop(self) -> None:
        self.counters["watchdog_stops"] += 1
        self._v_mm_s = self._rv_deg_s = 0
        self._stopped_since = None
        self._wake.set()

    async def _reader(self, stream: ByteStream) -> None:
        last_end_s = -math.inf
        while True:
            bodies = self._framer.feed(await stream.read())
            if not bodies:
                continue
            # SIPs read together (this task was late) are stamped apart, by line times.
            sizes = [len(b) + codec.PACKET_OVERHEAD_BYTES for b in bodies]
            baud = stream.baudrate or self.config.baudrate
            ends = arrival_ends(self._arrival_s(), sizes, baud, last_end_s)
            last_end_s = ends[-1]
            for body, end_s in zip(bodies, ends, strict=True):
                self._on_packet(body, end_s)

    # -- packets out --------------------------------------------------------------------------

    async def _send(self, stream: ByteStream, cmd: int, arg: int | bytes | None = None) -> None:
        wait = self._last_tx + COMMAND_SPACING_S - self._clock.now_s()
        if wait > 0:
            await sleep(self._clock, wait)
        stream.write(codec.encode_command(cmd, arg))
        self._last_tx = self._clock.now_s()
        self.counters["commands_sent"] += 1

    async def _handshake(self, stream: ByteStream) -> None:
        self.identity = await self._sync(stream)
        ident = self.identity
        _LOGGER.info(
            "pioneer %s: synced with %r, class %r, subclass %r",
            self.port,
            ident.name,
            ident.robot_class,
            ident.subclass,
        )
        if stream.baudrate != self.config.baudrate:
            _LOGGER.warning(
                "pioneer %s: the robot answers at %s baud, not the configured %d",
                self.port,
                stream.baudrate,
                self.config.baudrate,
            )
        if ident.subclass.lower() != self.config.model:
            _LOGGER.warning(
                "pioneer %s: robot reports subclass %r, decoding with configured model %r",
                self.port,
                ident.subclass,
                self.config.model,
            )
        await self._send(stream, Command.OPEN)
        # The first SIP proves the robot is open.
        deadline = self._clock.now_s() + FIRST_SIP_TIMEOUT_S
        while True:
            body = await self._next_packet(stream, max(0.0, deadline - self._clock.now_s()))
            if body[0] in codec.STANDARD_SIP_TYPES:
                self._on_packet(body)
                break
        c = self.config
        self._stopped_since = None
        await self._send(stream, Command.SETV, round(c.max_v_m_s * 1000.0))
        await self._send(stream, Command.SETRV, round(math.degrees(c.max_omega_rad_s)))
        await self._send(stream, Command.SETA, max(1, round(c.accel_m_s2 * 1000.0)))
        await self._send(stream, Command.SETA, -max(1, round(c.decel_m_s2 * 1000.0)))
        await self._send(stream, Command.SETRA, max(1, round(math.degrees(c.rot_accel_rad_s2))))
        await self._send(stream, Command.SETRA, -max(1, round(math.degrees(c.rot_decel_rad_s2))))
        await self._send(stream, Command.VEL, 0)
        await self._send(stream, Command.RVEL, 0)
        # Kicker off, flippers open: the outputs start from a known state after a reconnect.
        await self._send(stream, Command.DIGOUT, (1 << c.kicker_bit | 1 << c.flipper_bit) << 8)
        self._flippers_sent_s = -math.inf  # then as the caller wants them
        await self._enable(stream)

    async def _enable(self, stream: ByteStream) -> None:
        """ENABLE 1, resent every ENABLE_RETRY_S until a SIP shows the motors on, for at most
        ENABLE_TIMEOUT_S; after that the writer goes on resending it (a noisy line loses
        commands and SIPs) and warns only if the motors stay off (MOTORS_OFF_WARN_S)."""
        self._enable_sent_at = self._clock.now_s()
        self._motors_warned = False
        deadline = self._clock.now_s() + ENABLE_TIMEOUT_S
        while self._clock.now_s() < deadline:
            await self._send(stream, Command.ENABLE, 1)
            retry_at = min(deadline, self._clock.now_s() + ENABLE_RETRY_S)
            while self._clock.now_s() < retry_at:
                try:
                    body = await self._next_packet(stream, retry_at - self._clock.now_s())
                except DeviceTimeout:
                    break
                self._on_packet(body)
                if self.motors_on:
                    return

    @property
    def motors_on(self) -> bool:
        return self.latest is not None and self.latest.motors_enabled

    async def _keep_enabling(self, stream: ByteStream, now: float) -> None:
        """Motors still off after the handshake: resend ENABLE; warn once if they stay off."""
        if self.motors_on or self._enable_sent_at is None:
            if self._motors_warned and self.motors_on:
                _LOGGER.info("pioneer %s: motors on", self.port)
                self._motors_warned = False
            return
        if now - self._last_enable_s >= ENABLE_RETRY_S:
            await self._send(stream, Command.ENABLE, 1)
            self._last_enable_s = now
        off_s = now - self._enable_sent_at
        if not self._motors_warned and off_s > MOTORS_OFF_WARN_S:
            self._motors_warned = True
            self.counters["motors_off_warnings"] += 1
            _LOGGER.warning(
                "pioneer %s: motors still off %.1f s after ENABLE (motor switch off?)",
                self.port,
                off_s,
            )

    def _sync_rates(self, stream: ByteStream) -> list[int]:
        """Line speeds to try, in order: the configured one (or the last that worked) twice,
        then the others P2OS may have been left at (Player's order, 7.1.4)."""
        own = self.config.baudrate
        if not stream.is_serial:
            return [own]
        # After a reconnect, the rate that worked last time comes first.
        first = self._good_baud if self._good_baud is not None else own
        rest = (r for r in (own, *PROBE_BAUDRATES) if r != first)
        return [first, first, *dict.fromkeys(rest)]

    async def _sync(self, stream: ByteStream) -> Identity:
        rates = self._sync_rates(stream)
        rate_index = 0
        for attempt in range(SYNC_ATTEMPTS):
            rate = rates[rate_index % len(rates)]
            if stream.baudrate != rate:
                _LOGGER.info("pioneer %s: trying %d baud", self.port, rate)
                stream.set_baudrate(rate)
            stream.discard_input()
            self._framer.reset()
            self._pending.clear()
            step = 0
            await self._send(stream, Command.SYNC0)
            try:
                while True:
                    body = await self._next_packet(stream, SYNC_REPLY_TIMEOUT_S)
                    if body[0] in codec.STANDARD_SIP_TYPES:
                        # Still open from a client that died: CLOSE and start again (2.6).
                        _LOGGER.info("pioneer %s: robot still open; closing it", self.port)
                        self.counters["resyncs"] += 1
                        await self._send(stream, Command.CLOSE)
                        await sleep(self._clock, CLOSE_SETTLE_S)
                        break
                    if step < 2 and body == bytes([step]):
                        step += 1
                        await self._send(stream, step)
                    elif step == 2 and body[0] == codec.SYNC2_REPLY and len(body) > 1:
                        identity = codec.decode_identity(body)
                        self._good_baud = stream.baudrate
                        return identity
                    # anything else (a stale echo, a CONFIGpac): keep waiting
            except (DeviceTimeout, FrameError) as e:
                # Nothing sensible at this rate: the next attempt tries the next one.
                rate_index += 1
                self.counters["sync_retries"] += 1
                _LOGGER.debug("pioneer %s: sync attempt %d: %s", self.port, attempt + 1, e)
        raise DeviceTimeout(f"{self.port}: no P2OS sync after {SYNC_ATTEMPTS} attempts")

    async def _writer(self, stream: ByteStream) -> None:
        c = self.config
        kick_on = (1 << c.kicker_bit << 8) | (1 << c.kicker_bit)
        kick_off = 1 << c.kicker_bit << 8
        sip_silence_seen = False
        while True:
            now = self._clock.now_s()
            # Judged on two passes of this task: on a loaded machine it can run late, before
            # the reader has had its turn at the bytes waiting on the port (stamped when they
            # arrive), and bytes waiting unread mean our own task is late, not the robot.
            silent = now - self._last_sip_t > c.sip_timeout_s and not stream.buffered
            if silent and sip_silence_seen:
                self.counters["sip_timeouts"] += 1
                raise DeviceTimeout(f"{self.port}: no SIP for {c.sip_timeout_s} s")
            sip_silence_seen = silent
            if now - self._last_tx > P2OS_WATCHDOG_S and (self._v_mm_s or self._rv_deg_s):
                # We fell silent long enough for the robot's watchdog to stop it.
                _LOGGER.warning(
                    "pioneer %s: %.1f s without sending", self.port, now - self._last_tx
                )
                self._watchdog_stop()
            if (self._v_mm_s or self._rv_deg_s) and now - self._set_at > c.command_timeout_s:
                self.counters["expired_setpoints"] += 1
                self._v_mm_s = self._rv_deg_s = 0
            await self._keep_enabling(stream, now)
            if self._v_mm_s or self._rv_deg_s:
                await self._send(stream, Command.VEL, self._v_mm_s)
                await self._send(stream, Command.RVEL, self._rv_deg_s)
            else:
                # Zero both setpoints in one packet: after a watchdog stop, whichever packet
                # reaches the robot first revives it, so that packet must not leave either of
                # the old setpoints in place (VEL 0 lost and RVEL 0 received would).
                await self._send(stream, Command.STOP)
                self._stop_sent.set()
            if self._kick_requested and self._kick_off_at is None:
                self._kick_requested = False
                await self._send(stream, Command.DIGOUT, kick_on)
                self._kick_off_at = self._clock.now_s() + c.kick_pulse_s
                self.counters["kicks"] += 1
            elif self._kick_off_at is not None and self._clock.now_s() >= self._kick_off_at:
                self._kick_off_at = None
                await self._send(stream, Command.DIGOUT, kick_off)
            await self._send_flippers(stream)
            await stream.drain()
            wait = c.keepalive_s
            if self._kick_off_at is not None:
                wait = min(wait, max(0.0, self._kick_off_at - self._clock.now_s()))
            self._wake.clear()
            with contextlib.suppress(TimeoutError):
                async with timeout(self._clock, wait):
                    await self._wake.wait()

    async def _send_flippers(self, stream: ByteStream) -> None:
        """The flipper bit, when the caller changed it or the robot's echo (the last SIP's
        DIGOUT) still differs a keepalive period after it was sent."""
        c = self.config
        mask = 1 << c.flipper_bit
        echoed = (
            self.latest is not None and bool(self.latest.digout & mask) == self._flippers_closed
        )
        now = self._clock.now_s()
        if echoed and self._flippers_sent_s > -math.inf:
            return
        if now - self._flippers_sent_s < c.keepalive_s:
            return
        await self._send(stream, Command.DIGOUT, mask << 8 | (mask if self._flippers_closed else 0))
        self._flippers_sent_s = now
        self.counters["flipper_commands"] += 1

    async def _shutdown(self, stream: ByteStream) -> None:
        """Stop, motors off, kicker off, flippers open, CLOSE (bounded by
        SHUTDOWN_TIMEOUT_S)."""
        self._v_mm_s = self._rv_deg_s = 0
        outputs_off = (1 << self.config.kicker_bit | 1 << self.config.flipper_bit) << 8
        try:
            async with timeout(self._clock, SHUTDOWN_TIMEOUT_S):
                await self._send(stream, Command.STOP)
                await self._send(stream, Command.VEL, 0)
                await self._send(stream, Command.RVEL, 0)
                await self._send(stream, Command.DIGOUT, outputs_off)
                await self._send(stream, Command.ENABLE, 0)
                await self._send(stream, Command.CLOSE)
                await stream.drain()
            _LOGGER.info("pioneer %s: stopped, motors off, closed", self.port)
        except (TimeoutError, *LINK_ERRORS) as e:
            _LOGGER.warning("pioneer %s: shutdown incomplete: %s", self.port, e)
