"""`csfd view`: the team live over the Foxglove WebSocket protocol, or a match's logs played
back through the same server (docs/view.md).

    csfd view [--connect EP ...] [--host 127.0.0.1] [--port 8765] [--truth SOCKET]
              [--config-dir DIR]
    csfd view --replay DIR|FILE [--rate R] [--port 8765]
    csfd view ... --snapshot FILE.png [--seconds S]

Open the Foxglove app (or Lichtblick), connect to ws://HOST:PORT, and import the layout
etc/foxglove/layout.json. The server binds 127.0.0.1 unless `--host` opens it. A line on
stdout says where it serves; Ctrl-C (SIGINT, SIGTERM) stops it, exit 0.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import signal
import sys
from collections.abc import Callable, Coroutine
from pathlib import Path
from typing import Any

from csfd.cliargs import add_config_dir, non_negative_float, positive_float, writable_file

MAX_PORT = 65535
DEFAULT_PORT = 8765


def view_port(text: str) -> int:
    """A TCP port, or 0 (the system picks a free one)."""
    try:
        value = int(text)
    except ValueError:
        value = -1
    if not 0 <= value <= MAX_PORT:
        raise argparse.ArgumentTypeError(f"must be a TCP port in [0, {MAX_PORT}], got {text}")
    return value


def configure(p: argparse.ArgumentParser) -> None:
    add_config_dir(p)
    p.add_argument(
        "--connect", action="append", default=[], metavar="ENDPOINT",
        help="a robot's (or the router's) endpoint, repeated; default: every member's "
        "listening endpoint in the configuration, and multicast scouting as configured",
    )  # fmt: skip
    p.add_argument(
        "--host", default="127.0.0.1", help="the address to serve on (default: loopback)"
    )
    p.add_argument(
        "--port", type=view_port, default=DEFAULT_PORT, help="the WebSocket port (0: any free one)"
    )
    p.add_argument("--truth", type=Path, metavar="SOCKET",
                   help="the simulated world's ground-truth socket (from csfd match)")  # fmt: skip
    p.add_argument("--rate-hz", type=positive_float, default=10.0, help="scene updates per second")
    p.add_argument("--no-multicast", action="store_true", help="no multicast scouting")
    p.add_argument("--replay", type=Path, metavar="DIR|FILE",
                   help="play a match's MCAP logs back (all files under DIR, by time)")  # fmt: skip
    p.add_argument("--rate", type=positive_float, default=1.0,
                   help="replay speed (1: real time, 2: twice as fast)")  # fmt: skip
    p.add_argument("--snapshot", type=writable_file, metavar="FILE.png",
                   help="draw the scene after --seconds (or a replay's end), and stop")  # fmt: skip
    p.add_argument("--seconds", type=non_negative_float, default=0.0,
                   help="stop after this long (0: until Ctrl-C; a live --snapshot: 2)")  # fmt: skip
    p.set_defaults(handler=handle)


async def _until_stopped(main: Coroutine[Any, Any, None], seconds: float) -> None:
    """Run `main` until it ends, SIGINT/SIGTERM, or `seconds` (0: no bound)."""
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    task = asyncio.ensure_future(main)
    stopper = asyncio.ensure_future(stop.wait())
    try:
        await asyncio.wait([task, stopper], timeout=seconds or None,
                           return_when=asyncio.FIRST_COMPLETED)  # fmt: skip
    finally:
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.remove_signal_handler(sig)
        stopper.cancel()
        if not task.done():
            task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task  # its errors (ViewError: one line) go to the caller


def _replay(args: argparse.Namespace, ready: Callable[[Any, str], None]) -> int:
    from csfd.view.replay import Player, replay

    players: list[Player] = []

    def started(server: Any, files: int, player: Player) -> None:
        players.append(player)
        ready(server, f"replaying {files} files of {args.replay}")

    def done(player: Player) -> None:
        then = "drawing the scene" if args.snapshot else "serving until stopped"
        print(f"csfd view: end of the logs ({player.forwarded} messages, {player.scenes} "
              f"scenes); {then}", flush=True)  # fmt: skip

    main = replay(args.replay, args.config_dir, args.host, args.port, args.rate, started, done,
                  keep_serving=args.snapshot is None)  # fmt: skip
    asyncio.run(_until_stopped(main, args.seconds))
    if args.snapshot is None:
        return 0
    shown = players[0].snapshot() if players else None
    if shown is None:
        print("csfd view: no scene to draw (nothing was replayed)", file=sys.stderr)
        return 1
    from csfd.plotting.view import plot_scene

    plot_scene(shown, players[0].geometry, args.snapshot)
    return 0


def handle(args: argparse.Namespace) -> int:
    from csfd.view.live import LiveOptions, field_of, serve_live
    from csfd.view.server import ViewServer

    def ready(server: ViewServer, where: str) -> None:
        print(f"csfd view: ws://{server.host}:{server.port} ({where})", flush=True)

    if args.replay is not None:
        return _replay(args, ready)
    options = LiveOptions(
        args.config_dir, tuple(args.connect), args.host, args.port, args.truth, args.rate_hz,
        multicast=not args.no_multicast,
    )  # fmt: skip
    snapshot: list[Any] = []

    def live_ready(server: ViewServer, node: Any) -> None:
        ready(server, f"observer of team {node.team}: {', '.join(node.roster)}")

    seconds = args.seconds or (2.0 if args.snapshot else 0.0)
    asyncio.run(_until_stopped(serve_live(options, live_ready, snapshot.append), seconds))
    if args.snapshot is not None:
        from csfd.plotting.view import plot_scene
        from csfd.view.scene import scene

        if not snapshot:
            print("csfd view: no scene to draw (the view did not start)", file=sys.stderr)
            return 1
        geometry, goal = field_of(args.config_dir)
        plot_scene(scene(snapshot[-1], geometry, goal), geometry, args.snapshot)
    return 0
