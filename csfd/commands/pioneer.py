"""`csfd device pioneer` and `csfd sim-device pioneer`: the Pioneer 2 base over P2OS.

    csfd device pioneer --port /dev/ttyUSB0                 # identity, then odometry per SIP
    csfd device pioneer --port /tmp/csfd-pty-x/tty --drive 0.3,0.5 --for 2 --json
    csfd device pioneer --port socket://127.0.0.1:8101 --kick --count 5
    csfd device pioneer --port ... --drive -0.2,0 --for 5 --plot path.png
    csfd sim-device pioneer --pty              # prints the device path to open
    csfd sim-device pioneer --tcp 8101 --json  # {"port": "socket://127.0.0.1:8101", ...}

`device pioneer` connects (through the same client the daemon uses), prints the robot's
identity, then one line of odometry per SIP (JSON with --json). `--drive V,W --for S` drives at
V m/s and W rad/s for S seconds, then stops; `--kick` pulses the kicker once. On exit (the time
is up, --count SIPs, Ctrl-C or SIGTERM) the robot is stopped, its motors disabled and the
connection CLOSEd. `sim-device pioneer` serves the simulator (csfd.sim.pioneer) on a pty or TCP.
"""

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import json
import sys

from csfd.cliargs import EXIT_FAILURE, add_plot, numbers, positive_float, positive_int
from csfd.commands.device import (
    add_device_options,
    add_sim_options,
    check_port,
    emit,
    faults,
    serve,
    sim_world,
    talk,
)
from csfd.config import load_config
from csfd.errors import UsageError
from csfd.progress import waiting
from csfd.runinfo import with_run_line
from drivers.errors import DeviceTimeout, DeviceUnavailable
from drivers.p2os.client import Odometry, PioneerClient
from drivers.p2os.config import PioneerConfig, PioneerSimConfig
from drivers.p2os.models import MODEL_NAMES

# Connecting takes well under a second against the simulator (sync + open + enable); a real
# robot at 9600 baud answers within a few SIP cycles. Ten seconds covers a few reconnect
# attempts, e.g. while a USB adapter enumerates.
CONNECT_TIMEOUT_S = 10.0
# Garbage that starts like a P2OS header (FA FB) tests the framer's rescan harder.
P2OS_LOOKALIKE = b"\xfa\xfb"


# -- csfd device pioneer ------------------------------------------------------------------------


def configure_device(p: argparse.ArgumentParser) -> None:
    add_device_options(p, "pioneer")
    p.add_argument("--model", choices=MODEL_NAMES, help="override [pioneer] model")
    p.add_argument(
        "--drive", type=numbers(2, "V,W"), metavar="V,W", help="drive at V m/s and W rad/s"
    )
    p.add_argument("--count", type=positive_int, metavar="N", help="stop after N odometry lines")
    p.add_argument("--kick", action="store_true", help="pulse the kicker once")
    add_plot(p, "draw the odometry path")
    p.add_argument(
        "--connect-timeout",
        type=positive_float,
        default=CONNECT_TIMEOUT_S,
        metavar="S",
        help="give up connecting after S seconds (default %(default)s)",
    )
    p.set_defaults(handler=with_run_line(_device))  # --json: a first line {"run": ...}


def _device(args: argparse.Namespace) -> int:
    config = load_config(args.config_dir, args.robot)
    pioneer = dataclasses.replace(
        config.pioneer,
        port=args.port if args.port is not None else config.pioneer.port,
        model=args.model or config.pioneer.model,
    )
    check_port(pioneer.port)
    if args.drive is not None and args.for_s is None:
        raise UsageError("--drive needs --for SECONDS (the robot must stop by itself)")
    client = PioneerClient(pioneer)
    path: list[Odometry] = []
    code = asyncio.run(talk(_session(client, args, path)))
    if args.plot is not None:
        from csfd.plotting.devices import odometry_path

        odometry_path(path, args.plot, pioneer.port)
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


