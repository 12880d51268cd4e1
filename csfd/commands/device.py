"""`csfd device KIND`: talk to one real or simulated device.

    csfd device pioneer --port /dev/ttyUSB0                 # identity, then odometry per SIP
    csfd device pioneer --port /tmp/csfd-pty-x/tty --drive 0.3,0.5 --for 2 --json
    csfd device pioneer --port socket://127.0.0.1:8101 --kick --count 5
    csfd device pioneer --port ... --drive 0.4,0.6 --for 5 --plot path.png

It connects (through the same client the daemon uses), prints the robot's identity, then one
line of odometry per SIP (JSON with --json). `--drive V,W --for S` drives at V m/s and W rad/s
for S seconds, then stops; `--kick` pulses the kicker once. On exit (the time is up, --count
SIPs, Ctrl-C or SIGTERM) the robot is stopped, its motors disabled and the connection CLOSEd.
A new device kind adds a `_add_<kind>` function to KINDS.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import dataclasses
import json
import math
import os
import sys
from collections.abc import Callable, Coroutine
from pathlib import Path
from typing import Any

from csfd.cli import EXIT_FAILURE, add_config_dir, cancel_on_sigterm
from csfd.config import load_config
from csfd.errors import UsageError
from drivers.errors import DeviceTimeout, DeviceUnavailable
from drivers.p2os.client import Odometry, PioneerClient
from drivers.p2os.models import MODEL_NAMES
from drivers.transport import PortUrlError, parse_port_url

# Connecting takes well under a second against the simulator (sync + open + enable); a real
# robot at 9600 baud answers within a few SIP cycles. Ten seconds covers a few reconnect
# attempts, e.g. while a USB adapter enumerates.
CONNECT_TIMEOUT_S = 10.0


def register(sub: argparse._SubParsersAction[Any]) -> None:
    p = sub.add_parser("device", help="talk to one real or simulated device")
    kinds = p.add_subparsers(dest="kind", required=True, metavar="KIND")
    for add in KINDS:
        add(kinds)


def _add_pioneer(kinds: argparse._SubParsersAction[Any]) -> None:
    p = kinds.add_parser("pioneer", help="the Pioneer 2 base (P2OS)")
    p.add_argument("--port", help="device path, serial://PATH?baud=N or socket://HOST:PORT "
                   "(default: [pioneer] port of --robot)")  # fmt: skip
    p.add_argument("--robot", default="alpha", help="whose [pioneer] config (default alpha)")
    add_config_dir(p)
    p.add_argument("--model", choices=MODEL_NAMES, help="override [pioneer] model")
    p.add_argument("--drive", type=_pair, metavar="V,W", help="drive at V m/s and W rad/s")
    p.add_argument("--for", dest="for_s", type=float, metavar="S", help="for S seconds")
    p.add_argument("--count", type=int, metavar="N", help="stop after N odometry lines")
    p.add_argument("--kick", action="store_true", help="pulse the kicker once")
    p.add_argument("--json", action="store_true", help="JSON lines")
    p.add_argument("--plot", type=Path, metavar="FILE.png", help="draw the odometry path")
    p.add_argument(
        "--connect-timeout", type=float, default=CONNECT_TIMEOUT_S, metavar="S", help="give up"
    )
    p.set_defaults(handler=_pioneer)


def _add_lms200(kinds: argparse._SubParsersAction[Any]) -> None:
    from csfd.commands.lms200 import add_device  # lazily, as sim_device does

    add_device(kinds)


KINDS: tuple[Callable[[argparse._SubParsersAction[Any]], None], ...] = (_add_pioneer, _add_lms200)


def _pair(text: str) -> tuple[float, float]:
    try:
        a, b = (float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected V,W (two numbers), got {text!r}") from None
    if not (math.isfinite(a) and math.isfinite(b)):
        raise argparse.ArgumentTypeError("V and W must be finite")
    return a, b


def _pioneer(args: argparse.Namespace) -> int:
    config = load_config(args.config_dir, args.robot)
    pioneer = dataclasses.replace(
        config.pioneer,
        port=args.port if args.port is not None else config.pioneer.port,
        model=args.model or config.pioneer.model,
    )
    try:
        parse_port_url(pioneer.port)
    except PortUrlError as e:
        raise UsageError(f"--port: {e}") from None
    if args.drive is not None and args.for_s is None:
        raise UsageError("--drive needs --for SECONDS (the robot must stop by itself)")
    for name in ("for_s", "connect_timeout"):
        v = getattr(args, name)
        if v is not None and v <= 0:
            raise UsageError(f"--{name.replace('_s', '').replace('_', '-')} must be positive")
    if args.count is not None and args.count <= 0:
        raise UsageError("--count must be positive")
    client = PioneerClient(pioneer)
    path: list[Odometry] = []
    code = asyncio.run(talk(_session(client, args, path)))
    if args.plot is not None:
        _plot(path, args.plot, pioneer.port)
    return code


def _human(o: Odometry) -> str:
    flags = "".join(
        c
        for c, on in (("M", o.motors_enabled), ("m", o.moving), ("S", o.stalled))
        if on  # fmt: skip
    )
    return (
        f"#{o.seq:5d} t={o.stamp_s:.3f} x={o.x_m:+.3f} y={o.y_m:+.3f} th={o.theta_rad:+.3f} "
        f"v={o.v_m_s:+.3f} w={o.omega_rad_s:+.3f} bat={o.battery_v:.1f}V dout={o.digout:02X} "
        f"{flags}"
    )


async def talk(session: Coroutine[Any, Any, int]) -> int:
    """Run a device session until it ends, SIGTERM or Ctrl-C cancels it, or the reader of
    stdout goes away (`| head`); the session's own cleanup (stop, close) runs in every case."""
    cancel_on_sigterm()
    try:
        try:
            return await session
        except* BrokenPipeError:
            # Point stdout at /dev/null so the interpreter's final flush does not fail too.
            with contextlib.suppress(OSError, ValueError):
                os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    except asyncio.CancelledError:
        print("stopped", file=sys.stderr)
    return 0


