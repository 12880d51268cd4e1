"""Team network: loopback latency between nodes in two processes, message size, CPU of four
robots at 10 Hz, and how fast a teammate's death or silence is noticed.

Latency: this process's TeamNode publishes an observation, a TeamNode in a child process
answers each one with a `util` message from its receive listener; one-way = RTT / 2, through
both asyncio bridges, msgpack and validation. Baseline in the same run: bare zenoh sessions
with the stack reference's asyncio recipe (callback -> call_soon_threadsafe), same payload.
CPU: four child processes, a full mesh, each publishing obs + util at 10 Hz; the CPU time
each uses (from /proc) over the window, against four idle nodes (sessions open, no traffic)
and four bare zenoh processes with the same traffic (no asyncio bridge, no msgpack).
Detection: a child is SIGKILLed (process death) or SIGSTOPped (silence: the lease decides);
the time until this process's node reports the leave.
Memory bus: the same four nodes on teamnet.membus in virtual time (as a fast match runs
them), each cycle publishing obs + util and reading the team: CPU per robot-cycle.
With --mtls every node's links use mutual TLS and zenoh's access control, as a secured team
runs (throw-away certificates in a temporary directory); the bare baselines stay plain tcp.
The child processes and what they share with this one: csfd.bench.teamnet_child.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import os
import signal
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import zenoh

from csfd.bench.teamnet_child import (
    PERIOD_S,
    ROBOTS,
    WAIT_S,
    child,
    endpoint,
    observation,
    raw_zenoh_config,
    team_config,
)
from csfd.cliargs import add_config_dir, port_number, positive_float, positive_int
from csfd.clock import MonotonicClock, VirtualClock
from csfd.config import load_config
from csfd.model.reports import UtilityReport
from teamnet.config import TeamnetConfig
from teamnet.membus import LinkModel, MemoryNetwork
from teamnet.messages import Header, Message, ObsMessage, UtilMessage, encode
from teamnet.node import PresenceEvent, TeamNode
from teamnet.pki import TeamCA

_PORT_BASE = 27400


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_config_dir(p)
    p.add_argument("--pings", type=positive_int, default=500, help="round trips for the latency")
    # 10 s: the CPU time from /proc has 10 ms ticks, so 0.1 % of a core resolution per node.
    p.add_argument("--cpu-seconds", type=positive_float, default=10.0, help="CPU measuring window")
    p.add_argument("--detections", type=positive_int, default=3, help="repeats of each detection")
    p.add_argument("--port-base", type=port_number, default=_PORT_BASE, help="first loopback port")
    p.add_argument(
        "--mtls",
        action="store_true",
        help="the nodes' links with mutual TLS and access control (throw-away certificates)",
    )


# ---------------------------------------------------------------------------------------------
# Measurements


def _pct(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, int(round(q * (len(s) - 1))))]


def _summary_ms(rtts_s: list[float]) -> dict[str, float]:
    one_way = [r / 2 * 1e3 for r in rtts_s]
    return {
        "one_way_p50_ms": round(statistics.median(one_way), 3),
        "one_way_p99_ms": round(_pct(one_way, 0.99), 3),
        "one_way_max_ms": round(max(one_way), 3),
    }


async def latency_teamnet(args: argparse.Namespace, team: str, port: int) -> dict[str, float]:
    clock = MonotonicClock()
    cfg = team_config(args.config_dir, "alpha", [endpoint(port)], [], args.pki)
    node = TeamNode.from_config(
        cfg, team=team, robot="alpha", roster=ROBOTS, base_dir=args.config_dir, clock=clock
    )
    waiting: dict[int, asyncio.Future[float]] = {}

    def on_util(sender: str, msg: Message) -> None:
        if isinstance(msg, UtilMessage) and sender == "bravo":
            fut = waiting.pop(int(msg.report.utilities.get("active", -1)), None)
            if fut is not None and not fut.done():
                fut.set_result(time.perf_counter())

    node.add_listener(on_util)
    spec = {
        "mode": "echo",
        "robot": "bravo",
        "team": team,
        "listen": [],
        "connect": [endpoint(port)],
    }
    async with node, child({**spec, "config_dir": str(args.config_dir), "pki": args.pki}):
        run = asyncio.create_task(node.run(), name="teamnet")
        rtts: list[float] = []
        loop = asyncio.get_running_loop()
        try:
            seq = 0
            warmup = 50
            while len(rtts) < args.pings:
                fut: asyncio.Future[float] = loop.create_future()
                waiting[seq] = fut
                t0 = time.perf_counter()
                node.publish_observation(observation("alpha", clock.now_s()))
                seq += 1
                try:
                    async with asyncio.timeout(1.0 if seq < warmup else WAIT_S):
                        t1 = await fut
                except TimeoutError:
                    if seq < warmup:
                        continue  # the link is still coming up
                    raise
                if seq > warmup:
                    rtts.append(t1 - t0)
                await asyncio.sleep(0.002)
        finally:
            run.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await run
    return _summary_ms(rtts)


async def latency_raw(args: argparse.Namespace, port: int) -> dict[str, float]:
    payload = encode(ObsMessage(Header("alpha", 0, 1.0), observation("alpha", 1.0)))
    zc = raw_zenoh_config([endpoint(port)], [])
    loop = asyncio.get_running_loop()
    box: list[asyncio.Future[float]] = []

    def resolve(t: float) -> None:
        if box and not box[0].done():
            box[0].set_result(t)

    def on_pong(_s: zenoh.Sample) -> None:
        loop.call_soon_threadsafe(resolve, time.perf_counter())

    session = await asyncio.to_thread(zenoh.open, zc)
    rtts: list[float] = []
    try:
        sub = session.declare_subscriber("bench/pong", on_pong)
        ping = session.declare_publisher("bench/ping")
        spec = {"mode": "raw_echo", "listen": [], "connect": [endpoint(port)]}
        async with child({**spec, "config_dir": str(args.config_dir)}):
            n = 0
            while len(rtts) < args.pings:
                box[:] = [loop.create_future()]
                t0 = time.perf_counter()
                ping.put(payload)
                n += 1
                try:
                    async with asyncio.timeout(1.0 if n < 50 else WAIT_S):
                        t1 = await box[0]
                except TimeoutError:
                    if n < 50:
                        continue
                    raise
                if n > 50:
                    rtts.append(t1 - t0)
                await asyncio.sleep(0.002)
        sub.undeclare()  # type: ignore[no-untyped-call]
    finally:
        await asyncio.to_thread(session.close)
    return _summary_ms(rtts)


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


async def cpu(args: argparse.Namespace, team: str, port0: int, mode: str) -> list[float]:
    eps = [endpoint(port0 + i) for i in range(len(ROBOTS))]
    async with contextlib.AsyncExitStack() as stack:
        procs = []
        for i, robot in enumerate(ROBOTS):
            spec = {
                "mode": mode,
                "robot": robot,
                "team": team,
                "listen": [eps[i]],
                "connect": eps[:i],
                "config_dir": str(args.config_dir),
                "pki": args.pki,
            }
            procs.append(await stack.enter_async_context(child(spec)))
        await asyncio.sleep(1.0)  # let the mesh form and the first messages flow
        t0 = time.perf_counter()
        c0 = [_cpu_s(p.pid) for p in procs]
        await asyncio.sleep(args.cpu_seconds)
        wall = time.perf_counter() - t0
        c1 = [_cpu_s(p.pid) for p in procs]
    return [round((b - a) / wall * 100.0, 2) for a, b in zip(c0, c1, strict=True)]


async def detection(args: argparse.Namespace, team: str, port: int, sig: int) -> list[float]:
    cfg = team_config(args.config_dir, "goalie", [endpoint(port)], [], args.pki)
    node = TeamNode.from_config(
        cfg,
        team=team,
        robot="goalie",
        roster=ROBOTS,
        base_dir=args.config_dir,
        clock=MonotonicClock(),
    )
    times: list[float] = []
    async with node:
        run = asyncio.create_task(node.run(), name="teamnet")
        try:
            for _ in range(args.detections):
                events: asyncio.Queue[PresenceEvent] = node.presence_events()
                spec = {
                    "mode": "team",
                    "robot": "alpha",
                    "team": team,
                    "listen": [],
                    "connect": [endpoint(port)],
                    "config_dir": str(args.config_dir),
                    "pki": args.pki,
                }
                async with child(spec) as proc:
                    async with asyncio.timeout(WAIT_S):
                        while not (await events.get()).joined:
                            pass
                    t0 = time.perf_counter()
                    os.kill(proc.pid, sig)
                    async with asyncio.timeout(WAIT_S):
                        while (await events.get()).joined:
                            pass
                    times.append(time.perf_counter() - t0)
        finally:
            run.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await run
    return [round(t * 1e3, 1) for t in times]


# Cycles of the memory-bus figure: 20 s of virtual time of four robots.
MEMORY_CYCLES = 200


async def memory_bus_cost(config_dir: Path) -> dict[str, float]:
    """CPU per robot-cycle of the node policy on the in-memory bus: encode and publish obs +
    util, take, decode and store the teammates' (5 ms +- 2 ms latency, 5 % loss)."""
    clock = VirtualClock(0.0)
    net = MemoryNetwork(clock, seed=1, link=LinkModel(0.005, 0.002, 0.05))
    cfg: TeamnetConfig = load_config(config_dir, "alpha").teamnet
    team = load_config(config_dir, "alpha").team.name
    scores = {"active": -1.0, "strategic": -2.0, "support": -3.0}
    async with contextlib.AsyncExitStack() as stack:
        nodes = [
            await stack.enter_async_context(
                TeamNode.on_bus(
                    net.bus(cfg.max_message_bytes),
                    cfg,
                    team=team,
                    robot=r,
                    roster=ROBOTS,
                    clock=clock,
                )  # fmt: skip
            )
            for r in ROBOTS
        ]
        t0 = time.process_time()
        for _ in range(MEMORY_CYCLES):
            now = clock.now_s()
            for node in nodes:
                node.teammates()
                node.publish_observation(observation(node.robot, now))
                node.publish_utilities(UtilityReport(node.robot, scores, "support", None, now))
                node.service()
            clock.advance(PERIOD_S)
        cpu_s = time.process_time() - t0
        heard = min(len(n.teammates()) for n in nodes)
    return {
        "us_per_robot_cycle": round(cpu_s / (MEMORY_CYCLES * len(ROBOTS)) * 1e6, 1),
        "teammates_heard_min": heard,
    }


