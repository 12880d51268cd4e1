"""The live view: teamnet, read as the read-only `observer`, and the simulated world's truth
socket, republished through the view's Foxglove server (csfd.view.server).

    asyncio.run(serve_live(LiveOptions(config_dir=ETC)))   # until cancelled

The observer is a silent teamnet node (`member=False`: it announces and publishes nothing)
with its own credential, `observer` (a certificate with mtls, a user with usrpwd), named in
`teamnet.readers`: every robot's zenoh access control lets it subscribe and refuses every
write of it (docs/security.md). It links to every robot's listening endpoint (from etc/, or
`connect`), as a peer, so that it hears each robot over that robot's own link.

Ground truth comes from the world host's Unix socket (csfd.sim.truth; `csfd match --view`
passes it): a local socket only the world host serves, so no robot can write it, and a
match on the field has none.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import json
import logging
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

from csfd.clock import MonotonicClock
from csfd.config import build_section, load_layers, load_team
from csfd.model.field import FieldGeometry
from csfd.view.errors import ViewError
from csfd.view.scene import Scene, TeamFrame, TruthRecord, gone, match_line, scene
from csfd.view.server import TEAM_TOPIC, TRUTH_TOPIC, ChannelSpec, ViewServer, status_topic
from csfd.view.state import team_frame, truth_record
from teamnet.bus import Subscription
from teamnet.config import TeamnetConfig
from teamnet.errors import TeamnetError
from teamnet.node import TeamNode
from teamnet.referee import RefereeReader
from teamnet.zconfig import SecurityConfigError

_LOGGER = logging.getLogger(__name__)

# The field entities are sent again this often (a client that connects later gets them).
FIELD_PERIOD_S: Final = 1.0
# The truth socket: a read gives up after this long without a line, and reconnects after
# this pause; a truth record older than TRUTH_STALE_S is not shown.
TRUTH_READ_TIMEOUT_S: Final = 2.0
TRUTH_RETRY_S: Final = 0.5
TRUTH_STALE_S: Final = 2.0
TRUTH_LINE_LIMIT_BYTES: Final = 1 << 20
_ANY_ADDRESS: Final = ("0.0.0.0", "[::]")
# The view's login: its certificate's CN (and user name), one of the shipped
# `teamnet.readers`, so every robot lets it subscribe and refuses its writes.
OBSERVER_NAME: Final = "observer"
# The observer takes bigger messages than a robot does (a daemon's status, trimmed for its
# team by csfd.team, stays under the robots' 4096 bytes; a larger one would still be shown).
# The bound of teamnet.max_message_bytes.
OBSERVER_MAX_MESSAGE_BYTES: Final = 65536


@dataclass(frozen=True, slots=True)
class LiveOptions:
    config_dir: Path
    connect: tuple[str, ...] = ()  # empty: every member's listening endpoint in etc/
    host: str = "127.0.0.1"
    port: int = 8765
    truth: Path | None = None  # the world host's truth socket
    rate_hz: float = 10.0
    user: str = OBSERVER_NAME
    multicast: bool = True


def member_endpoints(config_dir: Path) -> tuple[str, ...]:
    """Every member's listening endpoints that name an address (not 0.0.0.0: a robot on the
    field WLAN is found by scouting instead)."""
    endpoints: list[str] = []
    for config in load_team(config_dir).values():
        for ep in config.teamnet.listen:
            if not any(f"/{a}:" in ep for a in _ANY_ADDRESS):
                endpoints.append(ep)
    return tuple(dict.fromkeys(endpoints))


def observer_config(options: LiveOptions) -> tuple[TeamnetConfig, str, tuple[str, ...]]:
    """The observer's [teamnet] section, the team's name and its roster."""
    merged, origin = load_layers(options.config_dir, None)
    file = origin.get("teamnet.mode", str(options.config_dir / "defaults.toml"))
    cfg: TeamnetConfig = build_section(TeamnetConfig, merged.get("teamnet", {}), file)
    team = merged.get("team", {})
    connect = options.connect or member_endpoints(options.config_dir)
    cfg = dataclasses.replace(
        cfg,
        # A client of one endpoint (a router, or the one robot); a peer linked to each of
        # several (a robot sends a client only its own messages).
        mode="client" if len(connect) == 1 else "peer",
        listen=(),
        connect=connect,
        user=options.user,
        multicast_scouting=cfg.multicast_scouting and options.multicast,
        max_message_bytes=max(cfg.max_message_bytes, OBSERVER_MAX_MESSAGE_BYTES),
    )
    return cfg, str(team.get("name", "")), tuple(str(m) for m in team.get("members", []))


def observer_node(options: LiveOptions) -> TeamNode:
    """The view's read-only teamnet node; ViewError with one line if it cannot be made."""
    cfg, team, roster = observer_config(options)
    try:
        return TeamNode.from_config(cfg, team=team, robot=options.user, roster=roster,
                                    base_dir=options.config_dir, clock=MonotonicClock(),
                                    member=False)  # fmt: skip
    except (SecurityConfigError, TeamnetError, ValueError) as e:
        raise ViewError(str(e)) from None


