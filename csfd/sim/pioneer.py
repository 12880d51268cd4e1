"""The simulated Pioneer on the shared ground-truth World.

drivers.p2os.sim knows nothing of csfd: it moves its robot through a `SimBody`. `WorldBody`
is that body: the named robot's disc in the World. A move goes through only if
`World.disc_is_free` says the disc at the new pose touches no wall, goal and other robot;
otherwise the simulated wheels stall (the SIP's stall bits), as a real Pioneer pushing
against a wall does.

In a World with physics (the shared match world) the body is `PhysicsBody` instead: the
simulated wheels' velocity becomes `World.set_command`, the physics moves the body with its
contacts when the world is stepped (by whoever owns the world: the match host), the SIP's
odometry integrates the wheels (pushing against a wall or a robot is odometry error, as on a
real robot), a rising edge of the `[pioneer] kicker_bit` DIGOUT bit is `World.kick`, the
`flipper_bit` closes and opens the flippers (`World.set_flippers`), and the ball sensor's
DIGIN bit (`ball_sensor_bit`, active low or high) reads the ball in the kicker's zone.
`simulated_pioneer()` builds the simulator from the `[pioneer]` config and picks the body.

`OdometrySlip` (`[robot.sim_odometry]`) makes the odometry wrong as a real base's is: both
bodies move the robot by the wheels' motion divided by (1 + scale error), its turn likewise,
less a heading drift per metre, while the SIP's odometry counts the wheels' motion. So the
odometry reads a few per cent too far and turns where the robot went straight; the laser
localizer has to take that out, dead reckoning cannot.
"""

from __future__ import annotations

import asyncio
import math
from dataclasses import dataclass
from pathlib import Path

from csfd.model.geometry import Point, Pose2D
from csfd.sim.device_hosts import Faults, ServedDevice, ServedSimDevice
from csfd.sim.odometry_slip import NO_SLIP, OdometrySlip
from csfd.sim.world import World
from drivers.clock import SYSTEM_CLOCK, Clock
from drivers.p2os.codec import Identity
from drivers.p2os.config import PioneerConfig
from drivers.p2os.sim import IDLE_DIGIN, PioneerSim, SimPose, settings_from_config


class WorldBody:
    """Robot `robot` of `world` as the simulated Pioneer's body."""

    def __init__(self, world: World, robot: str, slip: OdometrySlip = NO_SLIP) -> None:
        self.world = world
        self.robot = robot
        self.slip = slip
        world.robot(robot)  # KeyError now rather than at the first step

    def pose(self) -> SimPose:
        p = self.world.robot(self.robot).pose
        return SimPose(p.x_m, p.y_m, p.theta_rad)

    def move_to(self, pose: SimPose) -> bool:
        body = self.world.robot(self.robot)
        here = body.pose
        target = Pose2D(pose.x_m, pose.y_m, pose.theta_rad)
        if self.slip != NO_SLIP:
            target = self._slipped(here, target)
        moved = (pose.x_m, pose.y_m) != (here.x_m, here.y_m)
        if moved and not self.world.disc_is_free(
            Point(pose.x_m, pose.y_m), body.radius_m, ignore=self.robot
        ):
            return False
        self.world.set_robot_pose(self.robot, target)
        return True

    def _slipped(self, here: Pose2D, wheels: Pose2D) -> Pose2D:
        """Where the body goes when the wheels' motion from `here` ends at `wheels` (the
        simulator steps along the mid-step heading)."""
        turn = math.remainder(wheels.theta_rad - here.theta_rad, math.tau)
        mid = here.theta_rad + turn / 2.0
        dx, dy = wheels.x_m - here.x_m, wheels.y_m - here.y_m
        distance = dx * math.cos(mid) + dy * math.sin(mid)
        d, w = self.slip.true_motion(distance, turn)
        mid = here.theta_rad + w / 2.0
        return Pose2D(
            here.x_m + d * math.cos(mid),
            here.y_m + d * math.sin(mid),
            math.remainder(here.theta_rad + w, math.tau),
        )


