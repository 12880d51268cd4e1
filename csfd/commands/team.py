"""`csfd team run`: the whole team (csfd.teamrun).

`csfd team watch`: a live table of the teammates, read from the team's zenoh traffic.

`csfd team certs`: the team's CA and a certificate per robot, router, referee and reader (mtls).

The watcher is a silent observer (it announces and publishes nothing) that logs in as the
user "watch" of the credentials file (with mtls: a certificate named in teamnet.readers).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import dataclasses
import json
import statistics
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from csfd.cliargs import (
    add_config_dir,
    add_plot,
    non_negative_float,
    positive_float,
    positive_int,
)
from csfd.errors import UsageError
from csfd.model.field import FieldGeometry
from csfd.runinfo import with_run_line

if TYPE_CHECKING:
    from teamnet.node import Teammate, TeamNode

# The handlers import what they need (zenoh, the config's sections, cryptography), so that
# `csfd team --help` and a bad option need none of it.

WATCH_USER = "watch"


def configure(p: argparse.ArgumentParser) -> None:
    team_sub = p.add_subparsers(dest="team_command", required=True, metavar="SUBCOMMAND")
    w = team_sub.add_parser("watch", help="live table of the teammates")
    add_config_dir(w)
    w.add_argument(
        "--connect",
        action="append",
        metavar="ENDPOINT",
        help="a robot's or the router's endpoint (client mode); repeated, a peer linked to "
        "each (every robot listed is heard); default: peer mode as in etc/",
    )
    w.add_argument("--user", default=WATCH_USER, help="user name in the credentials file")
    w.add_argument("--interval-s", type=positive_float, default=0.5, help="refresh period")
    w.add_argument(
        "--seconds",
        type=non_negative_float,
        default=0.0,
        help="stop after this long (0: until Ctrl-C)",
    )
    w.add_argument("--once", action="store_true", help="print one table after --seconds")
    w.add_argument("--no-multicast", action="store_true", help="no multicast scouting")
    w.add_argument("--json", action="store_true", help="print each snapshot as one JSON line")
    add_plot(w, "draw the last snapshot on the field")
    w.set_defaults(handler=with_run_line(handle))  # --json: a first line {"run": ...}
    r = team_sub.add_parser("run", help="run every robot of the team, one daemon process each")
    add_config_dir(r)
    r.add_argument("--sim", action="store_true", help="simulated devices under every daemon")
    r.add_argument("--robots", nargs="+", metavar="NAME", help="a subset of team.members")
    r.add_argument("--duration", type=positive_float, metavar="S", help="stop after S seconds")
    r.add_argument("--log-format", choices=("human", "json"), help="override [log] format")
    r.set_defaults(handler=handle_run)
    c = team_sub.add_parser(
        "certs", help="make the team's CA and certificates for mutual TLS (teamnet.tls = mtls)"
    )
    add_config_dir(c)
    c.add_argument(
        "--out", type=Path, required=True, help="directory for ca.pem, ca.key, NAME.crt/.key"
    )
    c.add_argument(
        "--host",
        action="append",
        default=[],
        metavar="NAME=ADDR",
        help="an address or host name NAME is reached at (repeat; localhost is always in)",
    )
    c.add_argument(
        "--reader",
        action="append",
        default=[],
        metavar="NAME",
        help=f"a read-only certificate besides teamnet.readers and {WATCH_USER!r}",
    )
    c.add_argument("--days", type=positive_int, default=365, help="validity of each certificate")
    c.set_defaults(handler=handle_certs)


def handle_run(args: argparse.Namespace) -> int:
    from csfd.config import load_layers
    from csfd.teamrun import check_team, refuse_if_running, run_team

    merged, _ = load_layers(args.config_dir, None)
    members = list(merged.get("team", {}).get("members", []))
    robots = args.robots or members
    unknown = [r for r in robots if r not in members]
    if unknown:
        raise UsageError(f"not in team.members {members}: {', '.join(unknown)}")
    # The whole team is checked before any robot starts: a broken file or a team already
    # running is one line and exit 2, not a partial team.
    refuse_if_running(check_team(args.config_dir, robots))
    daemon_args = [
        *(["--sim"] if args.sim else []),
        *(["--duration", str(args.duration)] if args.duration else []),
        *(["--log-format", args.log_format] if args.log_format else []),
    ]
    codes = asyncio.run(run_team(args.config_dir, robots, daemon_args))
    for robot, code in codes.items():
        print(f"{robot}: exit {code}", file=sys.stderr)
    return 0 if all(c == 0 for c in codes.values()) else 1


def _hosts(specs: list[str], names: list[str]) -> dict[str, list[str]]:
    hosts: dict[str, list[str]] = {}
    for spec in specs:
        name, sep, addr = spec.partition("=")
        if not sep or not addr:
            raise UsageError(f"--host {spec!r}: expected NAME=ADDR, e.g. alpha=10.0.0.12")
        if name not in names:
            raise UsageError(f"--host {spec!r}: {name!r} is not one of {names}")
        hosts.setdefault(name, []).append(addr)
    return hosts


def handle_certs(args: argparse.Namespace) -> int:
    from csfd.config import load_layers
    from teamnet.keys import REFEREE_NAME
    from teamnet.pki import CA_CERTIFICATE, CA_KEY, PkiError, TeamCA, files_for
    from teamnet.zconfig import ROUTER_NAME

    merged, _ = load_layers(args.config_dir, None)
    members = [str(m) for m in merged.get("team", {}).get("members", [])]
    readers = [str(r) for r in merged.get("teamnet", {}).get("readers", [])]
    names = list(dict.fromkeys([*members, ROUTER_NAME, REFEREE_NAME, WATCH_USER, *readers,
                                *args.reader]))  # fmt: skip
    hosts = _hosts(args.host, names)
    out: Path = args.out
    try:
        if (out / CA_CERTIFICATE).exists():
            ca = TeamCA.load(out)
            print(f"team CA: {ca.root} (existing)")
        else:
            ca = TeamCA.create(out, f"{merged.get('team', {}).get('name', 'csf')}-team-ca")
            print(f"team CA: {ca.root} (new; keep {out / CA_KEY} off the robots)")
        for name in names:
            files = files_for(out, name)
            if files.certificate.exists() and files.private_key.exists():
                print(f"{name}: {files.certificate} (existing, kept)")
                continue
            ca.issue(name, hosts.get(name, ()), args.days)
            print(f"{name}: {files.certificate}, {files.private_key}")
    except PkiError as e:
        raise UsageError(str(e)) from None
    where = out.resolve()  # config paths are relative to etc/, not to where this ran
    print(
        "The shipped [teamnet] (tls = mtls, acl = true) reads them from zenoh/pki/ in the "
        "configuration directory; elsewhere set in team.toml [teamnet]: "
        f'tls_root_ca = "{where / CA_CERTIFICATE}", '
        f'tls_certificate = "{where}/{{name}}.crt", tls_private_key = "{where}/{{name}}.key".'
    )
    return 0


def _r(v: float | None, nd: int = 2) -> float | None:
    return None if v is None else round(v, nd)


def snapshot(node: TeamNode) -> dict[str, Any]:
    """What the table shows, as JSON-like data (all roster members, absent ones too)."""
    mates = node.teammates()
    st = node.status()
    out: dict[str, Any] = {}
    for name in sorted(node.roster):
        m: Teammate | None = mates.get(name)
        link = st["teammates"][name]
        row: dict[str, Any] = {
            "present": link["present"],
            "received": link["received"],
            "loss_ratio": link["loss_ratio"],
            "last_rx_age_s": link["last_rx_age_s"],
            "pose": None,
            "pose_sigma": None,
            "ball": None,
            "ball_v": None,
            "ball_sigma_m": None,
            "ball_age_s": None,
            "players": None,
            "obs_age_s": None,
            "role": None,
            "wants": None,
            "utilities": None,
            "util_age_s": None,
            "skill": _skill(node.teammate_status(name)),
            "latency_ms": _latency_to(name, node),
        }
        if m is not None and m.observation is not None:
            p = m.observation.pose.pose
            row["pose"] = [_r(p.x_m), _r(p.y_m), _r(p.theta_rad)]
            o = m.observation
            row["pose_sigma"] = [_r(o.pose.sigma_xy_m, 3), _r(o.pose.sigma_theta_rad, 3)]
            row["players"] = len(o.obstacles)
            b = o.ball  # its own camera's: never a teammate's
            if b is not None:
                row["ball"] = [_r(b.position.x_m), _r(b.position.y_m)]
                row["ball_v"] = [_r(b.vx_m_s), _r(b.vy_m_s)]
                row["ball_sigma_m"] = _r(b.sigma_m, 3)
                row["ball_age_s"] = _r(o.stamp_s - b.stamp_s, 3)
            row["obs_age_s"] = _r(m.obs_age_s, 3)
        if m is not None and m.util is not None:
            row["role"] = m.util.role_held
            row["wants"] = m.util.role_wanted
            row["utilities"] = {k: _r(v) for k, v in m.util.utilities.items()}
            row["util_age_s"] = _r(m.util_age_s, 3)
        out[name] = row
    return {"team": node.team, "robots": out, "dropped": st["dropped"]}


def _latency_to(robot: str, node: TeamNode) -> float | None:
    """The one-way latency of `robot`'s messages as its teammates measure it (round trips,
    teamnet.policy; from their periodic status), the median of theirs; None before any."""
    found = []
    for other in node.roster - {robot}:
        status = node.teammate_status(other)
        devices = status.get("devices") if isinstance(status, Mapping) else None
        teamnet = devices.get("teamnet") if isinstance(devices, Mapping) else None
        mates = teamnet.get("teammates") if isinstance(teamnet, Mapping) else None
        link = mates.get(robot) if isinstance(mates, Mapping) else None
        ms = link.get("latency_ms") if isinstance(link, Mapping) else None
        if isinstance(ms, int | float) and not isinstance(ms, bool):
            found.append(float(ms))
    return None if not found else round(statistics.median(found), 1)


def _skill(status: Mapping[str, Any] | None) -> str | None:
    """The skill and its activation from a teammate's periodic status ("GetBall 0.62";
    None before its first status, or when it positions without skills)."""
    control = status.get("control") if isinstance(status, Mapping) else None
    skill = control.get("skill") if isinstance(control, Mapping) else None
    if not isinstance(skill, Mapping) or not isinstance(skill.get("name"), str):
        return None
    activation = skill.get("activation")
    held = " (ball)" if skill.get("have_ball") is True else ""
    if isinstance(activation, int | float):
        return f"{skill['name']} {activation:.2f}{held}"
    return f"{skill['name']}{held}"


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, list):
        return "(" + ", ".join(_fmt(x) for x in v) + ")"
    if isinstance(v, float):
        return f"{v:.2f}"
    return str(v)


def format_table(snap: dict[str, Any]) -> str:
    head = ["robot", "up", "pose x,y,th", "+-xy,th", "ball", "ball v", "+-ball", "players",
            "role", "wants", "skill", "utilities", "obs age", "util age", "rx", "loss",
            "last rx", "lat ms"]  # fmt: skip
    rows = [head]
    for name, r in snap["robots"].items():
        util = r["utilities"]
        rows.append(
            [
                name,
                "yes" if r["present"] else "no",
                _fmt(r["pose"]),
                _fmt(r["pose_sigma"]),
                _fmt(r["ball"]),
                _fmt(r["ball_v"]),
                _fmt(r["ball_sigma_m"]),
                _fmt(r["players"]),
                _fmt(r["role"]),
                _fmt(r["wants"]),
                _fmt(r["skill"]),
                "-" if not util else " ".join(f"{k[:3]}={v:.2f}" for k, v in util.items()),
                _fmt(r["obs_age_s"]),
                _fmt(r["util_age_s"]),
                str(r["received"]),
                f"{r['loss_ratio'] * 100:.0f}%",
                _fmt(r["last_rx_age_s"]),
                _fmt(r["latency_ms"]),
            ]
        )
    widths = [max(len(row[i]) for row in rows) for i in range(len(head))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)) for row in rows]
    dropped = snap["dropped"]
    lines.append(f"team {snap['team']}; dropped: {json.dumps(dropped) if dropped else 'none'}")
    return "\n".join(lines)


def watcher(args: argparse.Namespace) -> TeamNode:
    from csfd.clock import MonotonicClock
    from csfd.config import build_section, load_layers
    from teamnet.config import TeamnetConfig
    from teamnet.errors import TeamnetError
    from teamnet.node import TeamNode
    from teamnet.zconfig import SecurityConfigError

    merged, origin = load_layers(args.config_dir, None)
    file = origin.get("teamnet.mode", str(args.config_dir / "defaults.toml"))
    cfg: TeamnetConfig = build_section(TeamnetConfig, merged.get("teamnet", {}), file)
    team = merged.get("team", {})
    cfg = dataclasses.replace(
        cfg,
        # One endpoint: a client of that robot or router. Several: a peer linked to each (a
        # robot routes only its own messages to a client, so a client of one robot sees one).
        mode=("client" if len(args.connect) == 1 else "peer") if args.connect else cfg.mode,
        listen=(),
        connect=tuple(args.connect or cfg.connect),
        user=args.user,
        multicast_scouting=cfg.multicast_scouting and not args.no_multicast,
    )
    try:
        return TeamNode.from_config(
            cfg,
            team=str(team.get("name", "")),
            robot=args.user,
            roster=[str(m) for m in team.get("members", [])],
            base_dir=args.config_dir,
            clock=MonotonicClock(),
            member=False,
        )
    except (SecurityConfigError, TeamnetError, ValueError) as e:
        raise UsageError(str(e)) from None


async def watch(args: argparse.Namespace) -> None:
    from teamnet.errors import TeamnetError

    node = watcher(args)
    tty = sys.stdout.isatty() and not args.json
    loop = asyncio.get_running_loop()
    end = loop.time() + args.seconds if args.seconds > 0 else None
    try:
        async with node:
            run = asyncio.create_task(node.run(), name="teamnet-watch")
            try:
                while True:
                    await asyncio.sleep(args.interval_s)
                    done = end is not None and loop.time() >= end
                    if args.once and not done:
                        continue
                    snap = snapshot(node)
                    if args.plot is not None:
                        from csfd.plotting.roles import configured_opponent_goal
                        from csfd.plotting.team import plot_team

                        goal = configured_opponent_goal(args.config_dir)
                        plot_team(snap, _field(args), goal, args.plot)
                    if args.json:
                        print(json.dumps(snap), flush=True)
                    else:
                        print(("\x1b[H\x1b[2J" if tty else "") + format_table(snap), flush=True)
                    if done or args.once:
                        return
            finally:
                run.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await run
    except TeamnetError as e:
        raise UsageError(str(e)) from None


def _field(args: argparse.Namespace) -> FieldGeometry:
    from csfd.config import build_section, load_layers

    merged, origin = load_layers(args.config_dir, None)
    file = origin.get("field.length_m", str(args.config_dir / "defaults.toml"))
    geometry: FieldGeometry = build_section(FieldGeometry, merged.get("field", {}), file)
    return geometry


def handle(args: argparse.Namespace) -> int:
    if args.once and args.seconds <= 0:
        args.seconds = 1.5  # time to hear every teammate at least once
    asyncio.run(watch(args))
    return 0