async def _session(client: PioneerClient, args: argparse.Namespace, path: list[Odometry]) -> int:
    loop = asyncio.get_running_loop()
    out = sys.stdout
    async with asyncio.TaskGroup() as tg:
        run = tg.create_task(client.run(), name="pioneer")
        try:
            await client.wait_connected(args.connect_timeout)
        except DeviceTimeout as e:
            print(f"csfd: error: {e} ({client.last_error})", file=sys.stderr)
            run.cancel()
            return EXIT_FAILURE
        ident = client.identity
        assert ident is not None
        record = {"name": ident.name, "class": ident.robot_class, "subclass": ident.subclass}
        if args.json:
            print(json.dumps({"identity": record, "port": client.port}), file=out, flush=True)
        else:
            print(
                f"connected to {ident.name!r} ({ident.robot_class} {ident.subclass}) "
                f"on {client.port}",
                file=out,
                flush=True,
            )
        if args.kick:
            client.kick()
        deadline = None if args.for_s is None else loop.time() + args.for_s
        try:
            async with asyncio.timeout_at(deadline):
                async for odo in client.odometry():
                    path.append(odo)
                    print(json.dumps(odo.to_dict()) if args.json else _human(odo), file=out,
                          flush=True)  # fmt: skip
                    if args.drive is not None:
                        try:
                            client.set_velocity(*args.drive)
                        except DeviceUnavailable:
                            pass  # reconnecting: refused, not queued
                    if args.count is not None and len(path) >= args.count:
                        break
        except TimeoutError:
            pass
        await client.stop()
        status = client.status()
        if args.json:
            print(json.dumps({"status": status}), file=out, flush=True)
        else:
            print(
                "packets={packets} sips={sips} bad_checksums={bad_checksums} "
                "resyncs={resyncs} reconnects={reconnects}".format(**status),
                file=out,
                flush=True,
            )
        run.cancel()
    return 0


def _plot(path: list[Odometry], file: Path, port: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 6))
    if path:
        ax.plot([o.x_m for o in path], [o.y_m for o in path], "-", lw=1.5, label="odometry")
        last = path[-1]
        ax.arrow(
            last.x_m, last.y_m, 0.1 * math.cos(last.theta_rad), 0.1 * math.sin(last.theta_rad),
            head_width=0.03, color="C1",
        )  # fmt: skip
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m, odometry frame)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"Pioneer odometry, {len(path)} SIPs, {port}")
    ax.grid(True, alpha=0.3)
    fig.savefig(file, dpi=100, bbox_inches="tight")
    plt.close(fig)
