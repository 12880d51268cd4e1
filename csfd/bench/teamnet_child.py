"""The child processes of `csfd bench teamnet` and what parent and children share: a typical
observation, each robot's [teamnet] on loopback, the bare zenoh config of the baselines.

A child is `python -m csfd.bench.teamnet_child SPEC` with a JSON spec; its `mode` says what
it plays: `echo` (a TeamNode answering every observation with a utility report, for the
latency), `team` (a TeamNode publishing obs + util at 10 Hz, for the CPU figures), `idle` (a
TeamNode with its session open and no traffic), `raw_echo` and `raw_team` (the same on bare
zenoh, the baselines). It prints `{"ready": true}` once it runs, and lives as long as its
stdin stays open.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import json
import os
import signal
import sys
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any

import zenoh

from csfd.clock import MonotonicClock
from csfd.config import load_config
from csfd.model.geometry import Point, Pose2D
from csfd.model.reports import UtilityReport
from csfd.model.world import BallEstimate, Observation, ObstacleEstimate, PoseEstimate
from teamnet.config import TeamnetConfig
from teamnet.messages import Header, Message, ObsMessage, encode
from teamnet.node import TeamNode
from teamnet.pki import CA_CERTIFICATE

# Every wait on a child process or a reply: generous for a loaded 2-core machine.
WAIT_S = 10.0
PERIOD_S = 0.1  # the robots' control cycle
ROBOTS = ("goalie", "alpha", "bravo", "charlie")


def observation(robot: str, t: float) -> Observation:
    """A typical observation: pose, ball, three obstacles (one a teammate)."""
    return Observation(
        robot,
        PoseEstimate(Pose2D(-2.13, 1.234, 0.77), 0.05, 0.02, t),
        BallEstimate(Point(1.5, -0.3), 0.4, -0.2, 0.03, t),
        tuple(
            ObstacleEstimate(Point(1.0 + i, 2.0), 0.25, 0.1, t, "alpha" if i == 0 else None)
            for i in range(3)
        ),
        t,
    )


def team_config(
    config_dir: Path, robot: str, listen: list[str], connect: list[str], pki: str | None
) -> TeamnetConfig:
    """The robot's [teamnet] on the given loopback endpoints; with `pki` (a directory made
    by teamnet.pki): mtls + acl over tls/ endpoints, as a secured team runs."""
    base: TeamnetConfig = load_config(config_dir, robot).teamnet
    if pki is None:  # plain tcp + usrpwd (the bench's baseline)
        return dataclasses.replace(
            base,
            listen=tuple(listen),
            connect=tuple(connect),
            multicast_scouting=False,
            tls="off",
            acl=False,
        )

    def tls(endpoints: list[str]) -> tuple[str, ...]:
        return tuple(e.replace("tcp/", "tls/", 1) for e in endpoints)

    return dataclasses.replace(
        base,
        listen=tls(listen),
        connect=tls(connect),
        multicast_scouting=False,
        tls="mtls",
        acl=True,
        tls_root_ca=f"{pki}/{CA_CERTIFICATE}",
        tls_certificate=f"{pki}/{{name}}.crt",
        tls_private_key=f"{pki}/{{name}}.key",
    )


def endpoint(port: int) -> str:
    return f"tcp/127.0.0.1:{port}"


def raw_zenoh_config(listen: list[str], connect: list[str]) -> zenoh.Config:
    """A bare zenoh peer on the given endpoints, multicast off (the baselines)."""
    zc = zenoh.Config()
    zc.insert_json5("mode", '"peer"')
    zc.insert_json5("scouting/multicast/enabled", "false")
    zc.insert_json5("listen/endpoints", json.dumps(listen))
    zc.insert_json5("connect/endpoints", json.dumps(connect))
    return zc


async def _raw_echo(spec: dict[str, Any], stdin: asyncio.StreamReader) -> None:
    with zenoh.open(raw_zenoh_config(spec["listen"], spec["connect"])) as s:
        pong = s.declare_publisher("bench/pong")
        # A benchmark echo: replying from the callback is the fastest path.
        s.declare_subscriber("bench/ping", lambda smp: pong.put(smp.payload))
        print(json.dumps({"ready": True}), flush=True)
        await stdin.read()


async def _raw_team(spec: dict[str, Any], stdin: asyncio.StreamReader) -> None:
    """The team's traffic on bare zenoh: two puts per cycle, a counting callback."""
    payload = encode(ObsMessage(Header("alpha", 0, 1.0), observation("alpha", 1.0)))
    got = [0]
    with zenoh.open(raw_zenoh_config(spec["listen"], spec["connect"])) as s:
        s.declare_subscriber("raw/**", lambda smp: got.append(len(smp.payload.to_bytes())))
        pubs = [s.declare_publisher(f"raw/{spec['robot']}/{k}") for k in ("obs", "util")]
        print(json.dumps({"ready": True}), flush=True)

        async def traffic() -> None:
            while True:
                pubs[0].put(payload)
                pubs[1].put(payload[:100])
                del got[1:]
                await asyncio.sleep(PERIOD_S)

        task = asyncio.create_task(traffic(), name="raw-traffic")
        await stdin.read()
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task