async def _bench(args: argparse.Namespace) -> dict[str, Any]:
    cfg = load_config(args.config_dir, "alpha")
    team = cfg.team.name
    p = args.port_base
    size = len(encode(ObsMessage(Header("charlie", 2**31, 2.6e6), observation("charlie", 2.6e6))))
    ours = await latency_teamnet(args, team, p)
    raw = await latency_raw(args, p + 1)
    busy = await cpu(args, team, p + 10, "team")
    idle = await cpu(args, team, p + 20, "idle")
    bare = await cpu(args, team, p + 40, "raw_team")
    killed = await detection(args, team, p + 30, signal.SIGKILL)
    frozen = await detection(args, team, p + 31, signal.SIGSTOP)
    memory = await memory_bus_cost(args.config_dir)
    return {
        "links": "mtls + acl" if args.pki else "tcp + usrpwd",
        "obs_message_bytes": size,
        "latency_teamnet": ours,
        "latency_bare_zenoh": raw,
        "latency_p99_ratio": round(ours["one_way_p99_ms"] / raw["one_way_p99_ms"], 2),
        "cpu_percent_per_node_4_robots_10hz": busy,
        "cpu_percent_per_node_idle": idle,
        "cpu_percent_per_process_bare_zenoh_same_traffic": bare,
        "cpu_median_ratio_to_idle": round(
            statistics.median(busy) / max(statistics.median(idle), 0.01), 2
        ),
        "cpu_median_ratio_to_bare_zenoh": round(
            statistics.median(busy) / max(statistics.median(bare), 0.01), 2
        ),
        "lease_s": cfg.teamnet.lease_s,
        "detect_kill_ms": killed,
        "detect_freeze_ms": frozen,
        "memory_bus": memory,
    }


