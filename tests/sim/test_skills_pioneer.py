"""The kicker, the flippers and the ball sensor end to end: the daemon's motion stage, the
real P2OS client over a real pty (pyserial-asyncio), the simulated Pioneer and the physics
world it reports to, stepped as the match host steps it (on the system clock)."""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
from collections.abc import AsyncIterator, Callable

import pytest

from csfd.config import load_config
from csfd.model.control import KickRequest, Manoeuvre, MotionCommand, MotionRequest
from csfd.model.geometry import Point, Pose2D
from csfd.model.world import PoseEstimate, WorldModel
from csfd.modeling import have_ball
from csfd.motion import drive
from csfd.sim.pioneer import PhysicsBody, SimulatedPioneerDevice
from csfd.sim.world import World
from drivers.clock import SYSTEM_CLOCK
from drivers.p2os.client import PioneerClient
from planners.registry import make_planner
from tests.conftest import ETC
from tests.sim.common import physics_world, seated_ball
from tests.sim.pioneer_sim import served_pioneer

CONFIG = load_config(ETC, "alpha")
PLANNER = make_planner(CONFIG.field, CONFIG.planner)
TICK_S = 0.01  # the host steps the physics this often
BOUND_S = 20.0  # a bound against hangs, never reached when things work
START = Pose2D(0.0, 0.0, 0.0)


class Rig:
    def __init__(self, world: World, device: SimulatedPioneerDevice, client: PioneerClient):
        self.world, self.device, self.client = world, device, client
        body = device.sim.body
        assert isinstance(body, PhysicsBody)
        self.body = body

    def sensed(self) -> bool:
        sip, c = self.client.latest, CONFIG.pioneer
        if sip is None:
            return False
        now_s = SYSTEM_CLOCK.now_s()  # the client's clock
        return have_ball.sensed(
            sip.digin, sip.stamp_s, now_s, c.ball_sensor_bit, active_low=c.ball_sensor_active_low
        )

    async def until(self, condition: Callable[[], bool], what: str) -> None:
        async with asyncio.timeout(BOUND_S):
            while not condition():  # noqa: ASYNC110 (the simulator has no event for it)
                await asyncio.sleep(TICK_S)
        assert condition(), what

    def motion(self, request: MotionRequest) -> MotionCommand:
        """The daemon's motion stage on the true pose, with the ball sensor's reading; the
        command sent as the control cycle sends it."""
        pose = self.world.robot("alpha").pose
        world = WorldModel("alpha", PoseEstimate(pose, 0.01, 0.01, 0.0), None, (), (), 0.0)
        command, _ = drive.step(
            request, world, 0.0, drive.Motion(), PLANNER, CONFIG.field, CONFIG.planner.motion,
            have_ball=self.sensed(),
        )  # fmt: skip
        self.client.set_velocity(command.v_m_s, command.omega_rad_s)
        self.client.set_flippers(closed=command.flippers_closed)
        if command.kick:
            self.client.kick()
        return command


@contextlib.asynccontextmanager
async def rig(ball: Point) -> AsyncIterator[Rig]:
    world = physics_world()
    world.add_robot("alpha", START, team="us")
    world.ball = ball
    # On a pty, in real time.
    served = served_pioneer(world, "alpha", CONFIG.pioneer, tick_s=TICK_S, bound_s=BOUND_S)
    async with served as (device, client):
        yield Rig(world, device, client)


def face_and_kick(aim: Point, tolerance_rad: float = 0.1) -> MotionRequest:
    return MotionRequest(
        Manoeuvre.FACE, START, kick=KickRequest(aim, tolerance_rad), flippers_closed=True
    )


async def test_the_ball_sensor_reads_the_ball_in_the_flippers_and_nothing_else() -> None:
    async with rig(Point(1.5, 1.0)) as r:
        await r.until(lambda: r.client.latest is not None, "a SIP")
        assert not r.sensed()
        r.world.ball = seated_ball(START)
        await r.until(r.sensed, "the sensor sees the seated ball")
        r.world.ball = Point(-1.0, 0.0)  # behind the robot: not between the flippers
        await r.until(lambda: not r.sensed(), "the sensor clears")


async def test_the_kick_pulses_only_with_the_ball_held_and_facing_the_aim() -> None:
    async with rig(Point(1.5, 1.0)) as r:
        await r.until(lambda: r.client.latest is not None, "a SIP")
        # Facing the aim, but no ball in the flippers: no pulse.
        assert not r.motion(face_and_kick(Point(4.5, 0.0))).kick
        r.world.ball = seated_ball(START)
        await r.until(r.sensed, "the ball sensed")
        # The ball held, the aim 18 degrees off the heading: no pulse either.
        off = r.motion(face_and_kick(Point(4.5, 1.5)))
        assert (off.kick, off.flippers_closed) == (False, True)
        assert r.client.status()["kicks"] == 0
        # Held and facing it: one pulse on the kicker bit, and the ball flies.
        on = r.motion(face_and_kick(Point(4.5, 0.0)))
        assert (on.kick, on.flippers_closed) == (True, False)
        await r.until(lambda: r.body.kicks_hit == 1, "the kick reached the world")
        assert r.body.kicks == 1
        v = r.world.snapshot().ball_velocity
        assert v.x_m > 3.0
        assert abs(v.y_m) < 0.3 * v.x_m


@pytest.mark.parametrize("closed", [True, False])
async def test_closed_flippers_hold_the_ball_through_a_turn_open_ones_lose_it(
    closed: bool,
) -> None:
    async with rig(seated_ball(START)) as r:
        r.client.set_flippers(closed=closed)
        bit = 1 << CONFIG.pioneer.flipper_bit
        await r.until(
            lambda: r.device.sim.digout & bit == (bit if closed else 0), "the flipper bit"
        )
        start_s = r.world.time_s
        turned = False
        while r.world.time_s - start_s < 2.0:  # a quarter turn and a half, in world time
            r.client.set_velocity(0.0, 1.3)
            await asyncio.sleep(0.05)  # the command renewed as the control cycle renews it
            turned = turned or abs(r.world.robot("alpha").pose.theta_rad) > 1.5
        r.client.set_velocity(0.0, 0.0)
        assert turned
        assert r.world.ball_in_kick_zone("alpha") is closed


def test_the_flipper_and_kicker_bits_must_differ() -> None:
    with pytest.raises(ValueError, match="output of their own"):
        dataclasses.replace(CONFIG.pioneer, flipper_bit=CONFIG.pioneer.kicker_bit)
