"""`csfd router`: a zenoh router for the team (coach station, or more than one LAN).

zenohd is not on PyPI (docs/reference/stack.md 2.4), so the router is a zenoh-python
session in "router" mode. Its security settings are the team's `[teamnet]` section
(etc/defaults.toml + etc/team.toml): user/password (user "router" in the credentials file),
TLS/mTLS with the router's own certificate (CN "router"), and with `acl` the same rule as on
every robot: a robot may write only below its own key prefix. Robots use it with
`teamnet.mode = "client"` and `connect = [<router endpoint>]`.
"""

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import json
import logging
import signal
from typing import TYPE_CHECKING, Any

from csfd.cliargs import add_config_dir
from csfd.errors import UsageError

if TYPE_CHECKING:
    import zenoh

_LOGGER = logging.getLogger(__name__)

# Opening a listening session takes milliseconds; longer means the port or a file is wrong.
OPEN_TIMEOUT_S = 10.0
# Closing takes about a millisecond; a router that cannot close is reported, not awaited.
CLOSE_TIMEOUT_S = 5.0


def configure(p: argparse.ArgumentParser) -> None:
    add_config_dir(p)
    p.add_argument(
        "--listen",
        action="append",
        metavar="ENDPOINT",
        help="endpoint to listen on, repeatable (default: teamnet.listen of etc/)",
    )
    p.add_argument(
        "--connect", action="append", metavar="ENDPOINT", help="another router, repeatable"
    )
    p.add_argument("--certificate", default="", help="the router's TLS certificate (CN router)")
    p.add_argument("--private-key", default="", help="its private key")
    p.add_argument(
        "--no-multicast", action="store_true", help="no multicast scouting (tests, routed WANs)"
    )
    p.add_argument("--json", action="store_true", help="print the start line as JSON")
    p.set_defaults(handler=handle)


def router_config(args: argparse.Namespace) -> tuple[zenoh.Config, dict[str, Any]]:
    # zenoh and the team's settings only once the work starts: --help stays light.
    from csfd.config import build_section, load_layers
    from teamnet.config import TeamnetConfig
    from teamnet.zconfig import ROUTER_NAME, SecurityConfigError, zenoh_config

    merged, origin = load_layers(args.config_dir, None)
    file = origin.get("teamnet.mode", str(args.config_dir / "defaults.toml"))
    cfg: TeamnetConfig = build_section(TeamnetConfig, merged.get("teamnet", {}), file)
    team = merged.get("team", {})
    name, members = str(team.get("name", "")), [str(m) for m in team.get("members", [])]
    try:
        # Inside: endpoints from the command line must suit teamnet.tls too.
        cfg = dataclasses.replace(
            cfg,
            listen=tuple(args.listen or cfg.listen),
            connect=tuple(args.connect or ()),
            user=ROUTER_NAME,
            tls_certificate=args.certificate or cfg.tls_certificate,
            tls_private_key=args.private_key or cfg.tls_private_key,
            multicast_scouting=cfg.multicast_scouting and not args.no_multicast,
        )
        zc = zenoh_config(
            cfg,
            team=name,
            user=ROUTER_NAME,
            roster=members,
            base_dir=args.config_dir,
            mode="router",
        )
    except (SecurityConfigError, ValueError) as e:
        raise UsageError(str(e)) from None
    info = {"team": name, "members": members, "listen": list(cfg.listen), "tls": cfg.tls}
    return zc, info


async def serve(zc: zenoh.Config, info: dict[str, Any], as_json: bool) -> None:
    import zenoh

    from csfd.runinfo import run_info

    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    try:
        async with asyncio.timeout(OPEN_TIMEOUT_S):
            session = await asyncio.to_thread(zenoh.open, zc)
    except zenoh.ZError as e:
        raise UsageError(f"cannot start the router: {e}") from None
    try:
        info = {**info, "zid": str(session.zid())}
        if as_json:
            print(json.dumps({"router": info, "run": run_info().as_dict()}), flush=True)
        else:
            print(
                f"router {info['zid']} for team {info['team']} on {', '.join(info['listen'])}",
                flush=True,
            )
        await stop.wait()
    finally:
        try:
            async with asyncio.timeout(CLOSE_TIMEOUT_S):
                await asyncio.to_thread(session.close)
        except TimeoutError:
            _LOGGER.error("the router session did not close in %.0f s", CLOSE_TIMEOUT_S)


def handle(args: argparse.Namespace) -> int:
    zc, info = router_config(args)
    asyncio.run(serve(zc, info, args.json))
    return 0