def field_of(config_dir: Path) -> tuple[FieldGeometry, str]:
    """The field's geometry and the opponent goal's colour, from etc/."""
    merged, origin = load_layers(config_dir, None)
    file = origin.get("field.length_m", str(config_dir / "defaults.toml"))
    geometry: FieldGeometry = build_section(FieldGeometry, merged.get("field", {}), file)
    return geometry, str(merged.get("vision", {}).get("opponent_goal", "yellow"))


class TruthFeed:
    """The latest ground truth from the world host's socket, reconnecting while it is away."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.latest: TruthRecord | None = None
        self.latest_line: dict[str, Any] | None = None
        self.received_s = -float("inf")  # time.monotonic() of the latest
        self.bad_lines = 0

    def fresh(self) -> TruthRecord | None:
        return self.latest if time.monotonic() - self.received_s <= TRUTH_STALE_S else None

    async def run(self) -> None:
        """Until cancelled."""
        while True:
            try:
                await self._read_once()
            except (OSError, TimeoutError) as e:
                _LOGGER.debug("view: truth socket %s: %s; retrying", self.path, e)
            await asyncio.sleep(TRUTH_RETRY_S)

    async def _read_once(self) -> None:
        reader, writer = await asyncio.wait_for(
            asyncio.open_unix_connection(str(self.path), limit=TRUTH_LINE_LIMIT_BYTES),
            TRUTH_READ_TIMEOUT_S,
        )
        try:
            while line := await asyncio.wait_for(reader.readline(), TRUTH_READ_TIMEOUT_S):
                self._take(line)
        finally:
            writer.close()
            with contextlib.suppress(OSError):
                await writer.wait_closed()

    def _take(self, line: bytes) -> None:
        try:
            raw = json.loads(line)
            if "field" in raw:
                return  # the geometry: the view has its own from etc/
            record = truth_record(raw)
        except (ValueError, ViewError, TypeError) as e:
            self.bad_lines += 1
            if self.bad_lines == 1:
                _LOGGER.warning("view: a bad line on %s (%s); further ones counted", self.path, e)
            return
        self.latest, self.latest_line, self.received_s = record, raw, time.monotonic()


def team_table(
    robots: Mapping[str, Any],
    status: Mapping[str, Mapping[str, Any] | None],
    dropped: Mapping[str, int] | None = None,
) -> dict[str, Any]:
    """The `/team` record: one row per robot heard (for a Table panel), and what the
    observer dropped, by reason."""
    rows = []
    for name in sorted(robots):
        m = robots[name]
        o, u = m.observation, m.util
        loop = (status.get(name) or {}).get("loop", {})
        p99 = loop.get("lateness_p99_s") if isinstance(loop, Mapping) else None
        rows.append(
            {
                "robot": name,
                "x_m": None if o is None else round(o.pose.pose.x_m, 3),
                "y_m": None if o is None else round(o.pose.pose.y_m, 3),
                "theta_rad": None if o is None else round(o.pose.pose.theta_rad, 3),
                "sigma_xy_m": None if o is None else round(o.pose.sigma_xy_m, 3),
                "role": None if u is None else u.role_held,
                "wants": None if u is None else u.role_wanted,
                "skill": getattr(u, "skill", None),
                "ball": None if o is None or o.ball is None
                else [round(o.ball.position.x_m, 3), round(o.ball.position.y_m, 3)],
                "obs_age_s": None if m.obs_age_s is None else round(m.obs_age_s, 3),
                "util_age_s": None if m.util_age_s is None else round(m.util_age_s, 3),
                "loop_lateness_p99_ms": None if p99 is None else round(1000.0 * p99, 2),
            }
        )  # fmt: skip
    return {"robots": rows, "dropped": dict(dropped or {})}


class LivePublisher:
    """One update of the view from the node and the truth feed, every 1/rate_hz."""

    def __init__(
        self,
        server: ViewServer,
        node: TeamNode,
        truth: TruthFeed | None,
        field: tuple[FieldGeometry, str],
        on_frame: Callable[[TeamFrame], None] | None = None,
    ) -> None:
        self.server, self.node, self.truth = server, node, truth
        self.on_frame = on_frame
        self.geometry, self.opponent_goal = field
        self.updates = 0
        self._shown: tuple[str, ...] = ()
        self._field_due_s = -float("inf")
        self._status_sent: dict[str, Mapping[str, Any]] = {}  # robot -> the last status sent
        self._truth_sent: TruthRecord | None = None
        self.referee = RefereeReader(node.team, OBSERVER_MAX_MESSAGE_BYTES)
        self._referee_sub: Subscription | None = None

    def open(self) -> None:
        """Subscribe to the referee's key (the node open)."""
        self._referee_sub = self.node.subscribe(self.referee.key)

    def _match(self) -> str | None:
        """The referee's latest decision as the scoreboard's line (None: none heard)."""
        if self._referee_sub is not None:
            for key, payload, rx_s in self._referee_sub.take():
                self.referee.receive(key, payload, rx_s)
        heard = self.referee.latest(time.monotonic())
        if heard is None:
            return None
        d = heard.decision
        return match_line(d.phase.value, d.half, d.played_s, d.score_us, d.score_them)

    def update(self) -> None:
        now_ns, now_s = time.time_ns(), time.monotonic()
        mates = self.node.teammates()
        status = {n: self.node.teammate_status(n) for n in self.node.roster}
        robots = {n: (m.observation, m.util, status.get(n)) for n, m in mates.items()
                  if m.observation is not None}  # fmt: skip
        truth = None if self.truth is None else self.truth.fresh()
        with_field = now_s >= self._field_due_s
        if with_field:
            self._field_due_s = now_s + FIELD_PERIOD_S
        frame = team_frame(robots, truth, self._match())
        if self.on_frame is not None:
            self.on_frame(frame)
        entities = scene(frame, self.geometry, self.opponent_goal, with_field=with_field).entities
        self.server.publish_scene(Scene(entities, gone(self._shown, entities)), now_ns)
        self._shown = tuple(e.id for e in entities if not e.id.startswith("field/"))
        dropped = {str(k): n for k, n in sorted(self.node.table.dropped.items())}
        self.server.publish_json(TEAM_TOPIC, team_table(mates, status, dropped), now_ns)
        for name, st in status.items():
            if st is not None and self._status_sent.get(name) is not st:
                self._status_sent[name] = st
                self.server.publish_json(status_topic(name), st, now_ns)
        if self.truth is not None and truth is not None and truth is not self._truth_sent:
            self._truth_sent = truth
            self.server.publish_json(TRUTH_TOPIC, self.truth.latest_line or {}, now_ns)
        self.updates += 1

    async def run(self, rate_hz: float) -> None:
        period = 1.0 / rate_hz
        while True:
            self.update()
            await asyncio.sleep(period)


