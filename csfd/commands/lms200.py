"""The LMS200 kinds of `csfd device` and `csfd sim-device` (registered by those commands).

    csfd sim-device lms200 --pty                        # prints the device path to open
    csfd sim-device lms200 --tcp 8102 --power-cycle-every 5,0.5 --status-every 1 --json
    csfd device lms200 --port /dev/csf-lms200 --scans 10 --json
    csfd device lms200 --port /tmp/csfd-pty-x/tty --scans 1 --plot scan.png

`csfd device lms200` brings the laser up through the same client the daemon uses (probing the
baud rate, switching to `[laser] baud`, setting variant and units, continuous output), prints
its type and status, then one line per scan (JSON with --json: ranges in metres, null for no
return). On exit (--scans N, --for S, Ctrl-C or SIGTERM) it stops the output and puts the laser
back at 9600 baud. The simulator stands on the robot's `[robot] sim_start` in a World built
from `[field]` and ray-casts it from the laser's `[laser] mount`.
"""

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from csfd.cli import EXIT_FAILURE, add_config_dir
from csfd.commands.device import talk
from csfd.config import load_config
from csfd.errors import UsageError
from csfd.model.geometry import Pose2D
from csfd.sim.lms200 import SimulatedLms200Device
from csfd.sim.world import World
from drivers.lms200.client import Lms200Client
from drivers.lms200.codec import BAUD_RATES, Variant
from drivers.lms200.config import LaserConfig
from drivers.lms200.scan import Scan
from drivers.transport import PortUrlError, parse_port_url

# Bringing the laser up takes a fraction of a second against the simulator; a real LMS200 may
# need a probe round at each of four rates (up to 3 s per mode change) and, just powered, up to
# 60 s before it answers at all (protocols.md 6.1). 30 s covers a laser that is already on.
CONNECT_TIMEOUT_S = 30.0


# -- csfd device lms200 ---------------------------------------------------------------------


def add_device(kinds: argparse._SubParsersAction[Any]) -> None:
    p = kinds.add_parser("lms200", help="the SICK LMS200 laser")
    p.add_argument("--port", help="device path, serial://PATH or socket://HOST:PORT "
                   "(default: [laser] port of --robot)")  # fmt: skip
    p.add_argument("--robot", default="alpha", help="whose [laser] config (default alpha)")
    add_config_dir(p)
    p.add_argument("--baud", type=int, choices=BAUD_RATES, help="override [laser] baud")
    p.add_argument("--variant", type=_variant, metavar="ANGLE/RES", help="e.g. 180/0.5, 100/0.25")
    p.add_argument("--scans", type=int, metavar="N", help="stop after N scans")
    p.add_argument("--for", dest="for_s", type=float, metavar="S", help="stop after S seconds")
    p.add_argument("--json", action="store_true", help="JSON lines")
    p.add_argument("--plot", type=Path, metavar="FILE.png", help="draw the last scan")
    p.add_argument(
        "--connect-timeout", type=float, default=CONNECT_TIMEOUT_S, metavar="S", help="give up"
    )
    p.set_defaults(handler=_device)


def _variant(text: str) -> Variant:
    try:
        angle, res = text.split("/")
        v = Variant(int(angle), round(float(res) * 100))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected ANGLE/RES such as 180/0.5, got {text!r}"
        ) from None
    if not v.valid:
        raise argparse.ArgumentTypeError(
            f"{text}: the LMS200 has 180/1, 180/0.5, 100/1, 100/0.5 and 100/0.25"
        )
    return v


