"""The `[teamnet]` configuration section (defaults in etc/defaults.toml, identity per robot).

Declared here, without importing csfd.config: the loader reads the field metadata (bounds,
choices). File paths are relative to the configuration directory.
"""

from __future__ import annotations

import ipaddress
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Final, Literal

from teamnet.errors import TeamnetError
from teamnet.keys import NAME_PATTERN

Mode = Literal["peer", "client"]
Tls = Literal["off", "tls", "mtls"]

# The zenoh link protocols whose address is host:port (the ones a team uses).
IP_PROTOCOLS: Final = ("tcp", "udp", "tls", "quic", "ws")
SECURE_PROTOCOLS: Final = ("tls", "quic")
_HOST_LABEL: Final = re.compile(r"^(?!-)[A-Za-z0-9-]{1,63}(?<!-)$")
_MAX_PORT: Final = 65535


class SecurityConfigError(TeamnetError, ValueError):
    """The security settings cannot work together (named in the message)."""


def endpoint_problem(endpoint: str) -> str | None:
    """What is wrong with a zenoh endpoint `<protocol>/<host>:<port>[?...][#...]` (None: ok).

    Checked when the configuration loads, so a typo fails at once (exit 2) instead of after
    the devices started."""
    proto, sep, rest = endpoint.partition("/")
    if not sep or not proto:
        return f"{endpoint!r} is not an endpoint: expected <protocol>/<host>:<port>"
    if proto not in IP_PROTOCOLS:
        return f"{endpoint!r}: unknown protocol {proto!r} (one of {', '.join(IP_PROTOCOLS)})"
    address = re.split(r"[?#]", rest, maxsplit=1)[0]
    host, colon, port = address.rpartition(":")
    if not colon or not host:
        return f"{endpoint!r}: expected {proto}/<host>:<port>"
    if not port.isdigit() or not 0 <= int(port) <= _MAX_PORT:
        return f"{endpoint!r}: port {port!r} is not a number in [0, {_MAX_PORT}]"
    if host.startswith("[") and host.endswith("]"):
        host = host[1:-1]
        try:
            ipaddress.IPv6Address(host)
        except ValueError:
            return f"{endpoint!r}: {host!r} is not an IPv6 address"
        return None
    try:
        ipaddress.IPv4Address(host)
    except ValueError:
        if host[0].isdigit() and host.replace(".", "").isdigit():
            return f"{endpoint!r}: {host!r} is not an IPv4 address"
        if not all(_HOST_LABEL.fullmatch(label) for label in host.rstrip(".").split(".")):
            return f"{endpoint!r}: {host!r} is not a host name or address"
    return None


def name_problem(name: str) -> str | None:
    """What is wrong with a team, robot or reader name (None: ok): each becomes a chunk of
    the zenoh key space and a certificate's common name."""
    if NAME_PATTERN.fullmatch(name):
        return None
    return f"{name!r} is not a name: 1-32 of a-z, 0-9, '_', '-', starting with a letter or digit"


def _user_problem(name: str) -> str | None:
    return None if name == "" else name_problem(name)


def security_problem(tls: str, acl: bool, endpoints: tuple[str, ...] | list[str]) -> str | None:
    """Why these security settings cannot work together (None: they can)."""
    if tls != "off":
        for ep in endpoints:
            if not ep.startswith(tuple(f"{p}/" for p in SECURE_PROTOCOLS)):
                return f"teamnet.tls = {tls!r} but endpoint {ep!r} is not tls/ or quic/"
    if acl and tls != "mtls":
        return (
            "teamnet.acl needs teamnet.tls = 'mtls': only certificates name the robot on "
            "both ends of a link (user/password proves the connecting side only)"
        )
    return None