def run(args: argparse.Namespace) -> int:
    with tempfile.TemporaryDirectory(prefix="csfd-bench-pki-") as pki:
        args.pki = None
        if args.mtls:
            ca = TeamCA.create(Path(pki), valid_days=1)
            for robot in ROBOTS:
                ca.issue(robot, valid_days=1)
            args.pki = pki
        figures = asyncio.run(_bench(args))
    if args.json:
        print(json.dumps(figures))
        return 0
    lt, lr = figures["latency_teamnet"], figures["latency_bare_zenoh"]
    print(f"links: {figures['links']} (the bare zenoh baselines: plain tcp)")
    print(f"obs message: {figures['obs_message_bytes']} bytes (target <= 300)")
    print(
        f"one-way latency teamnet: p50 {lt['one_way_p50_ms']} ms, p99 {lt['one_way_p99_ms']} ms "
        f"(target p99 <= 5 ms); bare zenoh: p50 {lr['one_way_p50_ms']} ms, "
        f"p99 {lr['one_way_p99_ms']} ms; p99 ratio {figures['latency_p99_ratio']}"
    )
    print(
        f"CPU per node, 4 robots at 10 Hz: {figures['cpu_percent_per_node_4_robots_10hz']} % "
        f"(target < 2 %); idle nodes: {figures['cpu_percent_per_node_idle']} %; "
        "bare zenoh, same traffic: "
        f"{figures['cpu_percent_per_process_bare_zenoh_same_traffic']} %; median ratios "
        f"{figures['cpu_median_ratio_to_idle']} (to idle), "
        f"{figures['cpu_median_ratio_to_bare_zenoh']} (to bare zenoh)"
    )
    print(
        f"leave detected after SIGKILL: {figures['detect_kill_ms']} ms (target < 1000); "
        f"after SIGSTOP (lease {figures['lease_s']} s): {figures['detect_freeze_ms']} ms "
        "(target < 2000)"
    )
    mem = figures["memory_bus"]
    print(f"memory bus (virtual time, 4 robots): {mem['us_per_robot_cycle']} us of CPU per "
          "robot-cycle (publish obs + util, read the team)")  # fmt: skip
    return 0
