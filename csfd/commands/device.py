"""`csfd device KIND` and `csfd sim-device KIND`: one real or simulated device on its own.

    csfd device pioneer --port /dev/ttyUSB0                 # identity, then odometry per SIP
    csfd sim-device pioneer --pty                           # prints the device path to open
    csfd device lms200 --port /tmp/csfd-pty-x/tty --scans 1 --json

Each kind is one module (csfd.commands.pioneer, csfd.commands.lms200) with a
`configure_device(parser)` and a `configure_sim(parser)`; a new kind adds a module and a line
to KINDS. What the kinds share is here: the session runner for `device` (`talk`), the server
for `sim-device` (`serve`), and the simulator's common and fault-injection options.

The simulated device stands at its robot's `[robot] sim_start` in a World built from the
`[field]` config. Fault options wrap the simulator in csfd.sim.device_hosts.FaultySim (bit flips,
loss, garbage, byte-at-a-time, delay) or make the device vanish and come back. Ctrl-C or
SIGTERM stops either side: the device is left safe (stopped, closed) and the exit code is 0
for SIGTERM, 130 for Ctrl-C.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import dataclasses
import json
import os
import signal
import sys
from collections.abc import Callable, Coroutine
from typing import TYPE_CHECKING, Any, Protocol

from csfd.cliargs import (
    Command,
    add_commands,
    add_config_dir,
    lazy,
    non_negative_float,
    numbers,
    port_number,
    positive_float,
    probability,
)
from csfd.errors import UsageError

if TYPE_CHECKING:
    from csfd.config import Config
    from csfd.sim.device_hosts import Faults, MemoryHost, PtyHost, TcpHost
    from csfd.sim.world import World

KINDS: tuple[tuple[str, str, str], ...] = (
    # name, help, module with configure_device and configure_sim
    ("pioneer", "the Pioneer 2 base (P2OS)", "csfd.commands.pioneer"),
    ("lms200", "the SICK LMS200 laser", "csfd.commands.lms200"),
)


def configure(parser: argparse.ArgumentParser) -> None:
    """`csfd device KIND`."""
    kinds = [
        Command(name, text, lazy(f"{module}:configure_device")) for name, text, module in KINDS
    ]
    add_commands(parser, "kind", kinds, metavar="KIND")


def configure_sim(parser: argparse.ArgumentParser) -> None:
    """`csfd sim-device KIND`."""
    kinds = [Command(name, text, lazy(f"{module}:configure_sim")) for name, text, module in KINDS]
    add_commands(parser, "kind", kinds, metavar="KIND")


def emit(args: argparse.Namespace, record: dict[str, Any], human: str) -> None:
    """One output line: the record as JSON with --json, else the human text."""
    print(json.dumps(record) if args.json else human, flush=True)


def check_port(url: str) -> None:
    """A bad --port is one usage line before anything is opened."""
    from drivers.transport import PortUrlError, parse_port_url

    try:
        parse_port_url(url)
    except PortUrlError as e:
        raise UsageError(f"--port: {e}") from None


# -- csfd device KIND ---------------------------------------------------------------------------


def add_device_options(p: argparse.ArgumentParser, section: str) -> None:
    """The options every `device KIND` has; `section` names its config section."""
    p.add_argument("--port", help="device path, serial://PATH?baud=N or socket://HOST:PORT "
                   f"(default: [{section}] port of --robot)")  # fmt: skip
    p.add_argument("--robot", default="alpha", help=f"whose [{section}] config (default alpha)")
    add_config_dir(p)
    p.add_argument("--for", dest="for_s", type=positive_float, metavar="S", help="stop after S s")
    p.add_argument("--json", action="store_true", help="JSON lines")


async def talk(session: Coroutine[Any, Any, int]) -> int:
    """Run a device session (or a simulator) until it ends, SIGTERM or Ctrl-C cancels it, or
    the reader of stdout goes away (`| head`); the session's own cleanup (stop, close) runs in
    every case. SIGTERM is a clean stop (exit 0); after Ctrl-C the cancellation goes on, and
    asyncio.run turns it into KeyboardInterrupt (exit 130)."""
    main = asyncio.current_task()
    assert main is not None
    terminated = asyncio.Event()

    def on_sigterm() -> None:
        terminated.set()
        main.cancel()

    with contextlib.suppress(NotImplementedError):  # no loop signal handlers outside Unix
        asyncio.get_running_loop().add_signal_handler(signal.SIGTERM, on_sigterm)
    try:
        try:
            return await session
        except* BrokenPipeError:
            # Point stdout at /dev/null so the interpreter's final flush does not fail too.
            with contextlib.suppress(OSError, ValueError):
                os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    except asyncio.CancelledError:
        if not terminated.is_set():
            raise
        print("stopped", file=sys.stderr)
    return 0


# -- csfd sim-device KIND -----------------------------------------------------------------------

_pair = numbers(2, "A,B")


def positive_pair(text: str) -> tuple[float, float]:
    """EVERY,FOR seconds, both positive."""
    a, b = _pair(text)
    if a <= 0 or b <= 0:
        raise argparse.ArgumentTypeError(f"both must be positive, got {text!r}")
    return a, b


def add_sim_options(p: argparse.ArgumentParser) -> None:
    """The options every `sim-device KIND` has: where to serve, for how long, the faults."""
    where = p.add_mutually_exclusive_group()
    where.add_argument("--pty", action="store_true", help="serve on a pseudo-terminal (default)")
    where.add_argument(
        "--tcp", type=port_number, metavar="PORT", help="serve on TCP 127.0.0.1:PORT"
    )
    p.add_argument("--robot", default="alpha", help="whose config and start pose (default alpha)")
    add_config_dir(p)
    p.add_argument("--for", dest="for_s", type=positive_float, metavar="S", help="stop after S s")
    p.add_argument(
        "--status-every", type=positive_float, metavar="S", help="print status every S s"
    )
    p.add_argument("--json", action="store_true", help="machine-readable output (JSON lines)")
    f = p.add_argument_group("fault injection")
    f.add_argument("--bit-flip-prob", type=probability, default=0.0, metavar="P", help="per byte")
    f.add_argument("--loss-prob", type=probability, default=0.0, metavar="P", help="per byte")
    f.add_argument("--garbage-prob", type=probability, default=0.0, metavar="P", help="per chunk")
    f.add_argument("--byte-at-a-time", action="store_true", help="deliver single bytes")
    f.add_argument(
        "--delay-s", type=non_negative_float, default=0.0, metavar="S", help="hold every chunk"
    )
    f.add_argument("--seed", type=int, default=0)
    f.add_argument(
        "--vanish",
        type=positive_pair,
        metavar="EVERY,FOR",
        help="disappear every EVERY s for FOR s",
    )


def sim_world(config: Config) -> World:
    """The world a simulated device lives in: the `[field]`, with the robot standing at its
    `[robot] sim_start`."""
    from csfd.model.geometry import Pose2D
    from csfd.sim.world import World

    world = World(config.field)
    start = config.robot.sim_start
    world.add_robot(config.robot.name, Pose2D(start.x_m, start.y_m, start.theta_rad))
    return world


def faults(args: argparse.Namespace, garbage_prefix: bytes = b"") -> Faults | None:
    """The fault options as csfd.sim.device_hosts.Faults; None when no fault is asked for."""
    from csfd.sim.device_hosts import Faults

    f = Faults(
        loss_prob=args.loss_prob,
        bit_flip_prob=args.bit_flip_prob,
        garbage_burst_prob=args.garbage_prob,
        byte_at_a_time=args.byte_at_a_time,
        delay_s=args.delay_s,
        seed=args.seed,
    )
    if f == Faults(seed=args.seed):
        return None
    return dataclasses.replace(f, garbage_prefix=garbage_prefix) if garbage_prefix else f


class ServableSim(Protocol):
    """What `serve` needs of a simulated device (SimulatedPioneerDevice, ...Lms200Device)."""

    @property
    def host(self) -> PtyHost | TcpHost | MemoryHost: ...

    @property
    def port_url(self) -> str: ...

    async def start(self) -> None: ...

    async def run(self) -> None: ...

    def status(self) -> dict[str, object]: ...


async def serve(
    dev: ServableSim,
    args: argparse.Namespace,
    banner: tuple[dict[str, Any], str],
    status_line: Callable[[dict[str, object]], str],
) -> int:
    """Serve a simulated device until SIGTERM, Ctrl-C or `--for`: print where it is
    (`banner`: JSON record and human text, the device path added), then a status line every
    `--status-every` seconds."""

    async def serving() -> int:
        loop = asyncio.get_running_loop()
        try:
            await dev.start()
        except OSError as e:
            raise UsageError(f"cannot serve on {dev.port_url}: {e}") from e
        async with asyncio.TaskGroup() as tg:
            task = tg.create_task(dev.run(), name="sim-device")
            slave = getattr(dev.host, "slave_path", None)
            record, human = banner
            emit(
                args,
                {"port": dev.port_url, "device": slave, **record},
                f"{human} on {dev.port_url}" + (f" -> {slave}" if slave else ""),
            )
            deadline = None if args.for_s is None else loop.time() + args.for_s
            every = args.status_every
            while deadline is None or loop.time() < deadline:
                wait = every if every is not None else 3600.0
                if deadline is not None:
                    wait = min(wait, max(0.0, deadline - loop.time()))
                await asyncio.sleep(wait)
                if every is not None:
                    st = dev.status()
                    emit(args, {"status": st}, status_line(st))
            task.cancel()
        return 0

    return await talk(serving())
