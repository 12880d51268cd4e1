"""`csfd run`: the robot daemon."""

from __future__ import annotations

import argparse
import asyncio
import logging
from typing import Any

from csfd.app import run_until_stopped
from csfd.cli import add_config_dir
from csfd.clock import Clock, MonotonicClock, VirtualClock
from csfd.compose import build_daemon
from csfd.config import load_config, to_dict
from csfd.errors import UsageError
from csfd.logs import setup_logging
from csfd.model.geometry import Point

_LOGGER = logging.getLogger(__name__)


def register(sub: argparse._SubParsersAction[Any]) -> None:
    p = sub.add_parser("run", help="run one robot's daemon")
    p.add_argument("--robot", required=True, help="robot name (etc/robots/<name>.toml)")
    add_config_dir(p)
    p.add_argument("--sim", action="store_true", help="put simulated devices under the daemon")
    p.add_argument(
        "--clock",
        choices=("real", "virtual"),
        default="real",
        help="virtual: run as fast as the CPU allows (simulation only)",
    )
    p.add_argument("--duration", type=float, metavar="S", help="stop after S seconds")
    p.add_argument(
        "--no-devices", action="store_true", help="simulation: run the loop without devices"
    )
    p.add_argument(
        "--goto", type=_point, metavar="X,Y", help="drive to this field position (m), not a role's"
    )
    p.add_argument(
        "--sim-obstacle", type=_point, action="append", default=[], metavar="X,Y",
        help="simulation: a robot-sized obstacle at this field position (repeatable)",
    )  # fmt: skip
    p.add_argument("--log-format", choices=("human", "json"), help="override [log] format")
    p.add_argument(
        "--log-level", choices=("trace", "debug", "info", "warning", "error"), help="override"
    )
    p.add_argument("--log-file", metavar="PATH", help="override [log] file")
    p.set_defaults(handler=handle)


def _point(text: str) -> Point:
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X,Y in metres, got {text!r}") from None
    return Point(x, y)


def handle(args: argparse.Namespace) -> int:
    config = load_config(args.config_dir, args.robot)
    setup_logging(
        args.log_format or config.log.format,
        args.log_level or config.log.level,
        config.log.file if args.log_file is None else args.log_file,
        robot=config.robot.name,
    )
    if args.clock == "virtual" and not args.sim:
        raise UsageError("--clock virtual needs --sim (real devices run on real time)")
    if args.no_devices and not args.sim:
        raise UsageError("--no-devices needs --sim")
    if args.sim_obstacle and not args.sim:
        raise UsageError("--sim-obstacle needs --sim")
    field = config.field
    for p in [args.goto] if args.goto is not None else []:
        if abs(p.x_m) > field.half_length_m or abs(p.y_m) > field.half_width_m:
            raise UsageError(f"--goto {p.x_m},{p.y_m} is outside the {field.length_m} x "
                             f"{field.width_m} m field")  # fmt: skip
    if args.duration is not None and args.duration <= 0:
        raise UsageError("--duration must be positive")
    clock: Clock = VirtualClock(autojump=True) if args.clock == "virtual" else MonotonicClock()
    _LOGGER.info("configuration", extra={"config": to_dict(config)})
    # The device simulators pace themselves on real time (pty I/O), so the virtual clock
    # runs the loop without them.
    devices = not args.no_devices and args.clock == "real"
    daemon = build_daemon(
        config, clock, sim=args.sim, config_dir=args.config_dir, devices=devices,
        duration_s=args.duration, goto=args.goto, sim_obstacles=args.sim_obstacle,
    )  # fmt: skip
    return asyncio.run(run_until_stopped(daemon))
