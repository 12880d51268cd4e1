"""From a `[teamnet]` section to a zenoh session configuration (peer, client or router).

Security (docs/security.md). The shipped default is `tls = "mtls"` + `acl = true` (the
sender bound to its identity, below), with usrpwd on top; `readers` may write nothing in
every mode (`acl_rules`, or `reader_rules` without acl). The settings:

* `usrpwd`: zenoh's user/password authentication. Only a holder of a line of the team's
  credentials file can open a link, so outsiders can neither publish nor read. It proves the
  connecting side to the listening side only (the listener never proves itself, verified with
  zenoh 1.10: a connecting node's access control saw no user name on the link), and every
  robot holds the whole dictionary, so it authenticates *membership*, not *which* robot.
* `tls`/`mtls`: encrypted links checked against the team's private CA; with mutual TLS both
  sides present a certificate whose common name (CN) is the robot's name, on both ends of
  every link (verified both ways).
* `acl` (needs mtls): zenoh's access control on every node allows the robot named by a
  certificate to write (put, liveliness token, queryable, reply) only below
  `csf/<team>/<robot>/` (and the certificate named `referee` to put only on
  `csf/<team>/referee`), and everyone of the team (and the configured readers) to read.
  Combined with the node's check that a payload's `src` equals the key's robot, a message is
  accepted only from the robot whose private key made the link: the sender is *bound to the
  authenticated identity*. We chose this over per-message signatures because it costs no
  bytes per message (an Ed25519 signature alone is 64 bytes of a 300-byte budget), no CPU
  per message in Python, and reuses the key material the links need anyway; forged traffic
  is dropped inside zenoh before it reaches Python. Peers do not relay for each other, so
  every sample arrives over its origin's own link. Through a router, the router enforces
  the same rules on its clients' links.
"""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Final, Literal

import zenoh

# SecurityConfigError is re-exported: callers of zenoh_config catch it from here.
from teamnet.config import SecurityConfigError as SecurityConfigError
from teamnet.config import TeamnetConfig, files_problem, read_credentials
from teamnet.keys import REFEREE_NAME, ROOT, check_name, referee_key, robot_prefix

ZenohMode = Literal["peer", "client", "router"]

_KEEP_ALIVES_PER_LEASE: Final = 4  # zenoh's default ratio; a lost keep-alive is not a loss
# Reconnect quickly after a teammate restarts (default: 1 s doubling to 4 s).
_RETRY: Final = {"period_init_ms": 200, "period_max_ms": 1000, "period_increase_factor": 2}
_WRITE: Final = ["put", "delete", "liveliness_token", "declare_queryable", "reply"]
_READ: Final = ["declare_subscriber", "query", "declare_liveliness_subscriber", "liveliness_query"]
_ALL: Final = _WRITE + _READ


_LOGGER = logging.getLogger(__name__)

RUNTIME_ENV: Final = "ZENOH_RUNTIME"


def runtime_spec(threads: int) -> str:
    """zenoh's runtime parameters (RON, as its ZENOH_RUNTIME environment variable) that run
    all of zenoh's runtimes (app, rx, tx, acc, net) on `threads` worker threads."""
    rest = ", ".join(f"{name}: (handover: app)" for name in ("rx", "tx", "acc", "net"))
    return f"(app: (worker_threads: {threads}), {rest})"


def use_runtime_threads(threads: int) -> str | None:
    """Make this process's zenoh run on `threads` worker threads (0: zenoh's defaults, two
    rx and one each of app, tx, acc, net). zenoh reads ZENOH_RUNTIME once, when its first
    session in the process opens: call this before that. A ZENOH_RUNTIME already set in
    the environment wins (an operator's override). Returns the value in effect."""
    current = os.environ.get(RUNTIME_ENV)
    if current is None and threads > 0:
        current = os.environ[RUNTIME_ENV] = runtime_spec(threads)
        _LOGGER.debug("teamnet: %s=%s", RUNTIME_ENV, current)
    return current


def _resolve(base_dir: Path, name: str) -> str:
    p = Path(name)
    return str(p if p.is_absolute() else base_dir / p)


ROUTER_NAME: Final = "router"  # the CN (and user) of a `csfd router`


def acl_rules(
    team: str, writers: Sequence[str], readers: Sequence[str], relays: Sequence[str] = ()
) -> dict[str, Any]:
    """zenoh access control: each writer writes only below its own prefix; only the
    referee's certificate puts on the team's referee key; all may read; a relay (the router
    a client node connects to, which checks its own clients) may forward anything of the
    team."""
    if REFEREE_NAME in writers:  # its prefix `csf/<team>/referee/**` covers the referee key
        raise SecurityConfigError(f"no robot may be named {REFEREE_NAME!r}: it is the referee's")
    rules: list[dict[str, Any]] = [
        {
            "id": "egress",
            "messages": _ALL,
            "flows": ["egress"],
            "permission": "allow",
            "key_exprs": ["**"],
        },
        {
            "id": "read",
            "messages": _READ,
            "flows": ["ingress"],
            "permission": "allow",
            "key_exprs": [f"{ROOT}/{check_name(team, 'team')}/**"],
        },
    ]
    subjects: list[dict[str, Any]] = [{"id": "anyone"}]
    policies: list[dict[str, Any]] = [{"rules": ["egress"], "subjects": ["anyone"]}]
    for name in writers:
        rules.append(
            {
                "id": f"write-{name}",
                "messages": _WRITE,
                "flows": ["ingress"],
                "permission": "allow",
                "key_exprs": [robot_prefix(team, name)],
            }
        )
        subjects.append({"id": f"robot-{name}", "cert_common_names": [name]})
        policies.append({"rules": [f"write-{name}", "read"], "subjects": [f"robot-{name}"]})
    rules.append(
        {
            "id": "write-referee",
            "messages": ["put"],
            "flows": ["ingress"],
            "permission": "allow",
            "key_exprs": [referee_key(team)],
        }
    )
    subjects.append({"id": "referee", "cert_common_names": [REFEREE_NAME]})
    policies.append({"rules": ["write-referee", "read"], "subjects": ["referee"]})
    if relays:
        rules.append(
            {
                "id": "relay",
                "messages": _WRITE,
                "flows": ["ingress"],
                "permission": "allow",
                "key_exprs": [f"{ROOT}/{team}/**"],
            }
        )
        subjects.append({"id": "relays", "cert_common_names": list(relays)})
        policies.append({"rules": ["relay", "read"], "subjects": ["relays"]})
    if readers:
        subjects.append({"id": "readers", "cert_common_names": list(readers)})
        policies.append({"rules": ["read"], "subjects": ["readers"]})
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }


def reader_rules(
    readers: Sequence[str], *, by_certificate: bool, by_user: bool
) -> dict[str, Any] | None:
    """zenoh access control without identity binding (no `acl`): everything is allowed but
    writing by the readers, named by certificate (mtls) and by user name (usrpwd). None: no
    authentication names anyone, so there is no reader to refuse.

    A user name is known to the listening side of a link only, so with usrpwd alone a reader
    is refused where it connects to a robot (as `csfd team watch` and the zenoh CLI do), not
    on a link a robot opened to it; mtls names both ends."""
    subjects: list[dict[str, Any]] = []
    if by_certificate:
        subjects.append({"id": "reader-certificates", "cert_common_names": list(readers)})
    if by_user:
        subjects.append({"id": "reader-users", "usernames": list(readers)})
    if not readers or not subjects:
        return None
    deny = {
        "id": "readers-write-nothing",
        "messages": _WRITE,
        "flows": ["ingress"],
        "permission": "deny",
        "key_exprs": ["**"],
    }
    return {
        "enabled": True,
        "default_permission": "allow",  # explicit denies win over it
        "rules": [deny],
        "subjects": subjects,
        "policies": [{"rules": [deny["id"]], "subjects": [s["id"] for s in subjects]}],
    }


def zenoh_config(
    cfg: TeamnetConfig,
    *,
    team: str,
    user: str,
    roster: Sequence[str],
    base_dir: Path,
    mode: ZenohMode | None = None,
) -> zenoh.Config:
    """The zenoh configuration of one node of the team.

    `user` names this node (robot name, "router", or a reader); `roster` lists the robots
    allowed to write; `base_dir` anchors the relative file names of the section.
    """
    mode = mode or cfg.mode
    # TeamnetConfig refuses inconsistent security settings when it is made (tls endpoints,
    # acl only with mtls): see teamnet.config.security_problem.
    problem = files_problem(cfg, user, base_dir)
    if problem is not None:  # zenoh would fail later, or (connecting only) link to no one
        raise SecurityConfigError(f"{problem[0]}: {problem[1]}")
    c = zenoh.Config()

    def put(key: str, value: Any) -> None:
        c.insert_json5(key, json.dumps(value))

    put("mode", mode)
    put("listen/endpoints", list(cfg.listen))
    put("connect/endpoints", list(cfg.connect))
    if mode != "client":
        put("connect/retry", _RETRY)
    put("scouting/multicast/enabled", cfg.multicast_scouting)
    put("scouting/multicast/interface", cfg.multicast_interface)
    put("transport/link/tx/lease", int(round(cfg.lease_s * 1000)))
    put("transport/link/tx/keep_alive", _KEEP_ALIVES_PER_LEASE)
    put("metadata", {"team": team, "name": user})
    if cfg.usrpwd:
        cred_path = Path(_resolve(base_dir, cfg.credentials_file))
        users = read_credentials(cred_path)
        me = cfg.user or user  # files_problem made sure it has a line
        put(
            "transport/auth/usrpwd",
            {"user": me, "password": users[me], "dictionary_file": str(cred_path)},
        )
    if cfg.tls != "off":
        tls: dict[str, Any] = {"root_ca_certificate": _resolve(base_dir, cfg.tls_root_ca)}
        if cfg.tls_certificate:
            me = cfg.user or user
            crt = _resolve(base_dir, cfg.tls_certificate.replace("{name}", me))
            key = _resolve(base_dir, cfg.tls_private_key.replace("{name}", me))
            tls.update(
                listen_certificate=crt,
                listen_private_key=key,
                connect_certificate=crt,
                connect_private_key=key,
            )
        tls["enable_mtls"] = cfg.tls == "mtls"
        put("transport/link/tls", tls)
    # No shared memory: teammates are on other machines, and our messages are far below its
    # size threshold anyway.
    put("transport/shared_memory/enabled", False)
    if cfg.acl:
        relays = (ROUTER_NAME,) if mode == "client" else ()
        put("access_control", acl_rules(team, roster, cfg.readers, relays))
    else:
        rules = reader_rules(cfg.readers, by_certificate=cfg.tls == "mtls", by_user=cfg.usrpwd)
        if rules is not None:
            put("access_control", rules)
    return c
