"""No echoes over real zenoh sessions on loopback: a robot that sees the ball publishes it,
a teammate that does not still knows it from that message, and publishes no ball of its
own; the covariances arrive as sent."""

from __future__ import annotations

import pytest

from csfd.clock import MonotonicClock
from csfd.model.geometry import Point, Pose2D
from csfd.model.sensing import BallSighting
from csfd.model.world import PoseEstimate, TeammateState
from csfd.modeling import ball, world
from teamnet.node import TeamNode
from tests.teamnet.helpers import free_port, loopback, make_node, net_config, running, wait_until

ALPHA = PoseEstimate(Pose2D(-1.0, 0.0, 0.0), 0.02, 0.01, 0.0)
BRAVO = PoseEstimate(Pose2D(-3.0, 1.5, -1.0), 0.03, 0.02, 0.0)


def _stamped(p: PoseEstimate, t: float) -> PoseEstimate:
    return PoseEstimate(p.pose, p.sigma_xy_m, p.sigma_theta_rad, t)


def _heard(node: TeamNode, mate: str) -> bool:
    m = node.teammates().get(mate)
    return m is not None and m.observation is not None


async def test_a_robot_blind_to_the_ball_knows_it_and_publishes_none() -> None:
    port = free_port()
    clock = MonotonicClock()
    a_cfg = net_config([loopback(port)])
    b_cfg = net_config([loopback(free_port())], [loopback(port)])
    async with (
        running(make_node("alpha", a_cfg, clock)) as a,
        running(make_node("bravo", b_cfg, clock)) as b,
    ):
        alpha_track, bravo_track = ball.BallTrack(), ball.BallTrack()
        published: list[tuple[float, ...]] = []

        def alpha_cycle() -> None:
            nonlocal alpha_track
            t = clock.now_s()
            pose = _stamped(ALPHA, t)  # alpha sees the ball 1.5 m ahead
            alpha_track, _ = ball.step(alpha_track, [BallSighting(Point(1.5, 0.2), 1.5, t)],
                                       pose, t)  # fmt: skip
            obs = world.own_observation("alpha", pose, alpha_track, [], t)
            if obs.ball is not None:
                published.append(obs.ball.covariance)
            a.publish_observation(obs)

        def bravo_cycle() -> bool:
            nonlocal bravo_track
            t = clock.now_s()
            pose = _stamped(BRAVO, t)
            bravo_track, own = ball.step(bravo_track, [], pose, t)  # bravo sees nothing
            b.publish_observation(world.own_observation("bravo", pose, bravo_track, [], t))
            alpha_cycle()
            mates = b.teammates()
            reports = [m.observation for m in mates.values() if m.observation is not None]
            states = [TeammateState(r.robot, r.pose, None, False, r.stamp_s) for r in reports]
            model, _ = world.step("bravo", pose, own, states, [], t, reports=reports)
            return model.ball is not None and _heard(a, "bravo")

        await wait_until(bravo_cycle)
        t = clock.now_s()
        model, view = world.step(
            "bravo", _stamped(BRAVO, t), None, [], [], t,
            reports=[m.observation for m in b.teammates().values() if m.observation is not None],
        )  # fmt: skip
        # Bravo knows the ball from alpha, where alpha saw it ...
        assert model.ball is not None
        assert model.ball.position.distance_to(Point(0.5, 0.2)) < 0.05
        assert view.ball is not None
        assert view.ball.used == ("alpha",)
        # ... and what alpha hears from bravo carries no ball: nothing echoes back.
        heard = a.teammates()["bravo"].observation
        assert heard is not None
        assert heard.ball is None

        # Alpha's ball went over the wire with its covariance (float32): one alpha sent.
        def arrived_as_sent() -> bool:
            alpha_cycle()
            obs = b.teammates()["alpha"].observation
            got = None if obs is None or obs.ball is None else obs.ball.covariance
            return got is not None and any(got == pytest.approx(c, rel=1e-5) for c in published)

        await wait_until(arrived_as_sent)
        alpha_obs = b.teammates()["alpha"].observation
        assert alpha_obs is not None
        assert alpha_obs.pose.covariance_3x3 == pytest.approx(ALPHA.covariance_3x3, rel=1e-5)
