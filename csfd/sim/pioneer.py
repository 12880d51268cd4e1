"""The simulated Pioneer on the shared ground-truth World.

drivers.p2os.sim knows nothing of csfd: it moves its robot through a `SimBody`. `WorldBody`
is that body: the named robot's disc in the World. A move goes through only if
`World.disc_is_free` says the disc at the new pose touches no wall, goal and other robot;
otherwise the simulated wheels stall (the SIP's stall bits), as a real Pioneer pushing
against a wall does. `simulated_pioneer()` builds the simulator from the `[pioneer]` config.
"""

from __future__ import annotations

import asyncio
from pathlib import Path

from csfd.model.geometry import Point, Pose2D
from csfd.sim.world import World
from drivers.clock import SYSTEM_CLOCK, Clock
from drivers.p2os.codec import Identity
from drivers.p2os.config import PioneerConfig
from drivers.p2os.sim import PioneerSim, SimPose, settings_from_config
from drivers.simhost import Faults, ServedDevice, ServedSimDevice


class WorldBody:
    """Robot `robot` of `world` as the simulated Pioneer's body."""

    def __init__(self, world: World, robot: str) -> None:
        self.world = world
        self.robot = robot
        world.robot(robot)  # KeyError now rather than at the first step

    def pose(self) -> SimPose:
        p = self.world.robot(self.robot).pose
        return SimPose(p.x_m, p.y_m, p.theta_rad)

    def move_to(self, pose: SimPose) -> bool:
        body = self.world.robot(self.robot)
        here = body.pose
        target = Pose2D(pose.x_m, pose.y_m, pose.theta_rad)
        moved = (pose.x_m, pose.y_m) != (here.x_m, here.y_m)
        if moved and not self.world.disc_is_free(
            Point(pose.x_m, pose.y_m), body.radius_m, ignore=self.robot
        ):
            return False
        self.world.set_robot_pose(self.robot, target)
        return True


def simulated_pioneer(
    world: World,
    robot: str,
    pioneer: PioneerConfig,
    *,
    clock: Clock = SYSTEM_CLOCK,
    line_baud: int | None = None,
) -> PioneerSim:
    """The simulated Pioneer of `robot` (which must be in `world`), configured by
    `[pioneer.sim]`; it reports `[pioneer] model` as its subclass and `robot` as its name.
    `clock` is the daemon's (the simulator ticks and stamps on it)."""
    identity = Identity(robot[:19], "Pioneer", pioneer.model)
    settings = settings_from_config(pioneer.sim, identity, line_baud=line_baud)
    return PioneerSim(WorldBody(world, robot), settings, clock=clock)


class SimulatedPioneerDevice(ServedSimDevice):
    """A simulated Pioneer served on a pty (or TCP), ready to supervise:

        dev = SimulatedPioneerDevice(world, "alpha", config.pioneer)
        client = PioneerClient(config.pioneer, port=dev.port_url)
        tg.create_task(dev.run(), name="sim-pioneer")
        tg.create_task(client.run(), name="pioneer")

    `port_url` is known at once (a stable symlink, or socket://127.0.0.1:PORT once started
    for TCP, memory://NAME with `memory=True`); the client's reconnect loop simply waits until
    the device appears. `faults` wraps the simulator in drivers.simhost.FaultySim. Give the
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
    ) -> None:
        # vanish = (every_s, for_s): the device disappears every `every_s` seconds of presence
        # for `for_s` seconds (the USB cable pulled and plugged back in).
        self.vanish = vanish
        self.sim = simulated_pioneer(world, robot, pioneer, clock=clock, line_baud=line_baud)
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
