"""`csfd status`: the running daemon's status snapshot."""

from __future__ import annotations

import argparse
import asyncio
import json
from typing import Any

from csfd.cli import add_config_dir
from csfd.config import load_config
from csfd.status import request_status, socket_path


def register(sub: argparse._SubParsersAction[Any]) -> None:
    p = sub.add_parser("status", help="print a running daemon's status")
    p.add_argument("--robot", required=True)
    add_config_dir(p)
    p.add_argument("--json", action="store_true", help="print the snapshot as JSON")
    p.set_defaults(handler=handle)


def _ms(v: float | None) -> str:
    return "-" if v is None else f"{v * 1e3:.2f} ms"


def format_status(snap: dict[str, Any]) -> str:
    loop = snap["loop"]
    lines = [
        f"robot {snap['robot']} ({snap['state']}, pid {snap['pid']}), up {snap['uptime_s']:.1f} s",
        f"loop: {loop['cycles']} cycles, {loop['overruns']} overruns, "
        f"{loop['skipped_ticks']} skipped ticks",
        f"  lateness p50 {_ms(loop['lateness_p50_s'])}  p99 {_ms(loop['lateness_p99_s'])}  "
        f"max {_ms(loop['lateness_max_s'])}",
        f"  compute  p50 {_ms(loop['compute_p50_s'])}  p99 {_ms(loop['compute_p99_s'])}  "
        f"max {_ms(loop['compute_max_s'])}",
        "tasks: " + ", ".join(f"{k}={v}" for k, v in snap["tasks"].items()),
    ]
    if not snap["devices"]:
        lines.append("devices: none")
    for name, dev in snap["devices"].items():
        lines.append(f"device {name}: " + ", ".join(f"{k}={v}" for k, v in dev.items()))
    for key, value in snap.items():
        if key not in {"robot", "state", "pid", "uptime_s", "loop", "tasks", "devices", "faults"}:
            lines.append(f"{key}: {json.dumps(value)}")
    return "\n".join(lines)


def handle(args: argparse.Namespace) -> int:
    config = load_config(args.config_dir, args.robot)
    path = socket_path(config.status.socket_dir, args.robot)
    snap = asyncio.run(request_status(path, config.status.request_timeout_s))
    print(json.dumps(snap, indent=2) if args.json else format_status(snap))
    return 0