async def _session(client: PioneerClient, args: argparse.Namespace, path: list[Odometry]) -> int:
    async with asyncio.TaskGroup() as tg:
        run = tg.create_task(client.run(), name="pioneer")
        try:
            with waiting(f"{client.port} (the Pioneer, up to {args.connect_timeout:g} s)"):
                await client.wait_connected(args.connect_timeout)
        except DeviceTimeout as e:
            print(f"csfd: error: {e} ({client.last_error})", file=sys.stderr)
            run.cancel()
            return EXIT_FAILURE
        ident = client.identity
        assert ident is not None
        record = {"name": ident.name, "class": ident.robot_class, "subclass": ident.subclass}
        emit(
            args,
            {"identity": record, "port": client.port},
            f"connected to {ident.name!r} ({ident.robot_class} {ident.subclass}) on {client.port}",
        )
        kicks_before = client.counters["kicks"]
        if args.kick:
            client.kick()
        kick_told = await _stream_odometry(client, args, path, kicks_before)
        await client.stop()
        if not kick_told and client.counters["kicks"] > kicks_before:
            _tell_kick(args, client.config.kicker_bit, client.config.kick_pulse_s)
        elif not kick_told:
            emit(args, {"kick": "not sent"}, "kick not sent: the session ended first")
        status = client.status()
        emit(
            args,
            {"status": status},
            "packets={packets} sips={sips} bad_checksums={bad_checksums} "
            "resyncs={resyncs} reconnects={reconnects}".format(**status),
        )
        run.cancel()
    return 0


async def _stream_odometry(
    client: PioneerClient, args: argparse.Namespace, path: list[Odometry], kicks_before: int
) -> bool:
    """Print every odometry reading (and --drive the base) until --count readings, --for
    seconds or the end; say when the kick went out and the kicker's output came on. Whether
    the kick was told (True when none was asked for)."""
    kick_told = not args.kick
    kicker_mask = 1 << client.config.kicker_bit
    kicker_seen = False
    loop = asyncio.get_running_loop()
    deadline = None if args.for_s is None else loop.time() + args.for_s
    try:
        async with asyncio.timeout_at(deadline):
            async for odo in client.odometry():
                path.append(odo)
                if not kick_told and client.counters["kicks"] > kicks_before:
                    kick_told = True
                    _tell_kick(args, client.config.kicker_bit, client.config.kick_pulse_s)
                print(json.dumps(odo.to_dict()) if args.json else _human(odo), flush=True)
                if odo.digout & kicker_mask and not kicker_seen:
                    kicker_seen = True
                    emit(args, {"kicker": "on", "digout": odo.digout},
                         f"kicker on: the Pioneer reports dout={odo.digout:02X}")  # fmt: skip
                if args.drive is not None:
                    try:
                        client.set_velocity(*args.drive)
                    except DeviceUnavailable:
                        pass  # reconnecting: refused, not queued
                if args.count is not None and len(path) >= args.count:
                    break
    except TimeoutError:
        pass
    return kick_told


def _tell_kick(args: argparse.Namespace, bit: int, pulse_s: float) -> None:
    emit(
        args,
        {"kick": "sent", "kicker_bit": bit, "pulse_s": pulse_s},
        f"kick sent: DIGOUT bit {bit} on for {pulse_s:g} s",
    )


# -- csfd sim-device pioneer --------------------------------------------------------------------


def configure_sim(p: argparse.ArgumentParser) -> None:
    add_sim_options(p)
    p.add_argument("--model", choices=MODEL_NAMES, help="override [pioneer] model")
    p.add_argument("--start-open", action="store_true", help="start OPEN (a client died)")
    p.add_argument("--watchdog-s", type=positive_float, help="override [pioneer.sim] watchdog_s")
    p.add_argument("--counter-modulus", type=int, choices=(4096, 32768), help="XPOS/YPOS wrap")
    p.add_argument(
        "--line-baud",
        type=positive_int,
        metavar="N",
        help="drop bytes the client sends at another rate",
    )
    p.set_defaults(handler=_sim)


def _sim_config(args: argparse.Namespace, base: PioneerConfig) -> PioneerConfig:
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


def _sim(args: argparse.Namespace) -> int:
    from csfd.sim.pioneer import SimulatedPioneerDevice

    config = load_config(args.config_dir, args.robot)
    pioneer = _sim_config(args, config.pioneer)
    world = sim_world(config)
    dev = SimulatedPioneerDevice(
        world,
        config.robot.name,
        pioneer,
        tcp_port=args.tcp,
        faults=faults(args, garbage_prefix=P2OS_LOOKALIKE),
        vanish=args.vanish,
        line_baud=args.line_baud,
    )
    model = dev.sim.params.subclass
    banner = ({"model": model}, f"simulated Pioneer ({model})")
    return asyncio.run(serve(dev, args, banner, _sim_line))


def _sim_line(st: dict[str, object]) -> str:
    pose = st["pose"]
    assert isinstance(pose, dict)
    return (
        f"{st['state']}: x={pose['x_m']:.3f} y={pose['y_m']:.3f} "
        f"th={pose['theta_rad']:.3f} v={st['v_m_s']:.2f} packets={st['packets']}"
    )
