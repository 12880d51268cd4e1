"""The simulated LMS200 on the shared ground-truth World.

drivers.lms200.sim knows nothing of csfd: it asks a `RangeSource` for distances along
laser-frame rays. `WorldLaserView` is that source: it places the laser at its mounting offset
on its robot's current pose in the World and ray-casts walls, goals, the other robots and the
ball (World.cast_rays). `simulated_lms200()` builds the simulator from the `[laser]` config, and
`SimulatedLms200Device` serves it on a pty or TCP port with its fault schedule.
"""

from __future__ import annotations

import asyncio
from pathlib import Path

from csfd.model.geometry import Pose2D
from csfd.sim._raycast import warm_up as warm_up_ray_cast
from csfd.sim.device_hosts import Faults, ServedDevice, ServedSimDevice
from csfd.sim.world import FloatArray, World
from drivers.clock import SYSTEM_CLOCK, Clock, sleep, timeout
from drivers.lms200.codec import POWER_ON_BAUD, Mode, Units
from drivers.lms200.config import LaserConfig
from drivers.lms200.sim import SimulatedLms200


class WorldLaserView:
    """What a laser mounted at `mount` (robot frame) on robot `robot` sees in `world`."""

    def __init__(
        self,
        world: World,
        robot: str,
        mount: Pose2D,
        max_range_m: float,
        *,
        include_ball: bool = True,
    ) -> None:
        self.world = world
        self.robot = robot
        self.mount = mount
        self.max_range_m = max_range_m
        self.include_ball = include_ball
        warm_up_ray_cast()  # the compiled cast loads before the first scan is due

    def laser_pose(self) -> Pose2D:
        """The laser's pose in the field frame, from its robot's current pose."""
        return self.world.robot(self.robot).pose.compose(self.mount)

    def ranges_m(self, angles_rad: FloatArray) -> FloatArray:
        pose = self.laser_pose()
        hits = self.world.cast_rays(
            pose.point,
            angles_rad + pose.theta_rad,
            self.max_range_m,
            ignore=self.robot,
            include_ball=self.include_ball,
        )
        return hits.range_m


def mount_pose(laser: LaserConfig) -> Pose2D:
    return Pose2D(laser.mount.x_m, laser.mount.y_m, laser.mount.theta_rad)


def simulated_lms200(
    world: World,
    robot: str,
    laser: LaserConfig,
    *,
    clock: Clock = SYSTEM_CLOCK,
) -> SimulatedLms200:
    """The simulated LMS200 of `robot` (which must be in `world`), configured by `[laser.sim]`."""
    sim = laser.sim
    view = WorldLaserView(world, robot, mount_pose(laser), sim.max_range_m)
    return SimulatedLms200(
        view,
        address=laser.address,
        units=Units.MM if sim.units == "mm" else Units.CM,
        power_on_delay_s=sim.power_on_delay_s,
        range_noise_m=sim.range_noise_m,
        dropout_prob=sim.dropout_prob,
        seed=sim.seed,
        clock=clock,
    )


# On shutdown the driver sends 20 25h and 20 42h (each answered in a few ms): wait this long
# at most for them before the pty goes away.
SHUTDOWN_GRACE_S = 0.5


class SimulatedLms200Device(ServedSimDevice):
    """A simulated LMS200 served on a pty (or TCP), ready to supervise:

        dev = SimulatedLms200Device(world, "alpha", config.laser)
        client = Lms200Client(config.laser, url=dev.port_url)
        tg.create_task(dev.run(), name="sim-lms200")
        tg.create_task(client.run(), name="lms200")

    `port_url` is known at once (a stable symlink, or socket://127.0.0.1:PORT once started
    for TCP, memory://NAME with `memory=True`); the client's reconnect loop waits until the
    device appears. `faults` wraps the simulator in csfd.sim.device_hosts.FaultySim. Give the client
    the same `clock`: the simulator's scans and the fault schedules are timed on it. The
    schedules are (every_s, for_s) pairs: `vanish` unplugs the device, `power_cycle` switches
    the laser off and on (it comes back at 9600 baud with its 90h telegram), `hang` makes it
    silent and deaf for a while.
    """

    def __init__(
        self,
        world: World,
        robot: str,
        laser: LaserConfig,
        *,
        tcp_port: int | None = None,
        link_path: Path | None = None,
        faults: Faults | None = None,
        vanish: tuple[float, float] | None = None,
        power_cycle: tuple[float, float] | None = None,
        hang: tuple[float, float] | None = None,
        clock: Clock = SYSTEM_CLOCK,
        name: str = "sim-lms200",
        memory: bool = False,
    ) -> None:
        self.name = name
        self.clock = clock
        self.sim = simulated_lms200(world, robot, laser, clock=clock)
        self.served = ServedDevice(
            self.sim, faults=faults, tcp_port=tcp_port, link_path=link_path, memory=memory,
            clock=clock,
        )  # fmt: skip
        self.vanish = vanish
        self.power_cycle = power_cycle
        self.hang = hang

    async def run(self) -> None:
        await self.start()
        try:
            async with asyncio.TaskGroup() as tg:
                tg.create_task(self.sim.run(), name="sim-lms200-scans")
                if self.vanish is not None:
                    tg.create_task(self.served.vanish_every(*self.vanish), name="sim-lms200-vanish")
                if self.power_cycle is not None:
                    tg.create_task(self._power(*self.power_cycle), name="sim-lms200-power")
                if self.hang is not None:
                    tg.create_task(self._hang(*self.hang), name="sim-lms200-hang")
        finally:
            await self._grace()
            await self.served.close()

    async def _grace(self) -> None:
        """The daemon cancels the driver and this device together: keep answering until the
        driver has stopped the output and set 9600 baud, for at most SHUTDOWN_GRACE_S."""
        try:
            async with timeout(self.clock, SHUTDOWN_GRACE_S):
                while self.sim.baud != POWER_ON_BAUD or self.sim.mode == Mode.CONTINUOUS_ALL:
                    self.sim.telegram_handled.clear()
                    await self.sim.telegram_handled.wait()
        except TimeoutError:
            pass

    async def _power(self, every_s: float, off_s: float) -> None:
        while True:
            await sleep(self.clock, every_s)
            self.sim.power_cycle(off_s=off_s)

    async def _hang(self, every_s: float, for_s: float) -> None:
        while True:
            await sleep(self.clock, every_s)
            self.sim.hang(for_s)

    def status(self) -> dict[str, object]:
        sim = self.sim
        return {
            "port": self.port_url,
            "connected": self.host.connected,
            "powered": sim.powered,
            "baud": sim.baud,
            "mode": f"{int(sim.mode):02X}h",
            "variant": {
                "angle_deg": sim.variant.angle_deg,
                "resolution_cdeg": sim.variant.resolution_cdeg,
            },
            "units": sim.config.units.name.lower(),
            "vanished": self.vanished,
            **sim.counters.as_dict(),
            **({"injected": dict(self.faulty.injected)} if self.faulty is not None else {}),
        }