async def _node(spec: dict[str, Any], stdin: asyncio.StreamReader) -> None:
    """A TeamNode of the bench's team: `echo`, `team` or `idle` (see the module doc)."""
    config_dir = Path(spec["config_dir"])
    robot, role = spec["robot"], spec["mode"]
    clock = MonotonicClock()
    cfg = team_config(config_dir, robot, spec["listen"], spec["connect"], spec.get("pki"))
    node = TeamNode.from_config(
        cfg, team=spec["team"], robot=robot, roster=ROBOTS, base_dir=config_dir, clock=clock
    )
    scores = {"active": 0.0, "strategic": -2.0, "support": -3.0}
    util = UtilityReport(robot, scores, "support", None, 0.0)

    def echo(sender: str, msg: Message) -> None:
        if isinstance(msg, ObsMessage):
            u = {**util.utilities, "active": float(msg.header.seq)}
            node.publish_utilities(dataclasses.replace(util, utilities=u))

    async def publish() -> None:  # what the daemon's control cycle does with the node
        while True:
            node.teammates()
            node.publish_observation(observation(robot, clock.now_s()))
            node.publish_utilities(util)
            await asyncio.sleep(PERIOD_S)

    if role == "echo":
        node.add_listener(echo)  # before entering: the node then subscribes with a callback
    async with node, asyncio.TaskGroup() as tg:
        tasks = [tg.create_task(node.run(), name="teamnet")]
        if role == "team":
            tasks.append(tg.create_task(publish(), name="publish"))
        print(json.dumps({"ready": True}), flush=True)
        await stdin.read()
        for t in tasks:
            t.cancel()


async def _child(spec: dict[str, Any]) -> None:
    loop = asyncio.get_running_loop()
    stdin = asyncio.StreamReader()
    await loop.connect_read_pipe(lambda: asyncio.StreamReaderProtocol(stdin), sys.stdin)
    plays = {"raw_echo": _raw_echo, "raw_team": _raw_team}
    await plays.get(spec["mode"], _node)(spec, stdin)


@asynccontextmanager
async def child(spec: dict[str, Any]) -> AsyncIterator[asyncio.subprocess.Process]:
    """A child process playing `spec` (see the module doc), ready; on exit it is ended
    (woken if stopped, its stdin closed, killed if it does not go)."""
    proc = await asyncio.create_subprocess_exec(
        sys.executable,
        "-m",
        "csfd.bench.teamnet_child",
        json.dumps(spec),
        stdin=asyncio.subprocess.PIPE,
        stdout=asyncio.subprocess.PIPE,
    )
    try:
        assert proc.stdout is not None
        async with asyncio.timeout(WAIT_S):
            line = await proc.stdout.readline()
        if not line:
            raise RuntimeError(f"bench child {spec} did not start")
        yield proc
    finally:
        if proc.returncode is None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(proc.pid, signal.SIGCONT)
            assert proc.stdin is not None
            proc.stdin.close()
            try:
                async with asyncio.timeout(WAIT_S):
                    await proc.wait()
            except TimeoutError:
                proc.kill()
                await proc.wait()


if __name__ == "__main__":
    # A child lives as long as the parent keeps its stdin open; Ctrl-C in the terminal reaches
    # the whole process group, and only the parent acts on it (it ends the children).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    asyncio.run(_child(json.loads(sys.argv[1])))
