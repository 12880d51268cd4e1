"""`csfd sim-device KIND`: run one device simulator on its own, on a pty or a TCP port.

    csfd sim-device pioneer --pty              # prints the device path to open
    csfd sim-device pioneer --tcp 8101 --json  # {"port": "socket://127.0.0.1:8101", ...}

The simulated robot stands at its `[robot] sim_start` in a World built from the `[field]`
config, so it stalls at the walls. Fault options wrap the simulator in
drivers.simhost.FaultySim (bit flips, loss, garbage, byte-at-a-time, delay) or make the device
vanish and come back. Every `--status-every` seconds a status line is printed. Ctrl-C or
SIGTERM stops it. A new device kind adds a `_add_<kind>` function to KINDS.
"""

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import json
import sys
from collections.abc import Callable
from typing import Any, Protocol

from csfd.cli import add_config_dir, cancel_on_sigterm
from csfd.config import load_config
from csfd.errors import UsageError
from csfd.model.geometry import Pose2D
from csfd.sim.pioneer import SimulatedPioneerDevice
from csfd.sim.world import World
from drivers.p2os.config import PioneerConfig, PioneerSimConfig
from drivers.p2os.models import MODEL_NAMES
from drivers.simhost import Faults, PtyHost, TcpHost


def register(sub: argparse._SubParsersAction[Any]) -> None:
    p = sub.add_parser("sim-device", help="run one simulated device (pty or TCP)")
    kinds = p.add_subparsers(dest="kind", required=True, metavar="KIND")
    for add in KINDS:
        add(kinds)


def _add_common(p: argparse.ArgumentParser) -> None:
    where = p.add_mutually_exclusive_group()
    where.add_argument("--pty", action="store_true", help="serve on a pseudo-terminal (default)")
    where.add_argument("--tcp", type=int, metavar="PORT", help="serve on TCP 127.0.0.1:PORT")
    p.add_argument("--robot", default="alpha", help="whose config and start pose (default alpha)")
    add_config_dir(p)
    p.add_argument("--for", dest="for_s", type=float, metavar="S", help="stop after S seconds")
    p.add_argument("--status-every", type=float, metavar="S", help="print status every S s")
    p.add_argument("--json", action="store_true", help="machine-readable output (JSON lines)")
    f = p.add_argument_group("fault injection")
    f.add_argument("--bit-flip-prob", type=float, default=0.0, metavar="P", help="per byte")
    f.add_argument("--loss-prob", type=float, default=0.0, metavar="P", help="per byte")
    f.add_argument("--garbage-prob", type=float, default=0.0, metavar="P", help="per chunk")
    f.add_argument("--byte-at-a-time", action="store_true", help="deliver single bytes")
    f.add_argument("--delay-s", type=float, default=0.0, metavar="S", help="hold every chunk")
    f.add_argument("--seed", type=int, default=0)
    f.add_argument(
        "--vanish", type=_pair, metavar="EVERY,FOR", help="disappear every EVERY s for FOR s"
    )


