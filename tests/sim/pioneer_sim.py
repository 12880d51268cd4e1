"""A simulated Pioneer of a World for the tests: opened and enabled as the client does it,
for the tests that drive it command by command on a manual clock (no link: its replies are
dropped); or served with the real client connected, the world stepped beside them."""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator

from csfd.clock import Clock
from csfd.sim.odometry_slip import NO_SLIP, OdometrySlip
from csfd.sim.pioneer import SimulatedPioneerDevice, simulated_pioneer
from csfd.sim.world import World
from drivers.clock import SYSTEM_CLOCK
from drivers.p2os.client import PioneerClient
from drivers.p2os.codec import encode_command
from drivers.p2os.commands import Command
from drivers.p2os.config import PioneerConfig
from drivers.p2os.sim import PioneerSim, SimState


class NullLink:
    """A link that is always up and drops what the simulator writes."""

    def write(self, data: bytes) -> None:
        pass

    def line_baud(self) -> int | None:
        return None

    @property
    def connected(self) -> bool:
        return True


def open_pioneer(
    world: World,
    robot: str,
    pioneer: PioneerConfig,
    clock: Clock,
    *,
    slip: OdometrySlip = NO_SLIP,
) -> PioneerSim:
    """`robot`'s simulated Pioneer, synchronised, opened and its motors enabled."""
    sim = simulated_pioneer(world, robot, pioneer, clock=clock, slip=slip)
    sim.attach(NullLink())
    for cmd in (Command.SYNC0, Command.SYNC1, Command.SYNC2, Command.OPEN):
        sim.feed(encode_command(cmd))
    assert sim.state is SimState.OPEN
    sim.feed(encode_command(Command.ENABLE, 1))
    return sim


@contextlib.asynccontextmanager
async def served_pioneer(
    world: World,
    robot: str,
    pioneer: PioneerConfig,
    *,
    tick_s: float,
    bound_s: float,
    clock: Clock = SYSTEM_CLOCK,
    memory: bool = False,
) -> AsyncIterator[tuple[SimulatedPioneerDevice, PioneerClient]]:
    """`robot`'s simulated Pioneer served (on a pty, or `memory` on an in-process line for a
    virtual clock), the real client connected to it within `bound_s`, and the world stepped
    every `tick_s` as the match host steps it; all three stopped when the body ends."""
    device = SimulatedPioneerDevice(world, robot, pioneer, clock=clock, memory=memory)
    client = PioneerClient(pioneer, clock=clock, port=device.port_url)

    async def step_world() -> None:
        while True:
            world.step(tick_s)
            await clock.sleep_until(clock.now_s() + tick_s)

    tasks = [
        asyncio.create_task(device.run(), name="sim-pioneer"),
        asyncio.create_task(client.run(), name="pioneer"),
        asyncio.create_task(step_world(), name="world"),
    ]
    try:
        await client.wait_connected(bound_s)
        yield device, client
    finally:
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