# A wheel counts as stalled while it is commanded at least this fast and the body follows
# at less than this share of it (the physics' drive slips against a wall or a robot).
STALL_MIN_SPEED_M_S = 0.1
STALL_FOLLOW_SHARE = 0.3


def wheels_stalled(
    command: tuple[float, float], actual: tuple[float, float], half_track_m: float
) -> bool:
    """Whether either wheel stalls: its speed commanded from (v, omega) `command` against the
    one the body's motion `actual` gives it. A turn the body cannot make (its flippers
    against a wall) stalls the wheels as a blocked drive does."""
    (v, w), (v_body, w_body) = command, actual
    for side in (-1.0, 1.0):
        wheel = v + side * w * half_track_m
        follows = v_body + side * w_body * half_track_m
        if abs(wheel) >= STALL_MIN_SPEED_M_S and follows * wheel < STALL_FOLLOW_SHARE * wheel**2:
            return True
    return False


@dataclass(frozen=True, slots=True)
class DigitalWiring:
    """Where the flippers and the ball sensor hang on the Pioneer's digital I/O."""

    flipper_bit: int
    ball_sensor_bit: int
    ball_sensor_active_low: bool


class PhysicsBody(WorldBody):
    """Robot `robot` of a `world` with physics, driven through its velocity setpoint."""

    def __init__(
        self, world: World, robot: str, kicker_bit: int, slip: OdometrySlip = NO_SLIP
    ) -> None:
        super().__init__(world, robot, slip)
        if world.physics is None:
            raise ValueError("PhysicsBody needs a World built with a PhysicsConfig")
        self.kicker_mask = 1 << kicker_bit
        self.wiring: DigitalWiring | None = None
        self._digout = 0
        self.kicks = 0  # kicker pulses seen (rising edges)
        self.kicks_hit = 0  # of which hit the ball
        # The body's velocity at a world revision: the simulator drives in 10 ms steps, ten
        # of them at once after each SIP cycle, while the world stands still.
        self._actual: tuple[int, tuple[float, float]] = (-1, (0.0, 0.0))

    def drive(self, v_m_s: float, omega_rad_s: float) -> bool:
        # The wheels' speeds are what the odometry counts; the body follows the slipped ones.
        v_m_s, omega_rad_s = self.slip.true_motion(v_m_s, omega_rad_s)
        self.world.set_command(self.robot, v_m_s, omega_rad_s)
        assert self.world.physics is not None  # checked when built
        revision, actual = self._actual
        if revision != self.world.revision:
            actual = self.world.physics.robot_velocity(self.robot)
            self._actual = (self.world.revision, actual)
        # The wheels sit about the body's radius off its centre.
        half_track_m = self.world.robot(self.robot).radius_m
        return wheels_stalled((v_m_s, omega_rad_s), actual, half_track_m)

    def wire(self, wiring: DigitalWiring) -> None:
        """Connect the flippers and the ball sensor: from now on the flippers follow the
        flipper bit (open until it is set), and DIGIN carries the sensor."""
        self.wiring = wiring
        self.world.set_flippers(self.robot, closed=bool(self._digout & 1 << wiring.flipper_bit))

    def inputs(self) -> int:
        w = self.wiring
        if w is None:
            return IDLE_DIGIN
        mask = 1 << w.ball_sensor_bit
        if self.world.ball_in_kick_zone(self.robot) is w.ball_sensor_active_low:
            return IDLE_DIGIN & ~mask
        return IDLE_DIGIN | mask

    def outputs(self, digout: int) -> None:
        rising = digout & ~self._digout & self.kicker_mask
        w = self.wiring
        if w is not None and (digout ^ self._digout) & 1 << w.flipper_bit:
            self.world.set_flippers(self.robot, closed=bool(digout & 1 << w.flipper_bit))
        self._digout = digout
        if rising:
            self.kicks += 1
            if self.world.kick(self.robot):
                self.kicks_hit += 1


