"""A simulated Pioneer of a World, opened and enabled as the client does it, for the tests
that drive it command by command on a manual clock (no link: its replies are dropped)."""

from __future__ import annotations

from csfd.clock import Clock
from csfd.sim.odometry_slip import NO_SLIP, OdometrySlip
from csfd.sim.pioneer import simulated_pioneer
from csfd.sim.world import World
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
