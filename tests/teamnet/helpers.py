"""Shared pieces of the teamnet tests: loopback configs, synthetic data, bounded waits."""

from __future__ import annotations

import asyncio
import dataclasses
import shutil
import socket
from collections.abc import AsyncIterator, Callable, Sequence
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any

import pytest
import zenoh

from csfd.clock import MonotonicClock
from csfd.config import load_config
from csfd.model.geometry import Point, Pose2D
from csfd.model.world import BallEstimate, Observation, ObstacleEstimate, PoseEstimate
from teamnet import keys
from teamnet.config import TeamnetConfig
from teamnet.messages import Header, ObsMessage, encode
from teamnet.node import Clock, TeamNode
from tests.conftest import CLI_STEP_S, ETC, csfd_spawned

TEAM = "csf"
ROSTER = ("goalie", "alpha", "bravo", "charlie")
# Every wait on another session or process in these tests is bounded by this: long enough
# for a loaded 2-core machine, short enough that a hang fails the test quickly.
WAIT_S = 10.0


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def loopback(port: int) -> str:
    return f"tcp/127.0.0.1:{port}"


def base_config() -> TeamnetConfig:
    """The shipped [teamnet] on plain tcp with user/password (the node's own tests; the
    shipped mtls + acl is tested in test_security.py)."""
    cfg: TeamnetConfig = load_config(ETC, "alpha").teamnet
    return dataclasses.replace(cfg, listen=(), connect=(), tls="off", acl=False)


def plain_etc(tmp_path: Path) -> Path:
    """A copy of etc/ whose team runs plain tcp with user/password (for tools pointed at
    tcp/ endpoints in these tests)."""
    etc = tmp_path / "plain-etc"
    shutil.copytree(ETC, etc)
    with (etc / "team.toml").open("a") as f:
        f.write('\n[teamnet]\ntls = "off"\nacl = false\nlisten = ["tcp/0.0.0.0:7447"]\n')
    for robot_file in (etc / "robots").glob("*.toml"):
        robot_file.write_text(robot_file.read_text().replace('"tls/', '"tcp/'))
    return etc


def net_config(listen: Sequence[str], connect: Sequence[str] = (), **changes: Any) -> TeamnetConfig:
    """The repository's [teamnet] section on loopback, multicast off, explicit endpoints."""
    return dataclasses.replace(
        base_config(),
        listen=tuple(listen),
        connect=tuple(connect),
        multicast_scouting=False,
        **changes,
    )


def observation(robot: str, t: float, x_m: float = 0.0) -> Observation:
    return Observation(
        robot,
        PoseEstimate(Pose2D(x_m, 1.0, 0.5), 0.05, 0.02, t),
        BallEstimate(Point(2.0, -1.0), 0.5, 0.0, 0.1, t),
        (ObstacleEstimate(Point(3.0, 0.0), 0.25, 0.1, t, None),),
        t,
    )


async def wait_until(pred: Callable[[], bool], timeout_s: float = WAIT_S) -> None:
    """Poll `pred` every 10 ms until it holds; TimeoutError after `timeout_s`.

    Polling (not an Event): the predicates also publish, to cover the first messages that
    go out before the other side's subscription has arrived."""
    async with asyncio.timeout(timeout_s):
        while not pred():  # noqa: ASYNC110
            await asyncio.sleep(0.01)


ETC_DIR: Path = ETC


def make_node(robot: str, cfg: TeamnetConfig, clock: Clock | None = None, **kw: Any) -> TeamNode:
    """A node of the test team (etc/ of the repository), on the monotonic clock unless told."""
    return TeamNode.from_config(
        cfg,
        team=TEAM,
        robot=robot,
        roster=ROSTER,
        base_dir=ETC_DIR,
        clock=clock or MonotonicClock(),
        **kw,
    )


@asynccontextmanager
async def running(node: TeamNode) -> AsyncIterator[TeamNode]:
    """The node open and its `run()` going; on exit, run() must end by our cancel only."""
    async with node:
        task = asyncio.create_task(node.run(), name=f"teamnet-{node.robot}")
        try:
            yield node
        finally:
            task.cancel()
            with pytest.raises(asyncio.CancelledError):
                await task