def simulated_pioneer(
    world: World,
    robot: str,
    pioneer: PioneerConfig,
    *,
    clock: Clock = SYSTEM_CLOCK,
    line_baud: int | None = None,
    slip: OdometrySlip = NO_SLIP,
) -> PioneerSim:
    """The simulated Pioneer of `robot` (which must be in `world`), configured by
    `[pioneer.sim]`; it reports `[pioneer] model` as its subclass and `robot` as its name.
    `clock` is the daemon's (the simulator ticks and stamps on it). In a world with physics
    the robot is a `PhysicsBody` (driven, with the kicker), else a teleported `WorldBody`;
    either's odometry is off its true motion by `slip`."""
    identity = Identity(robot[:19], "Pioneer", pioneer.model)
    settings = settings_from_config(pioneer.sim, identity, line_baud=line_baud)
    body: WorldBody
    if world.physics is None:
        body = WorldBody(world, robot, slip)
    else:
        body = PhysicsBody(world, robot, pioneer.kicker_bit, slip)
        body.wire(
            DigitalWiring(
                pioneer.flipper_bit, pioneer.ball_sensor_bit, pioneer.ball_sensor_active_low
            )
        )
    return PioneerSim(body, settings, clock=clock)


class SimulatedPioneerDevice(ServedSimDevice):
    """A simulated Pioneer served on a pty (or TCP), ready to supervise:

        dev = SimulatedPioneerDevice(world, "alpha", config.pioneer)
        client = PioneerClient(config.pioneer, port=dev.port_url)
        tg.create_task(dev.run(), name="sim-pioneer")
        tg.create_task(client.run(), name="pioneer")

    `port_url` is known at once (a stable symlink, or socket://127.0.0.1:PORT once started
    for TCP, memory://NAME with `memory=True`); the client's reconnect loop simply waits until
    the device appears. `faults` wraps the simulator in csfd.sim.device_hosts.FaultySim. Give the
    client the same `clock`. `run()` serves until cancelled.
    """

    name = "sim-pioneer"  # the daemon's component and task name

    def __init__(
        self,
        world: World,
        robot: str,
        pioneer: PioneerConfig,
        *,
        tcp_port: int | None = None,
        link_path: Path | None = None,
        faults: Faults | None = None,
        vanish: tuple[float, float] | None = None,
        clock: Clock = SYSTEM_CLOCK,
        line_baud: int | None = None,
        memory: bool = False,
        slip: OdometrySlip = NO_SLIP,
    ) -> None:
        # vanish = (every_s, for_s): the device disappears every `every_s` seconds of presence
        # for `for_s` seconds (the USB cable pulled and plugged back in).
        self.vanish = vanish
        self.sim = simulated_pioneer(
            world, robot, pioneer, clock=clock, line_baud=line_baud, slip=slip
        )
        self.served = ServedDevice(
            self.sim, faults=faults, tcp_port=tcp_port, link_path=link_path, memory=memory,
            clock=clock,
        )  # fmt: skip

    async def run(self) -> None:
        await self.start()
        try:
            async with asyncio.TaskGroup() as tg:
                tg.create_task(self.sim.run(), name="sim-pioneer-tick")
                if self.vanish is not None:
                    tg.create_task(
                        self.served.vanish_every(*self.vanish), name="sim-pioneer-vanish"
                    )
        finally:
            await self.served.close()

    def status(self) -> dict[str, object]:
        p = self.sim.pose()
        c = self.sim.counters
        return {
            "state": self.sim.state.value,
            "port": self.port_url,
            "connected": self.host.connected,
            "motors_enabled": self.sim.motors_enabled,
            "watchdog_tripped": self.sim.watchdog_tripped,
            "stalled": self.sim.stalled,
            "pose": {"x_m": p.x_m, "y_m": p.y_m, "theta_rad": p.theta_rad},
            "v_m_s": self.sim.velocity[0],
            "omega_rad_s": self.sim.velocity[1],
            "digout": self.sim.digout,
            "packets": c.packets,
            "sips_sent": c.sips_sent,
            "watchdog_trips": c.watchdog_trips,
            "stalls": c.stalls,
            "vanished": self.vanished,
            **{f"rx_{k}": v for k, v in self.sim.framer_counters.items()},
            **({"injected": dict(self.faulty.injected)} if self.faulty is not None else {}),
        }
