"""P2OS: SIP decode rate of the codec, and connect time against the simulator over a real pty.

1. Decode: a standard SIP with four sonar readings (41 bytes on the wire, what a P2-DX sends
   every 100 ms) through the framer (header scan, count check, checksum), decode_sip and the
   conversion to Odometry (counter unwrapping, SI units); median per SIP, and the rate.
   Baseline in the same run: a plain Player-style parse (byte loop checksum, hand-indexed
   fields, no framer) of the same bytes.
2. Stream: 2000 such SIPs fed in 64-byte chunks (as pyserial-asyncio hands them over); SIPs/s.
3. Connect: the simulated Pioneer on a pseudo-terminal, the real client over pyserial-asyncio:
   time from `run()` to connected (open, SYNC0-2, OPEN, first SIP, limits, ENABLE seen in a SIP),
   median of --connects runs; also once against a robot left OPEN (CLOSE, wait, resync).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import statistics
import time
import tomllib

from csfd.bench import median_us
from csfd.cliargs import positive_int
from csfd.config import DEFAULT_CONFIG_DIR, build_section
from csfd.sim.device_hosts import PtyHost
from drivers.p2os import codec
from drivers.p2os.client import PioneerClient, odometry_from_sip
from drivers.p2os.codec import Odometer, RawSip
from drivers.p2os.config import PioneerConfig
from drivers.p2os.framer import Framer
from drivers.p2os.models import params_for
from drivers.p2os.sim import FreeBody, PioneerSim, PioneerSimSettings

# One connect against the simulator takes well under a second; this bounds a broken run.
_CONNECT_TIMEOUT_S = 10.0


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--repeat", type=positive_int, default=5000, help="decode repetitions (default 5000)"
    )
    p.add_argument("--connects", type=positive_int, default=5, help="connect runs (default 5)")


def _sip() -> bytes:
    sip = RawSip(
        0x33, 1000, 500, 1024, 100, 120, 125, 0, 1024, 1, 0,
        ((0, 2000), (1, 1800), (2, 5000), (3, 700)), 5, 0, 0, 0xFF, 0,
    )  # fmt: skip
    return codec.encode_packet(codec.encode_sip(sip))


def _baseline(raw: bytes) -> tuple[float, float, float]:
    """Player-style: checksum byte loop, fields indexed by hand."""
    body = raw[3:-2]
    c = 0
    i = 0
    while i + 1 < len(body):
        c = (c + (body[i] << 8 | body[i + 1])) & 0xFFFF
        i += 2
    if i < len(body):
        c ^= body[i]
    if c != (raw[-2] << 8 | raw[-1]):
        raise ValueError("checksum")
    x = (body[1] | body[2] << 8) & 0x7FFF
    y = (body[3] | body[4] << 8) & 0x7FFF
    th = body[5] | body[6] << 8
    if th >= 0x8000:
        th -= 0x10000
    return x * 0.84, y * 0.84, th * 0.001534


def bench_decode(repeat: int) -> dict[str, float]:
    raw = _sip()
    params = params_for("p2dx")
    framer = Framer()
    odo = Odometer(params)

    def ours() -> None:
        (body,) = framer.feed(raw)
        odometry_from_sip(codec.decode_sip(body), params, odo, 0.0, 1)

    ours_us = median_us(ours, repeat)
    base_us = median_us(lambda: _baseline(raw), repeat)
    stream = raw * 2000
    f2, o2 = Framer(), Odometer(params)
    t0 = time.perf_counter()
    n = 0
    for i in range(0, len(stream), 64):
        for body in f2.feed(stream[i : i + 64]):
            odometry_from_sip(codec.decode_sip(body), params, o2, 0.0, n)
            n += 1
    stream_s = time.perf_counter() - t0
    assert n == 2000
    return {
        "sip_bytes": float(len(raw)),
        "decode_us": ours_us,
        "decode_sips_per_s": 1e6 / ours_us,
        "baseline_us": base_us,
        "ratio_vs_baseline": ours_us / base_us,
        "stream_sips_per_s": n / stream_s,
        "sips_per_s_needed": 10.0,
    }


def _config() -> PioneerConfig:
    path = DEFAULT_CONFIG_DIR / "defaults.toml"
    data = tomllib.loads(path.read_text())["pioneer"]
    cfg: PioneerConfig = build_section(PioneerConfig, data, str(path))
    return cfg


async def _connect_once(start_open: bool) -> tuple[float, int]:
    sim = PioneerSim(FreeBody(), PioneerSimSettings(start_open=start_open))
    async with PtyHost(sim) as host, asyncio.TaskGroup() as tg:
        client = PioneerClient(_config(), port=host.port_url)
        sim_task = tg.create_task(sim.run(), name="sim-pioneer")
        t0 = time.perf_counter()
        run = tg.create_task(client.run(), name="pioneer")
        await client.wait_connected(_CONNECT_TIMEOUT_S)
        elapsed = time.perf_counter() - t0
        resyncs = client.status()["resyncs"]
        run.cancel()
        await asyncio.wait([run])
        sim_task.cancel()
    return elapsed, int(resyncs)


async def bench_connect(n: int) -> dict[str, float]:
    times = [(await _connect_once(False))[0] for _ in range(n)]
    left_open, resyncs = await _connect_once(True)
    return {
        "connect_median_s": statistics.median(times),
        "connect_max_s": max(times),
        "connect_left_open_s": left_open,
        "left_open_resyncs": float(resyncs),
    }


def run(args: argparse.Namespace) -> int:
    figures: dict[str, float] = {}
    figures.update(bench_decode(args.repeat))
    figures.update(asyncio.run(bench_connect(args.connects)))
    if args.json:
        print(json.dumps(figures))
    else:
        f = figures
        print(
            f"SIP decode ({f['sip_bytes']:.0f} bytes, framer + checksum + decode + odometry): "
            f"median {f['decode_us']:.1f} us = {f['decode_sips_per_s']:.0f} SIPs/s; "
            f"baseline (hand parse) {f['baseline_us']:.1f} us; ratio {f['ratio_vs_baseline']:.2f}"
        )
        print(f"stream of 2000 SIPs in 64-byte chunks: {f['stream_sips_per_s']:.0f} SIPs/s")
        print(
            f"connect over a pty: median {f['connect_median_s'] * 1e3:.0f} ms "
            f"(max {f['connect_max_s'] * 1e3:.0f} ms); robot left open: "
            f"{f['connect_left_open_s'] * 1e3:.0f} ms with {f['left_open_resyncs']:.0f} resync"
        )
    return 0