@asynccontextmanager
async def session(zc: zenoh.Config) -> AsyncIterator[zenoh.Session]:
    """A bare zenoh session (to play an outsider or a misbehaving sender)."""
    s = await asyncio.to_thread(zenoh.open, zc)
    try:
        yield s
    finally:
        await asyncio.to_thread(s.close)


async def reads_the_team(reader: zenoh.Session, node: TeamNode, t: float) -> None:
    """Returns once `reader`, subscribed to the team's whole key space (with acl a reader may
    subscribe inside it only), hears `node`'s observation; `node` publishes it until then."""
    heard: list[str] = []
    sub = reader.declare_subscriber(f"csf/{TEAM}/**", lambda s: heard.append(str(s.key_expr)))
    own_key = keys.topic_key(TEAM, node.robot, "obs")
    try:

        def reads() -> bool:
            node.publish_observation(observation(node.robot, t))
            return own_key in heard

        await wait_until(reads)
    finally:
        sub.undeclare()  # type: ignore[no-untyped-call]


async def status_barrier(outsider: zenoh.Session, robot: str) -> list[zenoh.Sample | None]:
    """A query of `robot`'s status after the puts `outsider` made before it, on the same link:
    the robot answers it from its event loop after taking in all data that came before (so
    the puts would have been counted). The replies' samples (None for an error reply)."""
    status_key = keys.topic_key(TEAM, robot, "status")
    return await asyncio.to_thread(lambda: [r.ok for r in outsider.get(status_key, timeout=WAIT_S)])


def obs_bytes(sender: str, seq: int, x_m: float, t: float = 10.0) -> bytes:
    """An encoded observation message, as a raw session would put it."""
    return encode(ObsMessage(Header(sender, seq, t), observation(sender, t, x_m=x_m)))


async def put_until_linked(raw: zenoh.Session, sender: str, nodes: Sequence[TeamNode]) -> int:
    """Put `sender`'s observations from a raw session until every node lists it as a
    teammate; returns the last sequence number used."""
    seq = 0

    def linked() -> bool:
        nonlocal seq
        seq += 1
        raw.put(keys.topic_key(TEAM, sender, "obs"), obs_bytes(sender, seq, 0.5))
        return all(sender in n.teammates() for n in nodes)

    await wait_until(linked)
    return seq


def pose_x_arrived(nodes: Sequence[TeamNode], sender: str, x_m: float) -> Callable[[], bool]:
    """Whether every node holds an observation from `sender` at `x_m`."""

    def arrived() -> bool:
        views = [n.teammates().get(sender) for n in nodes]
        return all(
            v is not None and v.observation is not None and v.observation.pose.pose.x_m == x_m
            for v in views
        )

    return arrived


# How often the test robots of the `csfd team watch` tests publish (the watch's window: 1 s).
PUBLISH_PERIOD_S = 0.1


async def publish_forever(
    node: TeamNode, clock: Clock, x_m: float, also: Callable[[], None] | None = None
) -> None:
    """The node's observation at `x_m` (and `also()`) every PUBLISH_PERIOD_S, until cancelled."""
    while True:
        node.publish_observation(observation(node.robot, clock.now_s(), x_m=x_m))
        if also is not None:
            also()
        await asyncio.sleep(PUBLISH_PERIOD_S)


async def team_watch_once(
    tmp_path: Path, endpoints: Sequence[str], tasks: Sequence[asyncio.Task[Any]], *extra: str
) -> tuple[int | None, bytes, bytes]:
    """`csfd team watch --once --seconds 1 --json` linked to `endpoints` (multicast off, the
    plain-tcp etc/) while `tasks` run; they are cancelled after it. Its exit code, stdout and
    stderr."""
    connect = [arg for e in endpoints for arg in ("--connect", e)]
    try:
        async with csfd_spawned(
            "team", "watch", "--config-dir", str(plain_etc(tmp_path)), *connect,
            "--no-multicast", "--once", "--seconds", "1.0", "--json", *extra,
        ) as proc:  # fmt: skip
            async with asyncio.timeout(CLI_STEP_S):
                out, err = await proc.communicate()
    finally:
        for t in tasks:
            t.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
    return proc.returncode, out, err
