"""The node the daemon runs: publishes this robot's data, keeps the teammates' latest data.

The node is policy over a transport (teamnet.bus.Bus): `ZenohBus` for the robots,
`MemoryBus` for a fast match in virtual time. What it adds to the bus: the sending side
(one session epoch, per-kind sequence numbers, the status rate) and, through
teamnet.policy.TeamTable, the receiving side (sequence and epoch, staleness, the teammate
table, drop counters).

Each teammate's topic has its own bounded queue on the bus (`inbox_size` samples per key):
a flood on one key, even a teammate's, cannot push another key's data out. One more queue
on the whole team's key space catches what is published on other keys (intruders, forged
names, junk topics) so it is counted by reason; overflow of that queue costs only junk.
Samples lost from a teammate's queue show as gaps in its sequence (`lost`).

The control loop reads every cycle (`teammates()`, `status()`, `teammate_status()`), and
each read first takes what arrived; `run()` does it too every `DRAIN_PERIOD_S` when nobody
reads, handles presence and queries, and sends the status while no cycle publishes.
With listeners (`add_listener`, to react to each message as it arrives), and in observers
(`member=False`: exact ages for `csfd team watch`), samples are stamped on arrival.

Life cycle (close sessions, release queries):

    async with TeamNode.from_config(...) as node:   # opens the bus, declares everything
        tg.create_task(node.run(), name="teamnet")   # presence, queries, drains; until cancelled
        node.publish_observation(obs)                # from the control loop, every cycle
    # leaving the block withdraws the token (teammates see us leave) and closes the bus
"""

from __future__ import annotations

import asyncio
import collections
import logging
import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any, Final, Self

from csfd.model.reports import UtilityReport
from csfd.model.world import Observation
from teamnet import keys
from teamnet.bus import Bus, Clock, Subscription
from teamnet.config import TeamnetConfig
from teamnet.errors import DropReason, MessageError, TeamnetError
from teamnet.messages import (
    MAX_ECHOES,
    Kind,
    Message,
    ObsMessage,
    StatusMessage,
    UtilMessage,
    encode,
)
from teamnet.policy import (
    LinkHealth,
    PresenceEvent,
    RxFilter,
    Sequencer,
    Teammate,
    TeamTable,
)

__all__ = ["Clock", "LinkHealth", "PresenceEvent", "RxFilter", "TeamNode", "Teammate"]

_LOGGER = logging.getLogger(__name__)

PRESENCE_QUEUE_SIZE: Final = 64
# Received data nobody has read yet are taken out of the bus's queues at least this often,
# by run(): it bounds how much too old an age can be when nobody reads (`csfd team watch`
# reads every 0.5 s), keeps counters and the stored status current, and empties the queues
# long before they fill. The control loop reads every cycle, so in the daemon run() mostly
# finds them drained already.
DRAIN_PERIOD_S: Final = 0.25

StatusProvider = Callable[[], Mapping[str, Any]]
Listener = Callable[[str, Message], None]