def _device(args: argparse.Namespace) -> int:
    config = load_config(args.config_dir, args.robot)
    laser = config.laser
    changes: dict[str, Any] = {}
    if args.port is not None:
        changes["port"] = args.port
    if args.baud is not None:
        changes["baud"] = args.baud
    if args.variant is not None:
        changes["angle_deg"] = args.variant.angle_deg
        changes["resolution_cdeg"] = args.variant.resolution_cdeg
    laser = dataclasses.replace(laser, **changes)
    if not laser.port:
        raise UsageError(f"--port: no [laser] port configured for robot {args.robot!r}")
    try:
        parse_port_url(laser.port)
    except PortUrlError as e:
        raise UsageError(f"--port: {e}") from None
    for name in ("for_s", "connect_timeout"):
        v = getattr(args, name)
        if v is not None and v <= 0:
            raise UsageError(f"--{name.replace('_s', '').replace('_', '-')} must be positive")
    if args.scans is not None and args.scans <= 0:
        raise UsageError("--scans must be positive")
    client = Lms200Client(laser)
    last: list[Scan] = []
    code = asyncio.run(talk(_session(client, args, last)))
    if args.plot is not None and last:
        _plot(last[-1], args.plot, laser.port)
    return code


def scan_record(scan: Scan) -> dict[str, Any]:
    """A scan as JSON-able data: ranges in metres rounded to the millimetre, null = no return."""
    ranges = [None if math.isnan(r) else round(r, 3) for r in scan.range_m.tolist()]
    return {
        "stamp_s": round(scan.stamp_s, 6),
        "scan_counter": scan.scan_counter,
        "angle_min_rad": float(scan.angle_rad[0]),
        "angle_step_rad": float(scan.angle_rad[1] - scan.angle_rad[0]),
        "units": scan.units.name.lower(),
        "status": scan.status,
        "valid": scan.valid_count,
        "range_m": ranges,
        "flags": scan.flags.tolist() if scan.flags.any() else [],
    }


def _human(scan: Scan) -> str:
    r = scan.range_m
    valid = ~np.isnan(r)
    if valid.any():
        i = int(np.nanargmin(r))
        near = f"nearest {r[i]:.3f} m at {math.degrees(scan.angle_rad[i]):+.1f} deg"
        median = f"median {float(np.nanmedian(r)):.3f} m"
    else:
        near, median = "no returns", ""
    return (
        f"#{scan.scan_counter:5d} t={scan.stamp_s:.3f} valid={int(valid.sum())}/{len(r)} "
        f"{near} {median}"
    )


def _out(args: argparse.Namespace, record: dict[str, Any], human: str) -> None:
    print(json.dumps(record) if args.json else human, flush=True)


async def _session(client: Lms200Client, args: argparse.Namespace, last: list[Scan]) -> int:
    loop = asyncio.get_running_loop()
    async with asyncio.TaskGroup() as tg:
        run = tg.create_task(client.run(), name="lms200")
        try:
            async with asyncio.timeout(args.connect_timeout):
                await client.wait_streaming()
        except TimeoutError:
            print(
                f"csfd: error: no LMS200 streaming on {client.url} within "
                f"{args.connect_timeout:g} s ({client.last_error or client.state.value})",
                file=sys.stderr,
            )
            run.cancel()
            return EXIT_FAILURE
        info = client.info
        assert info is not None
        device = info.as_dict()
        _out(
            args,
            {"device": device, "port": client.url},
            f"{device['type']} ({device['software_version']}) on {client.url}: found at "
            f"{device['found_baud']} baud, now {device['baud']}, {device['angle_deg']} deg / "
            f"{device['resolution_cdeg'] / 100:g} deg, {device['units']}, "
            f"mode {device['operating_mode']:02X}h, status {device['status']}",
        )
        deadline = None if args.for_s is None else loop.time() + args.for_s
        n = 0
        try:
            async with asyncio.timeout_at(deadline):
                async for scan in client.scans():
                    n += 1
                    last[:] = [scan]
                    _out(args, {"scan": scan_record(scan)}, _human(scan))
                    if args.scans is not None and n >= args.scans:
                        break
        except TimeoutError:
            pass
        status = client.status()
        _out(
            args,
            {"status": status},
            "scans={scans} rate={scan_rate_hz} Hz crc_errors={crc} dropped_bytes={dropped} "
            "stalls={stalls} power_cycles={power_cycles_detected} "
            "reconnects={disconnects}".format(
                crc=status["framer"]["crc_errors"],
                dropped=status["framer"]["dropped_bytes"],
                **status,
            ),
        )
        run.cancel()
    return 0


