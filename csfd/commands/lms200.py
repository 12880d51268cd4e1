"""`csfd device lms200` and `csfd sim-device lms200`: the SICK LMS200 laser.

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
import math
import sys
from typing import TYPE_CHECKING, Any

from csfd.cliargs import EXIT_FAILURE, add_plot, non_negative_float, positive_float, positive_int
from csfd.commands.device import (
    add_device_options,
    add_sim_options,
    check_port,
    emit,
    faults,
    positive_pair,
    serve,
    sim_world,
    talk,
)
from csfd.config import load_config
from csfd.errors import UsageError
from csfd.progress import waiting
from csfd.runinfo import with_run_line
from drivers.lms200.settings import BAUD_RATES, Variant

if TYPE_CHECKING:
    from drivers.lms200.client import Lms200Client
    from drivers.lms200.config import LaserConfig
    from drivers.lms200.scan import Scan

# Bringing the laser up takes a fraction of a second against the simulator; a real LMS200 may
# need a probe round at each of four rates (up to 3 s per mode change) and, just powered, up to
# 60 s before it answers at all (protocols.md 6.1). 30 s covers a laser that is already on.
CONNECT_TIMEOUT_S = 30.0


# -- csfd device lms200 ---------------------------------------------------------------------


def configure_device(p: argparse.ArgumentParser) -> None:
    add_device_options(p, "laser")
    p.add_argument("--baud", type=int, choices=BAUD_RATES, help="override [laser] baud")
    p.add_argument("--variant", type=_variant, metavar="ANGLE/RES", help="e.g. 180/0.5, 100/0.25")
    p.add_argument("--scans", type=positive_int, metavar="N", help="stop after N scans")
    add_plot(p, "draw the last scan")
    p.add_argument(
        "--connect-timeout",
        type=positive_float,
        default=CONNECT_TIMEOUT_S,
        metavar="S",
        help="give up bringing the laser up after S seconds (default %(default)s)",
    )
    p.set_defaults(handler=with_run_line(_device))  # --json: a first line {"run": ...}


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
    # The client and its codec (numpy, numba) only once the work starts: --help stays light.
    from drivers.lms200.client import Lms200Client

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
    check_port(laser.port)
    client = Lms200Client(laser)
    last: list[Scan] = []
    code = asyncio.run(talk(_session(client, args, last)))
    if args.plot is not None and last:
        from csfd.plotting.devices import laser_scan

        laser_scan(last[-1], args.plot, laser.port)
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
    import numpy as np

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


async def _session(client: Lms200Client, args: argparse.Namespace, last: list[Scan]) -> int:
    loop = asyncio.get_running_loop()
    async with asyncio.TaskGroup() as tg:
        run = tg.create_task(client.run(), name="lms200")
        try:
            what = f"{client.url} (the LMS200 to stream, up to {args.connect_timeout:g} s)"
            with waiting(what):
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
        emit(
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
                    emit(args, {"scan": scan_record(scan)}, _human(scan))
                    if args.scans is not None and n >= args.scans:
                        break
        except TimeoutError:
            pass
        status = client.status()
        emit(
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


# -- csfd sim-device lms200 -----------------------------------------------------------------


def configure_sim(p: argparse.ArgumentParser) -> None:
    add_sim_options(p)
    p.add_argument(
        "--power-cycle-every", type=positive_pair, metavar="EVERY,OFF",
        help="switch the laser off every EVERY s for OFF s (it returns at 9600 baud)",
    )  # fmt: skip
    p.add_argument(
        "--hang-every", type=positive_pair, metavar="EVERY,FOR",
        help="go silent and deaf every EVERY s for FOR s (a stall)",
    )  # fmt: skip
    p.add_argument("--units", choices=("mm", "cm"), help="override [laser.sim] units (EEPROM)")
    p.add_argument(
        "--power-on-delay", type=non_negative_float, metavar="S", help="silence before 90h"
    )
    p.add_argument("--start-baud", type=int, choices=BAUD_RATES, help="as left by a last run")
    p.add_argument(
        "--finish-telegrams", action="store_true",
        help="finish the scan on the line before answering a request (default: cut it short, "
        "as the manual says)",
    )  # fmt: skip
    p.set_defaults(handler=_sim)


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


def _sim(args: argparse.Namespace) -> int:
    from csfd.sim.lms200 import SimulatedLms200Device

    config = load_config(args.config_dir, args.robot)
    laser = _sim_laser(args, config.laser)
    world = sim_world(config)
    dev = SimulatedLms200Device(
        world,
        config.robot.name,
        laser,
        tcp_port=args.tcp,
        faults=faults(args),
        vanish=args.vanish,
        power_cycle=args.power_cycle_every,
        hang=args.hang_every,
    )
    if args.start_baud is not None:
        dev.sim.baud = args.start_baud
    dev.sim.interrupt_on_request = not args.finish_telegrams
    banner = ({"type": dev.sim.type_string.strip()}, "simulated LMS200")
    return asyncio.run(serve(dev, args, banner, _sim_line))


def _sim_line(st: dict[str, object]) -> str:
    return (
        f"baud={st['baud']} mode={st['mode']} scans_sent={st['scans_sent']} "
        f"lost_line_busy={st['scans_lost_line_busy']} naks={st['naks']} "
        f"power_cycles={st['power_cycles']}"
    )
