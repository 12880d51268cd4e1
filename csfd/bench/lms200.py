"""LMS200: decode time per scan, and the scan rate end to end over a real pty.

1. Decode: a 732-byte B0h telegram (361 values, 180 deg / 0.5 deg, mm) through the framer
   (resync, CRC) and decode_scan (unit bits, error codes to NaN, flags), median per scan;
   baseline: the listing's byte-loop CRC and a plain per-value Python loop over the bytes
   (what Player's driver does: 13-bit mask, no error codes, no flags), in the same run.
2. End to end: the simulated LMS200 on a pseudo-terminal, the client over pyserial-asyncio from
   probing to 500 kbaud continuous output, for --seconds; scans received, scan rate from the
   stamps, and scans lost (the simulator's real-time scan indices must be consecutive).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import dataclasses
import json
import time
import tomllib
from typing import Any

import numpy as np

from csfd.bench import median_us
from csfd.cliargs import positive_float, positive_int
from csfd.config import DEFAULT_CONFIG_DIR, build_section
from csfd.sim.device_hosts import PtyHost
from drivers.lms200 import codec
from drivers.lms200.client import Lms200Client
from drivers.lms200.config import LaserConfig
from drivers.lms200.framer import Framer
from drivers.lms200.scan import decode_scan
from drivers.lms200.sim import FixedRanges, SimulatedLms200

# The end-to-end run waits at most this long beyond --seconds for the client to start.
_START_TIMEOUT_S = 10.0


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--repeat", type=positive_int, default=2000, help="decode repetitions (default 2000)"
    )
    p.add_argument(
        "--seconds",
        type=positive_float,
        default=5.0,
        help="end-to-end streaming time (default 5 s)",
    )


def _telegram() -> bytes:
    rng = np.random.default_rng(0)
    ranges = rng.uniform(0.2, 9.0, 361)  # some beyond 8.18 m: error codes
    words = codec.encode_ranges(ranges, codec.Units.MM, codec.MeasuringMode.MM8_FIELDS_DAZZLE)
    values = codec.MeasuredValues(tuple(words.tolist()), codec.Units.MM)
    return codec.reply(codec.Response.VALUES, values.to_data()).to_bytes()


def _baseline_decode(raw: bytes) -> list[float]:
    if codec.crc16_reference(raw[:-2]) != raw[-2] | raw[-1] << 8:
        raise ValueError("CRC")
    n = (raw[5] | raw[6] << 8) & 0x3FFF
    out = []
    for i in range(n):
        v = raw[7 + 2 * i] | raw[8 + 2 * i] << 8
        out.append((v & 0x1FFF) / 1000.0)
    return out


def bench_decode(repeat: int) -> dict[str, float]:
    raw = _telegram()
    framer = Framer(from_device=True)
    mode = codec.MeasuringMode.MM8_FIELDS_DAZZLE

    def ours() -> None:
        (t,) = framer.feed(raw)
        assert isinstance(t, codec.Telegram)
        decode_scan(t, mode, 0.0, 1)

    def crc_only() -> None:
        codec.crc16(raw[:-2])

    def crc_loop() -> None:
        codec.crc16_reference(raw[:-2])

    telegram = codec.Telegram.from_bytes(raw)
    return {
        "framer_crc_decode_us": median_us(ours, repeat),
        "crc_us": median_us(crc_only, repeat),
        "crc_byte_loop_us": median_us(crc_loop, repeat),
        "decode_only_us": median_us(lambda: decode_scan(telegram, mode, 0.0, 1), repeat),
        "baseline_loop_us": median_us(lambda: _baseline_decode(raw), repeat),
    }


async def bench_end_to_end(seconds: float) -> dict[str, Any]:
    path = DEFAULT_CONFIG_DIR / "defaults.toml"
    laser: LaserConfig = build_section(
        LaserConfig, tomllib.loads(path.read_text())["laser"], str(path)
    )
    sim = SimulatedLms200(FixedRanges(3.0))
    raw = bytearray(sim.config.raw)
    raw[codec.CONFIG_OFFSET_AVAILABILITY] |= codec.AVAILABILITY_REALTIME_INDICES
    sim.config = dataclasses.replace(sim.config, raw=bytes(raw))
    async with PtyHost(sim) as host:
        client = Lms200Client(laser, url=host.port_url)
        sim_task = asyncio.create_task(sim.run(), name="sim-lms200")
        client_task = asyncio.create_task(client.run(), name="lms200")
        indices: list[int] = []
        stamps: list[float] = []
        t_start = time.monotonic()
        try:
            async with asyncio.timeout(seconds + _START_TIMEOUT_S):
                await client.wait_streaming()
                t_init = time.monotonic() - t_start
                end = time.monotonic() + seconds
                async for scan in client.scans():
                    indices.append(scan.device_scan_index or 0)
                    stamps.append(scan.stamp_s)
                    if time.monotonic() >= end:
                        break
        finally:
            client_task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await client_task
            sim_task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await sim_task
    lost = sum(((b - a) % 256) - 1 for a, b in zip(indices, indices[1:], strict=False))
    rate = (len(stamps) - 1) / (stamps[-1] - stamps[0]) if len(stamps) > 1 else 0.0
    return {
        "init_s": round(t_init, 3),
        "scans": len(stamps),
        "scan_rate_hz": round(rate, 3),
        "scans_lost": lost,
        "sim_scans_sent": sim.counters.scans_sent,
        "crc_errors": client.status()["framer"]["crc_errors"],
        "baud": laser.baud,
        # Where a lost scan went: the consumer queue, the pty buffer, or the simulator's line.
        "dropped_slow_consumer": client.counters["scans_dropped_slow_consumer"],
        "partials_abandoned": client.counters["partials_abandoned"],
        "stalls": client.counters["stalls"],
        "pty_bytes_dropped": host.bytes_dropped_out,
        "sim_lost_line_busy": sim.counters.scans_lost_line_busy,
    }


def run(args: argparse.Namespace) -> int:
    decode = bench_decode(args.repeat)
    decode["ratio_ours_to_baseline"] = decode["framer_crc_decode_us"] / decode["baseline_loop_us"]
    e2e = asyncio.run(bench_end_to_end(args.seconds))
    if args.json:
        print(json.dumps({"decode": decode, "end_to_end": e2e}))
        return 0
    print(f"decode of one 732-byte B0h (361 values), median of {args.repeat}:")
    print(f"  framer + CRC + decode_scan   {decode['framer_crc_decode_us']:8.1f} us")
    print(f"    of which the SICK CRC16    {decode['crc_us']:8.1f} us (numpy, GF(2)-linear)")
    print(f"    (the listing's byte loop   {decode['crc_byte_loop_us']:8.1f} us)")
    print(f"    decode_scan alone          {decode['decode_only_us']:8.1f} us")
    print(f"  baseline: CRC + value loop   {decode['baseline_loop_us']:8.1f} us (Player-style)")
    print(f"  ratio ours / baseline        {decode['ratio_ours_to_baseline']:8.2f}")
    print(f"end to end over a pty at {e2e['baud']} baud for {args.seconds:g} s:")
    print(f"  initialisation               {e2e['init_s']:8.3f} s (probe, baud switch, 20 24h)")
    print(
        f"  scans {e2e['scans']}, rate {e2e['scan_rate_hz']:.2f} scans/s (real LMS200: 37.5), "
        f"lost {e2e['scans_lost']}, CRC errors {e2e['crc_errors']}"
    )
    print(
        f"  losses: slow consumer {e2e['dropped_slow_consumer']}, pty buffer "
        f"{e2e['pty_bytes_dropped']} bytes, abandoned partials {e2e['partials_abandoned']}, "
        f"stalls {e2e['stalls']}, simulator line busy {e2e['sim_lost_line_busy']}"
    )
    return 0