def _plot(scan: Scan, file: Path, port: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = ~np.isnan(scan.range_m)
    x = scan.range_m[ok] * np.cos(scan.angle_rad[ok])
    y = scan.range_m[ok] * np.sin(scan.angle_rad[ok])
    fig, ax = plt.subplots(figsize=(7, 5))
    ax.plot(x, y, ".", ms=2.5, label=f"{int(ok.sum())} returns")
    ax.plot([0], [0], "^", color="C3", label="laser (x forward)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m, laser frame)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"LMS200 scan #{scan.scan_counter}, {port}")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower right")
    fig.savefig(file, dpi=100, bbox_inches="tight")
    plt.close(fig)


# -- csfd sim-device lms200 -----------------------------------------------------------------


def add_sim_device(kinds: argparse._SubParsersAction[Any]) -> None:
    from csfd.commands.sim_device import _add_common, _pair

    p = kinds.add_parser("lms200", help="the SICK LMS200 laser")
    _add_common(p)
    p.add_argument(
        "--power-cycle-every", type=_pair, metavar="EVERY,OFF",
        help="switch the laser off every EVERY s for OFF s (it returns at 9600 baud)",
    )  # fmt: skip
    p.add_argument(
        "--hang-every", type=_pair, metavar="EVERY,FOR",
        help="go silent and deaf every EVERY s for FOR s (a stall)",
    )  # fmt: skip
    p.add_argument("--units", choices=("mm", "cm"), help="override [laser.sim] units (EEPROM)")
    p.add_argument("--power-on-delay", type=float, metavar="S", help="silence before 90h")
    p.add_argument("--start-baud", type=int, choices=BAUD_RATES, help="as left by a last run")
    p.set_defaults(handler=_sim_device)


def _sim_laser(args: argparse.Namespace, laser: LaserConfig) -> LaserConfig:
    sim = laser.sim
    if args.power_on_delay is not None and not 0 <= args.power_on_delay <= 60:
        raise UsageError("--power-on-delay must be in [0, 60]")
    sim = dataclasses.replace(
        sim,
        units=args.units or sim.units,
        power_on_delay_s=sim.power_on_delay_s
        if args.power_on_delay is None
        else args.power_on_delay,
        seed=args.seed,
    )
    return dataclasses.replace(laser, sim=sim)


def _sim_device(args: argparse.Namespace) -> int:
    from csfd.commands.sim_device import _faults, serve

    config = load_config(args.config_dir, args.robot)
    laser = _sim_laser(args, config.laser)
    if args.for_s is not None and args.for_s <= 0:
        raise UsageError("--for must be positive")
    if args.status_every is not None and args.status_every <= 0:
        raise UsageError("--status-every must be positive")
    world = World(config.field)
    start = config.robot.sim_start
    world.add_robot(config.robot.name, Pose2D(start.x_m, start.y_m, start.theta_rad))
    dev = SimulatedLms200Device(
        world,
        config.robot.name,
        laser,
        tcp_port=args.tcp,
        faults=_faults(args),
        vanish=args.vanish,
        power_cycle=args.power_cycle_every,
        hang=args.hang_every,
    )
    if args.start_baud is not None:
        dev.sim.baud = args.start_baud
    banner = ({"type": dev.sim.type_string.strip()}, "simulated LMS200")
    return asyncio.run(serve(dev, args, banner, _sim_line))


def _sim_line(st: dict[str, object]) -> str:
    return (
        f"baud={st['baud']} mode={st['mode']} scans_sent={st['scans_sent']} "
        f"lost_line_busy={st['scans_lost_line_busy']} naks={st['naks']} "
        f"power_cycles={st['power_cycles']}"
    )