def live_channels(roster: Iterable[str], truth: Path | None) -> tuple[ChannelSpec, ...]:
    """Every channel the live view publishes on (besides the scene), declared before it
    serves (csfd.view.server.ViewServer says why)."""
    topics = [TEAM_TOPIC, *(status_topic(name) for name in roster)]
    if truth is not None:
        topics.append(TRUTH_TOPIC)
    return tuple(ChannelSpec(t) for t in topics)


async def serve_live(
    options: LiveOptions,
    ready: Callable[[ViewServer, TeamNode], None] | None = None,
    on_frame: Callable[[TeamFrame], None] | None = None,
) -> None:
    """Serve the view until cancelled; `ready` is told once the server and node are up,
    `on_frame` every update's frame."""
    field = field_of(options.config_dir)
    node = observer_node(options)
    server = ViewServer(
        options.host, options.port, channels=live_channels(node.roster, options.truth)
    )
    truth = None if options.truth is None else TruthFeed(options.truth)
    try:
        async with node, asyncio.TaskGroup() as tg:
            tg.create_task(node.run(), name="view-teamnet")
            if truth is not None:
                tg.create_task(truth.run(), name="view-truth")
            publisher = LivePublisher(server, node, truth, field, on_frame)
            publisher.open()
            tg.create_task(publisher.run(options.rate_hz), name="view-publish")
            if ready is not None:
                ready(server, node)
    except* TeamnetError as eg:
        raise ViewError(str(eg.exceptions[0])) from None
    finally:
        server.close()