class TeamNode:
    """One robot's team node. Construct, enter (`async with`), run `run()` in a task."""

    def __init__(
        self,
        *,
        team: str,
        robot: str,
        roster: Sequence[str],
        bus: Bus,
        clock: Clock,
        stale_after_s: float,
        status_period_s: float,
        max_message_bytes: int,
        inbox_size: int,
        rx_filter: RxFilter | None = None,
        member: bool = True,
    ) -> None:
        """`member=False` makes a silent observer (`csfd team watch`): it reads the team,
        announces and publishes nothing, and its name need not be in the roster; it stamps
        each sample on arrival (exact ages for display, for the CPU of a callback per
        sample). `rx_filter`: see TeamTable."""
        self.table = TeamTable(team=team, robot=robot, roster=roster,
                               max_bytes=max_message_bytes, stale_after_s=stale_after_s,
                               member=member, rx_filter=rx_filter)  # fmt: skip
        self.team, self.robot, self.roster = self.table.team, self.table.robot, self.table.roster
        self.member = member
        self._bus = bus
        self._clock = clock
        self._status_period_s = status_period_s
        self._inbox_size = inbox_size
        self._last_publish_s = -math.inf  # the last obs/util put (our clock)
        self._status_due_s = -math.inf  # when the cycle's publishing should add the status
        self._open = False
        self._seq: Sequencer | None = None
        self._keys: dict[str, str] = {
            t: keys.topic_key(self.team, self.robot, t) for t in keys.TOPICS
        }
        self._sent = {"obs": 0, "util": 0, "status": 0}
        self._send_failures = 0
        self._unsendable: collections.Counter[str] = collections.Counter()
        self._subs: list[Subscription] = []
        self._catch_all: Subscription | None = None
        self._presence_queues: list[asyncio.Queue[PresenceEvent]] = []
        self._status_provider: StatusProvider | None = None
        self._queries_served = 0
        self._listeners: list[Listener] = []
        self.opened_s: float | None = None  # when the node opened (our clock)

    @classmethod
    def from_config(
        cls,
        cfg: TeamnetConfig,
        *,
        team: str,
        robot: str,
        roster: Sequence[str],
        base_dir: Path,
        clock: Clock,
        rx_filter: RxFilter | None = None,
        member: bool = True,
    ) -> TeamNode:
        """The zenoh node of `robot` from its `[teamnet]` section (files relative to
        `base_dir`)."""
        from teamnet.zbus import ZenohBus  # zenoh only where a zenoh node is made
        from teamnet.zconfig import zenoh_config

        zc = zenoh_config(cfg, team=team, user=robot, roster=roster, base_dir=base_dir)
        bus = ZenohBus(zc, clock, max_payload_bytes=cfg.max_message_bytes,
                       zenoh_threads=cfg.zenoh_threads)  # fmt: skip
        return cls.on_bus(bus, cfg, team=team, robot=robot, roster=roster, clock=clock,
                          rx_filter=rx_filter, member=member)  # fmt: skip

    @classmethod
    def on_bus(cls, bus: Bus, cfg: TeamnetConfig, *, team: str, robot: str,
               roster: Sequence[str], clock: Clock, rx_filter: RxFilter | None = None,
               member: bool = True) -> TeamNode:  # fmt: skip
        """The node of `robot` on any bus (a MemoryBus for a fast match), with the policy
        settings of its `[teamnet]` section."""
        return cls(
            team=team,
            robot=robot,
            roster=roster,
            bus=bus,
            clock=clock,
            stale_after_s=cfg.stale_after_s,
            status_period_s=cfg.status_period_s,
            max_message_bytes=cfg.max_message_bytes,
            inbox_size=cfg.inbox_size,
            rx_filter=rx_filter,
            member=member,
        )

    # -- life cycle ----------------------------------------------------------------------

    async def __aenter__(self) -> Self:
        await self._bus.open()
        try:
            self._declare()
        except BaseException:
            await self._bus.close()
            raise
        self._open = True
        self.opened_s = self._clock.now_s()
        _LOGGER.info("teamnet: %s/%s up, %s", self.team, self.robot, self._bus.info().get("zid"))
        return self

    def _declare(self) -> None:
        bus = self._bus
        self._seq = Sequencer(self.robot, bus.new_epoch())
        # Stamped on arrival with listeners (they react at once) and in observers (exact
        # ages); else samples wait in the bus's queue for the next read.
        stamp = bool(self._listeners) or not self.member
        size = self._inbox_size
        self._subs = [bus.subscribe(key, size, stamp) for key in self.table.teammate_keys]
        self._catch_all = bus.subscribe(keys.team_data_pattern(self.team), size, False)
        bus.watch_tokens(keys.team_alive_pattern(self.team))
        if not self.member:
            return  # an observer: no queryable, no token
        bus.declare_queryable(self._keys["status"], self._answer)
        # Last: teammates see us once we can hear them.
        bus.declare_token(keys.alive_key(self.team, self.robot))

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self._open = False
        self._subs, self._catch_all = [], None
        await self._bus.close()
        _LOGGER.info("teamnet: %s/%s closed", self.team, self.robot)

    async def run(self) -> None:
        """Handle what the bus delivered, and publish the status now and then. Until
        cancelled."""
        if not self._open:
            raise TeamnetError("TeamNode.run() needs the node entered (`async with node:`)")
        tick_s = min(self._status_period_s, DRAIN_PERIOD_S)
        while True:
            self.service()
            await self._bus.wait(tick_s)

    def service(self) -> None:
        """One round of run(): take data, presence and queries; the status when due (a
        lockstep scheduler in virtual time calls this instead of running run())."""
        self._drain()
        now = self._clock.now_s()
        for key, joined in self._bus.poll_tokens():
            event = self.table.presence(key, joined, now)
            if event is not None:
                for q in self._presence_queues:
                    if q.full():
                        q.get_nowait()  # a consumer that does not keep up loses the oldest
                    q.put_nowait(event)
        # The control cycle's publishing carries the status when due (same frame); this
        # sends it only while no cycle publishes.
        period = self._status_period_s
        if self.member and now >= self._status_due_s and now - self._last_publish_s >= period:
            self._publish_status()
            self._status_due_s = now + period

    def _drain(self, foreign: bool = True) -> None:
        """Take what arrived (data first: what a teammate sent before it left is older
        than its leave). `foreign=False` leaves the catch-all queue (only counted, never
        read by the control loop) for run()'s next round or the next status()."""
        table, listeners = self.table, self._listeners
        taken_s = self._clock.now_s()
        for sub in self._subs:
            # Round trips need an arrival no earlier than the true one (queueing only adds
            # delay): a stamp that is a lower bound gives way to the take.
            exact = getattr(sub, "exact_stamps", True)
            for key, payload, rx_s in sub.take():
                got = table.receive(key, payload, rx_s, rx_s if exact else taken_s)
                if got is not None and listeners:
                    self._tell(*got)
        if foreign and self._catch_all is not None:
            for key, payload, rx_s in self._catch_all.take():
                table.foreign(key, payload, rx_s)

    def _tell(self, robot: str, msg: Message) -> None:
        for listener in self._listeners:
            try:
                listener(robot, msg)
            except Exception:  # noqa: BLE001 - a faulty listener must not cut the team link
                _LOGGER.exception("teamnet: a listener failed on a %s message", msg.kind)

    # -- publishing (event-loop thread) --------------------------------------------------

    def _sequencer(self) -> Sequencer:
        if self._seq is None:
            raise TeamnetError("the node is not open")
        return self._seq

    def _put(self, kind: Kind, msg: Message) -> None:
        if not self._open:
            raise TeamnetError("the node is not open")
        try:
            payload = encode(msg)
        except MessageError as e:
            # A value that cannot go on the wire (NaN, out of range) is a bug upstream; it
            # is counted and logged, and the control loop goes on (teammates see the gap).
            self._unsendable[kind] += 1
            _LOGGER.warning("teamnet: %s not sent: %s", kind, e)
            return
        if not self._bus.publish(self._keys[kind], payload):
            self._send_failures += 1
            return
        self._sent[kind] += 1
        if kind == "status":
            return
        self.table.sent(msg.header.stamp_s)
        now = self._clock.now_s()
        self._last_publish_s = now
        if now >= self._status_due_s:
            self._status_due_s = now + self._status_period_s
            self._publish_status()

    def publish_observation(self, observation: Observation) -> None:
        """Send this robot's observation (stamps on our clock). Never blocks.

        A value that cannot be sent (not finite, out of range) is counted in
        status()["unsendable"] and logged; nothing raises into the control loop."""
        if observation.robot != self.robot:
            raise TeamnetError(f"observation of {observation.robot!r}, this is {self.robot!r}")
        header = self._sequencer().next("obs", observation.stamp_s)
        self._put("obs", ObsMessage(header, observation))

    def publish_utilities(self, report: UtilityReport) -> None:
        """Send this robot's utility report (role utilities, the role held and the role
        wanted). Never blocks."""
        if report.robot != self.robot:
            raise TeamnetError(f"report of {report.robot!r}, this is {self.robot!r}")
        now = self._clock.now_s()
        # The teammates' stamps go back with it (round trips: teamnet.policy).
        header = self._sequencer().next("util", now, self.table.echoes(now, MAX_ECHOES))
        self._put("util", UtilMessage(header, report))

    def add_listener(self, listener: Listener) -> None:
        """Call `listener(robot, message)` on the event loop for every accepted message
        (after the store is updated), e.g. to react to utilities as soon as they arrive.
        An observation's stamps are on our clock; the header's stamp_s is the sender's.
        Add listeners before entering the node: with one, samples are stamped on arrival
        and each wakes the event loop (without one, data wait in the bus's queues for the
        next read). A listener that raises is logged."""
        if self._open:
            raise TeamnetError(
                "add listeners before entering the node: they decide how it subscribes"
            )
        self._listeners.append(listener)

    def set_status_provider(self, provider: StatusProvider) -> None:
        """What the status queryable answers (and the periodic status carries): a JSON-like
        map, called on the event loop. Without one, the node's own status() is used."""
        self._status_provider = provider

    def _snapshot(self) -> Mapping[str, Any]:
        if self._status_provider is None:
            return {"teamnet": self.status()}
        try:
            return self._status_provider()
        except Exception as e:  # noqa: BLE001 - a faulty provider must not cut the team link
            _LOGGER.exception("teamnet: the status provider failed")
            raise MessageError(DropReason.BAD_VALUE, f"status provider failed: {e!r}") from e

    def _status_bytes(self) -> bytes:
        header = self._sequencer().next("status", self._clock.now_s())
        return encode(StatusMessage(header, self._snapshot()))

    def _answer(self) -> bytes:
        data = self._status_bytes()
        self._queries_served += 1
        return data

    def _publish_status(self) -> None:
        try:
            payload = self._status_bytes()
        except MessageError as e:
            _LOGGER.warning("teamnet: the status snapshot cannot be sent: %s", e)
            return
        if self._bus.publish(self._keys["status"], payload):
            self._sent["status"] += 1
        else:
            self._send_failures += 1

    def subscribe(self, key: str) -> Subscription:
        """A bounded queue (`inbox_size`) of what arrives on one more key of the team, for a
        reader beside the teammate table (teamnet.referee on the referee key). Open only."""
        if not self._open:
            raise TeamnetError("the node is not open")
        return self._bus.subscribe(key, self._inbox_size, False)

    # -- what consumers read (event-loop thread) -----------------------------------------

    def teammates(self) -> dict[str, Teammate]:
        """Teammates with fresh data (an observation or utilities younger than the stale
        limit), by name. A teammate whose data are all stale is absent."""
        self._drain(foreign=False)
        return self.table.teammates(self._clock.now_s())

    def present(self) -> frozenset[str]:
        """Teammates whose liveliness token is alive now."""
        return self.table.present()

    def presence_events(self, maxsize: int = PRESENCE_QUEUE_SIZE) -> asyncio.Queue[PresenceEvent]:
        """A new bounded queue receiving every join and leave from now on (the teammates
        present already arrive as joins once the node runs, if it has not seen them yet)."""
        q: asyncio.Queue[PresenceEvent] = asyncio.Queue(maxsize)
        for name in sorted(self.present()):
            q.put_nowait(PresenceEvent(name, True, self._clock.now_s()))
        self._presence_queues.append(q)
        return q

    def teammate_status(self, robot: str) -> Mapping[str, Any] | None:
        """The last periodic status a teammate published (None if none yet)."""
        self._drain(foreign=False)
        p = self.table.peers.get(robot)
        return None if p is None else p.status

    def heard_team_since_s(self) -> float | None:
        """Since when this node has heard its team: the first teammate message accepted,
        or (nobody heard yet) None."""
        return self.table.first_rx_s

    def status(self) -> dict[str, Any]:
        """Counters and link health as JSON-like data (for the daemon's status)."""
        self._drain()
        info = self._bus.info()
        return {
            "team": self.team,
            "robot": self.robot,
            "open": bool(info.get("open")),
            "zid": info.get("zid"),
            "zenoh_peers": info.get("zenoh_peers", 0),
            "epoch": None if self._seq is None else self._seq.epoch,
            "sent": dict(self._sent),
            "send_failures": self._send_failures,
            "unsendable": dict(sorted(self._unsendable.items())),
            "inbox_overflows": info.get("inbox_overflows", 0),
            "queries_served": self._queries_served,
            **self.table.status(self._clock.now_s()),
        }
