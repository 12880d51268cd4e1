"""`csfd run`: the robot daemon.

SIGINT and SIGTERM stop it cleanly (exit 0): the daemon installs its own handlers once it
runs; before that (loading the configuration, importing the daemon) a stop ends the start-up
with exit 0 too, as there is nothing to clean up yet (`csfd team run` may stop its robots
while they start). The daemon is imported only after the configuration has loaded, so a
config error answers at once.
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
from types import FrameType
from typing import TYPE_CHECKING

from csfd.cliargs import add_config_dir, numbers, positive_float
from csfd.model.geometry import Point

if TYPE_CHECKING:
    from csfd.config import Config

_LOGGER = logging.getLogger(__name__)
_xy = numbers(2, "X,Y")


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("--robot", required=True, help="robot name (etc/robots/<name>.toml)")
    add_config_dir(p)
    p.add_argument("--sim", action="store_true", help="put simulated devices under the daemon")
    p.add_argument(
        "--clock",
        choices=("real", "virtual"),
        default="real",
        help="virtual: run as fast as the CPU allows (simulation only)",
    )
    p.add_argument("--duration", type=positive_float, metavar="S", help="stop after S seconds")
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
    """A field position X,Y in metres (negative values as written: --goto -2,0)."""
    return Point(*_xy(text))


class _StopWhileStarting(BaseException):  # noqa: N818 (not an error: a request)
    """SIGINT or SIGTERM before the daemon has its own handlers. A BaseException, like
    KeyboardInterrupt, so that nothing on the way treats it as a failure."""


def _stop_while_starting(signum: int, frame: FrameType | None) -> None:
    raise _StopWhileStarting(signal.Signals(signum).name)


def handle(args: argparse.Namespace) -> int:
    stops = (signal.SIGINT, signal.SIGTERM)
    previous = {sig: signal.signal(sig, _stop_while_starting) for sig in stops}
    try:
        return _start(args)
    except _StopWhileStarting as e:
        print(f"csfd run: stopped while starting ({e})", file=sys.stderr)
        return 0
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _start(args: argparse.Namespace) -> int:
    from csfd.config import load_config
    from csfd.errors import UsageError

    config = load_config(args.config_dir, args.robot, check_files=True)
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
    return _run(args, config)


def _run(args: argparse.Namespace, config: Config) -> int:
    # The daemon's imports (numba, scipy, zenoh) only once the command line and the
    # configuration are known to be good.
    import asyncio

    from csfd.app import run_until_stopped
    from csfd.clock import Clock, MonotonicClock, VirtualClock
    from csfd.compose import build_daemon
    from csfd.config import config_digest, to_dict
    from csfd.logs import setup_logging

    setup_logging(
        args.log_format or config.log.format,
        args.log_level or config.log.level,
        config.log.file if args.log_file is None else args.log_file,
        robot=config.robot.name,
    )
    clock: Clock = VirtualClock(autojump=True) if args.clock == "virtual" else MonotonicClock()
    # The digest identifies the settings in one word (`csfd config show` prints the tree
    # and the same digest); the whole tree only at debug, where it does not drown the events.
    _LOGGER.info(
        "configuration %s from %s (csfd config show --robot %s)",
        config_digest(config), args.config_dir, config.robot.name,
    )  # fmt: skip
    _LOGGER.debug("configuration tree", extra={"config": to_dict(config)})
    # On the virtual clock the simulated devices talk over in-process lines (a pty's I/O
    # would run on real time); the drivers and simulators wait on the same clock.
    daemon = build_daemon(
        config, clock, sim=args.sim, config_dir=args.config_dir, devices=not args.no_devices,
        duration_s=args.duration, goto=args.goto, sim_obstacles=args.sim_obstacle,
        memory_links=args.clock == "virtual",
    )  # fmt: skip
    return asyncio.run(run_until_stopped(daemon))