def _pair(text: str) -> tuple[float, float]:
    try:
        a, b = (float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected two numbers A,B, got {text!r}") from None
    if a <= 0 or b <= 0:
        raise argparse.ArgumentTypeError("both must be positive")
    return a, b


def _faults(args: argparse.Namespace) -> Faults | None:
    for name in ("bit_flip_prob", "loss_prob", "garbage_prob"):
        v = getattr(args, name)
        if not 0.0 <= v <= 1.0:
            raise UsageError(f"--{name.replace('_', '-')} must be in [0, 1], got {v}")
    if args.delay_s < 0:
        raise UsageError("--delay-s must not be negative")
    f = Faults(
        loss_prob=args.loss_prob,
        bit_flip_prob=args.bit_flip_prob,
        garbage_burst_prob=args.garbage_prob,
        byte_at_a_time=args.byte_at_a_time,
        delay_s=args.delay_s,
        seed=args.seed,
    )
    return None if f == Faults(seed=args.seed) else f


def _add_pioneer(kinds: argparse._SubParsersAction[Any]) -> None:
    p = kinds.add_parser("pioneer", help="the Pioneer 2 base (P2OS)")
    _add_common(p)
    p.add_argument("--model", choices=MODEL_NAMES, help="override [pioneer] model")
    p.add_argument("--start-open", action="store_true", help="start OPEN (a client died)")
    p.add_argument("--watchdog-s", type=float, help="override [pioneer.sim] watchdog_s")
    p.add_argument("--counter-modulus", type=int, choices=(4096, 32768), help="XPOS/YPOS wrap")
    p.add_argument(
        "--line-baud", type=int, metavar="N", help="drop bytes the client sends at another rate"
    )
    p.set_defaults(handler=_pioneer)


def _add_lms200(kinds: argparse._SubParsersAction[Any]) -> None:
    from csfd.commands.lms200 import add_sim_device  # lazily: it imports this module

    add_sim_device(kinds)


KINDS: tuple[Callable[[argparse._SubParsersAction[Any]], None], ...] = (_add_pioneer, _add_lms200)


def _pioneer_config(args: argparse.Namespace, base: PioneerConfig) -> PioneerConfig:
    sim = base.sim
    if args.watchdog_s is not None and not 0.1 <= args.watchdog_s <= 60:
        raise UsageError("--watchdog-s must be in [0.1, 60]")
    sim = PioneerSimConfig(
        sip_cycle_s=sim.sip_cycle_s,
        watchdog_s=sim.watchdog_s if args.watchdog_s is None else args.watchdog_s,
        counter_modulus=sim.counter_modulus
        if args.counter_modulus is None
        else args.counter_modulus,
        battery_v=sim.battery_v,
        start_open=sim.start_open or args.start_open,
    )
    return dataclasses.replace(base, model=args.model or base.model, sim=sim)


def _pioneer_faults(args: argparse.Namespace) -> Faults | None:
    f = _faults(args)
    # Garbage that starts like a P2OS header (FA FB) tests the framer's rescan harder.
    return None if f is None else dataclasses.replace(f, garbage_prefix=b"\xfa\xfb")


def _pioneer(args: argparse.Namespace) -> int:
    config = load_config(args.config_dir, args.robot)
    pioneer = _pioneer_config(args, config.pioneer)
    world = World(config.field)
    start = config.robot.sim_start
    world.add_robot(config.robot.name, Pose2D(start.x_m, start.y_m, start.theta_rad))
    if args.for_s is not None and args.for_s <= 0:
        raise UsageError("--for must be positive")
    if args.status_every is not None and args.status_every <= 0:
        raise UsageError("--status-every must be positive")
    dev = SimulatedPioneerDevice(
        world,
        config.robot.name,
        pioneer,
        tcp_port=args.tcp,
        faults=_pioneer_faults(args),
        vanish=args.vanish,
        line_baud=args.line_baud,
    )
    model = dev.sim.params.subclass
    banner = ({"model": model}, f"simulated Pioneer ({model})")
    return asyncio.run(serve(dev, args, banner, _pioneer_line))


def _emit(args: argparse.Namespace, record: dict[str, Any], human: str) -> None:
    print(json.dumps(record) if args.json else human, flush=True)


class ServableSim(Protocol):
    """What `serve` needs of a simulated device (SimulatedPioneerDevice, ...Lms200Device)."""

    @property
    def host(self) -> PtyHost | TcpHost: ...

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
    cancel_on_sigterm()
    loop = asyncio.get_running_loop()
    try:
        await dev.start()
    except OSError as e:
        raise UsageError(f"cannot serve on {dev.port_url}: {e}") from e
    try:
        async with asyncio.TaskGroup() as tg:
            task = tg.create_task(dev.run(), name="sim-device")
            slave = getattr(dev.host, "slave_path", None)
            record, human = banner
            _emit(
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
                    _emit(args, {"status": st}, status_line(st))
            task.cancel()
    except asyncio.CancelledError:
        print("stopped", file=sys.stderr)
    return 0


def _pioneer_line(st: dict[str, object]) -> str:
    pose = st["pose"]
    assert isinstance(pose, dict)
    return (
        f"{st['state']}: x={pose['x_m']:.3f} y={pose['y_m']:.3f} "
        f"th={pose['theta_rad']:.3f} v={st['v_m_s']:.2f} packets={st['packets']}"
    )