@dataclass(frozen=True, slots=True)
class TeamnetConfig:
    # "peer": the robots form a mesh on one LAN (default); "client": through a `csfd router`.
    mode: Mode
    # Where this robot listens (per robot), e.g. "tcp/0.0.0.0:7447" or "tls/0.0.0.0:7447".
    listen: tuple[str, ...] = field(metadata={"check": endpoint_problem})
    # Endpoints to connect to: teammates (peer mode, besides scouting) or the router (client).
    connect: tuple[str, ...] = field(metadata={"check": endpoint_problem})
    # Multicast scouting finds teammates on the LAN (the field WLAN); off for tests.
    multicast_scouting: bool
    # The interface scouting uses: "auto" or an interface name such as "wlan0".
    multicast_interface: str
    # zenoh's link lease: a teammate that goes silent (frozen, out of range) is declared gone
    # after about this long. Must be the same on every robot: the leaving robot's lease counts.
    lease_s: float = field(metadata={"min": 0.2, "max": 30.0})
    # A teammate's data older than this is absent for consumers (the liveliness view lags).
    stale_after_s: float = field(metadata={"min": 0.05, "max": 10.0})
    # The status snapshot is also published this often (the queryable answers any time).
    status_period_s: float = field(metadata={"min": 0.1, "max": 60.0})
    # Received payloads longer than this are dropped unread.
    max_message_bytes: int = field(metadata={"min": 256, "max": 65536})
    # Samples held per teammate key until the event loop reads (a ring each, so a flooded key
    # cannot push another's out); the oldest go first.
    inbox_size: int = field(metadata={"min": 8, "max": 100000})
    # Worker threads of zenoh's runtime in this process (one runtime for receiving, sending,
    # accepting and the rest); 0: zenoh's defaults (six threads). The environment variable
    # ZENOH_RUNTIME, when set, wins. One thread carries a team of four at 10 Hz with the
    # fewest thread wake-ups (see `csfd bench teamnet`).
    zenoh_threads: int = field(metadata={"min": 0, "max": 16})
    # zenoh user/password authentication: only holders of the team's credentials can link.
    usrpwd: bool
    # This node's user name; empty: the robot's name.
    user: str = field(metadata={"check": _user_problem})
    # "user:password" lines: this node's own password and the accepted users (a secret).
    credentials_file: str
    # "tls": encrypted links, the other side's certificate checked against `tls_root_ca`;
    # "mtls": both sides present certificates (the certificate's CN is the robot's name).
    tls: Tls
    tls_root_ca: str
    # This node's certificate and key; `{name}` stands for the node's name (robot, "router",
    # or the reader's user), so one line in etc/team.toml serves every node.
    tls_certificate: str
    tls_private_key: str
    # With mtls: zenoh's access control on every node lets the robot named by a certificate
    # write only below csf/<team>/<that robot>/ (the sender is bound to its identity).
    acl: bool
    # Node names allowed to read the team's key space but write nothing (inspection tools
    # such as the zenoh CLI or `csfd team watch`): certificate names with mtls, user names
    # with usrpwd; every receiving node refuses their writes in both modes.
    readers: tuple[str, ...] = field(metadata={"check": name_problem})

    def __post_init__(self) -> None:
        problem = security_problem(self.tls, self.acl, (*self.listen, *self.connect))
        if problem is not None:
            raise SecurityConfigError(problem)


def node_files(cfg: TeamnetConfig, node: str, base_dir: Path) -> list[tuple[str, Path]]:
    """The files node `node` opens with these settings, as (the key naming it, its path):
    the credentials with usrpwd; the CA, certificate and key with tls."""
    me = cfg.user or node
    names = [("teamnet.credentials_file", cfg.credentials_file)] if cfg.usrpwd else []
    if cfg.tls != "off":
        names.append(("teamnet.tls_root_ca", cfg.tls_root_ca))
        if cfg.tls_certificate:
            names.append(("teamnet.tls_certificate", cfg.tls_certificate))
            names.append(("teamnet.tls_private_key", cfg.tls_private_key))
    # An absolute name stays as it is under `/`.
    return [(key, base_dir / name.replace("{name}", me)) for key, name in names]


def read_credentials(path: Path) -> dict[str, str]:
    """The `user:password` lines of a credentials file."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise SecurityConfigError(f"{path}: cannot read the credentials file ({e})") from None
    users: dict[str, str] = {}
    for n, line in enumerate(text.splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        user, sep, password = line.partition(":")
        if not sep or not user or not password:
            raise SecurityConfigError(f"{path}:{n}: expected `user:password`")
        users[user] = password
    return users


def files_problem(cfg: TeamnetConfig, node: str, base_dir: Path) -> tuple[str, str] | None:
    """What is wrong with the files of `node_files` (a file missing, or the credentials
    without the node's line), as (the key naming the file, what to say); None: nothing."""
    for key, path in node_files(cfg, node, base_dir):
        if not path.is_file():
            if key == "teamnet.credentials_file":
                how = "one `user:password` line per node: see zenoh/README.md"
            else:
                how = (
                    "make the team's certificates with `make setup` or "
                    f"`csfd team certs --config-dir {base_dir} --out {path.parent}`"
                )
            return key, f"no such file: {path} ({how})"
        if key == "teamnet.credentials_file":
            me = cfg.user or node
            try:
                users = read_credentials(path)
            except SecurityConfigError as e:
                return key, str(e)
            if me not in users:
                return key, f"{path} has no line for user {me!r}"
    return None
