"""The node the daemon runs: publishes this robot's data, keeps the teammates' latest data.

Threads: zenoh delivers samples, liveliness changes and queries on its own threads.
Teammates' data go into a bounded ring inside zenoh (`RingChannel(inbox_size)`: when full
the oldest sample goes, so the newest data wins) without touching Python: no GIL and no
Python code on zenoh's thread per message. The event loop takes them out when a consumer
reads (`teammates()`, `status()`, `teammate_status()`: the control loop reads every cycle)
or when `run()`'s timer finds nothing read for `DRAIN_PERIOD_S`; decoding, validation and
the store run there. A sample is stamped with the time of the drain before the one that
takes it out (it was not there yet then): the ages a consumer sees are upper bounds, too
old by at most the time between two drains (one control cycle in the daemon), never too
young. (A Python callback per sample on zenoh's thread, stamping on arrival, cost about
0.25 % of a core of the node's 1.9 %, in paired runs of the `csfd bench teamnet` setup.)
Liveliness changes and queries are rare: their callbacks copy into a bounded `_Inbox` (a
deque under a lock held for microseconds) and wake the loop at once. With listeners
(`add_listener`, to react to each message as it arrives), and in observers (`member=False`:
exact ages for `csfd team watch`), data take that way too.
Publishing uses `CongestionControl.DROP`: a congested link drops data after at most
zenoh's `wait_before_drop` (1 ms) instead of blocking the control loop, and zenoh keeps
only two batches queued per priority, so stale data never piles up.

Life cycle (close sessions, release queries, see shared/reference/stack.md 1.8-1.9):

    async with TeamNode.from_config(...) as node:   # opens the session, declares everything
        tg.create_task(node.run(), name="teamnet")   # presence, queries, drains; until cancelled
        node.publish_observation(obs)                # from the control loop, every cycle
    # leaving the block undeclares the token (teammates see us leave) and closes the session
"""

from __future__ import annotations

import asyncio
import collections
import dataclasses
import logging
import math
import threading
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any, Final, Generic, Protocol, Self, TypeVar

import zenoh

from csfd.model.world import Observation
from teamnet import keys
from teamnet.config import TeamnetConfig
from teamnet.errors import DropReason, MessageError, TeamnetError
from teamnet.messages import (
    MAX_SEQ,
    Header,
    Message,
    ObsMessage,
    StatusMessage,
    Utilities,
    UtilMessage,
    decode,
    encode,
)
from teamnet.zconfig import use_runtime_threads, zenoh_config

_LOGGER = logging.getLogger(__name__)

# zenoh.open returns at once when it listens; in peer mode it may take ~0.5 s while trying
# unreachable endpoints, and a client gives up at once. Ten seconds means something is wrong.
OPEN_TIMEOUT_S: Final = 10.0
# Closing a session takes about a millisecond; give up waiting (and log) after this.
CLOSE_TIMEOUT_S: Final = 5.0
# Queries waiting for the loop; more at once is a flood, and dropping a query ends it empty.
QUERY_INBOX_SIZE: Final = 16
# A sequence number this far below the last one is a restarted sender, not a late message.
RESTART_WINDOW: Final = 1000
PRESENCE_QUEUE_SIZE: Final = 64
# Received data nobody has read yet are taken out of zenoh's ring at least this often, by
# run()'s one timer: it bounds how much too old an age can be when nobody reads (`csfd team
# watch` reads every 0.5 s), keeps counters and the stored status current, and empties the
# ring (inbox_size 256 holds 4 s of a team of four) long before it fills. The control loop
# reads every cycle, so in the daemon the timer mostly finds the ring drained already.
DRAIN_PERIOD_S: Final = 0.25
ENCODING: Final = "application/msgpack"

T = TypeVar("T")


class Clock(Protocol):
    """What the node needs of a clock (csfd.clock.MonotonicClock and VirtualClock fit).

    With listeners, now_s() is also called on zenoh's thread, to stamp data on arrival: it
    must be thread-safe (reading a float is)."""

    def now_s(self) -> float: ...


class _Inbox(Generic[T]):
    """Bounded hand-off from zenoh threads to the event loop; never blocks either side."""

    def __init__(self, loop: asyncio.AbstractEventLoop, wake: asyncio.Event, size: int) -> None:
        self._loop = loop
        self._wake = wake
        self._lock = threading.Lock()
        self._items: collections.deque[T] = collections.deque()
        self._size = size
        self._pending = False
        self.overflowed = 0

    def push(self, item: T) -> None:
        """Any thread. When full, the oldest item is dropped (and counted)."""
        with self._lock:
            if len(self._items) >= self._size:
                self._items.popleft()
                self.overflowed += 1
            self._items.append(item)
            if self._pending:
                return
            self._pending = True
        try:
            self._loop.call_soon_threadsafe(self._wake.set)
        except RuntimeError:
            pass  # the loop is closed: we are shutting down and nobody consumes any more

    def drain(self) -> list[T]:
        """Event-loop thread: everything queued so far, oldest first."""
        with self._lock:
            if not self._items:
                self._pending = False
                return []
            items = list(self._items)
            self._items.clear()
            self._pending = False
        return items


@dataclass(frozen=True, slots=True)
class PresenceEvent:
    robot: str
    joined: bool  # True: the teammate's liveliness token appeared; False: it went away
    stamp_s: float  # our clock


@dataclass(frozen=True, slots=True)
class LinkHealth:
    present: bool  # its liveliness token is alive
    received: int  # accepted messages
    lost: int  # messages missing from its sequence numbers
    loss_ratio: float  # lost / (lost + received), 0 when nothing arrived
    last_rx_age_s: float | None  # since its last accepted message


@dataclass(frozen=True, slots=True)
class Teammate:
    """A teammate's latest data, on our clock; stale parts are None."""

    name: str
    observation: Observation | None
    obs_age_s: float | None
    util: Utilities | None
    util_age_s: float | None
    link: LinkHealth


@dataclass(slots=True)
class _Peer:
    """What we hold of one teammate (event-loop thread only)."""

    last_seq: dict[str, int]
    obs: Observation | None = None
    obs_rx_s: float = 0.0
    util: Utilities | None = None
    util_rx_s: float = 0.0
    status: Mapping[str, Any] | None = None
    present: bool = False
    received: int = 0
    received_by_kind: collections.Counter[str] = dataclasses.field(
        default_factory=collections.Counter
    )
    lost: int = 0
    last_rx_s: float | None = None

    def reset_sequence(self) -> None:
        self.last_seq.clear()


StatusProvider = Callable[[], Mapping[str, Any]]
Listener = Callable[[str, Message], None]
RxFilter = Callable[[str, bytes], bool]


class TeamNode:
    """One robot's zenoh node. Construct, enter (`async with`), run `run()` in a task."""

    def __init__(
        self,
        *,
        team: str,
        robot: str,
        roster: Sequence[str],
        config: zenoh.Config,
        clock: Clock,
        stale_after_s: float,
        status_period_s: float,
        max_message_bytes: int,
        inbox_size: int,
        rx_filter: RxFilter | None = None,
        member: bool = True,
        zenoh_threads: int = 0,
    ) -> None:
        """`rx_filter` is a test hook: called with (key, payload) of every received sample;
        True drops it (counted as `injected`), to simulate WLAN loss. `member=False` makes a
        silent observer (`csfd team watch`): it reads the team, announces and publishes
        nothing, and its name need not be in the roster; it stamps each sample on arrival
        (exact ages for display, for the CPU of a callback per sample). `zenoh_threads`: see
        `use_runtime_threads` (applied when the node opens, if zenoh has not started yet)."""
        self.team = keys.check_name(team, "team")
        self.robot = keys.check_name(robot, "robot")
        self.roster = frozenset(keys.check_name(r, "robot") for r in roster)
        self.member = member
        if member and robot not in self.roster:
            raise TeamnetError(f"robot {robot!r} is not in the roster {sorted(self.roster)}")
        self._zconfig = config
        self._clock = clock
        self._stale_after_s = stale_after_s
        self._status_period_s = status_period_s
        self._max_bytes = max_message_bytes
        self._inbox_size = inbox_size
        self._rx_filter = rx_filter
        self._zenoh_threads = zenoh_threads
        self._last_publish_s = -math.inf  # the last obs/util put (our clock)
        self._status_due_s = -math.inf  # when the cycle's publishing should add the status
        self._session: zenoh.Session | None = None
        self._entities: list[Any] = []
        self._token: zenoh.LivelinessToken | None = None
        self._pub: dict[str, zenoh.Publisher] = {}
        self._seq = {"obs": 0, "util": 0, "status": 0}
        self._sent = {"obs": 0, "util": 0, "status": 0}
        self._send_failures = 0
        self._unsendable: collections.Counter[str] = collections.Counter()
        self._dropped: collections.Counter[str] = collections.Counter()
        self._peers = {r: _Peer({}) for r in self.roster if r != robot}
        # The keys teammates publish on, looked up per message instead of parsed.
        self._teammate_keys = {
            keys.topic_key(self.team, r, topic): (r, topic, peer)
            for r, peer in self._peers.items()
            for topic in keys.TOPICS
        }
        self._presence_queues: list[asyncio.Queue[PresenceEvent]] = []
        self._status_provider: StatusProvider | None = None
        self._wake: asyncio.Event | None = None
        # Teammates' data: zenoh's ring (the normal way), or the inbox when there are listeners.
        self._ring: zenoh.Subscriber[zenoh.Handler[zenoh.Sample]] | None = None
        self._drained_s = 0.0  # when the ring was last emptied (our clock)
        self._data: _Inbox[tuple[str, bytes | int, float]] | None = None
        self._alive: _Inbox[tuple[str, bool]] | None = None
        self._queries: _Inbox[zenoh.Query] | None = None
        self._queries_served = 0
        self._listeners: list[Listener] = []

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
        """The node of `robot` from its `[teamnet]` section (files relative to `base_dir`)."""
        return cls(
            team=team,
            robot=robot,
            roster=roster,
            config=zenoh_config(cfg, team=team, user=robot, roster=roster, base_dir=base_dir),
            clock=clock,
            stale_after_s=cfg.stale_after_s,
            status_period_s=cfg.status_period_s,
            max_message_bytes=cfg.max_message_bytes,
            inbox_size=cfg.inbox_size,
            rx_filter=rx_filter,
            member=member,
            zenoh_threads=cfg.zenoh_threads,
        )

    # -- life cycle ----------------------------------------------------------------------

    async def __aenter__(self) -> Self:
        loop = asyncio.get_running_loop()
        self._wake = wake = asyncio.Event()
        # Data go through an inbox only when stamped on arrival; else they wait in zenoh's ring.
        stamp_on_arrival = bool(self._listeners) or not self.member
        data: _Inbox[tuple[str, bytes | int, float]] | None = (
            _Inbox(loop, wake, self._inbox_size) if stamp_on_arrival else None
        )
        alive: _Inbox[tuple[str, bool]] = _Inbox(loop, wake, self._inbox_size)
        queries: _Inbox[zenoh.Query] = _Inbox(loop, wake, QUERY_INBOX_SIZE)
        self._data, self._alive, self._queries = data, alive, queries
        use_runtime_threads(self._zenoh_threads)
        # On a timeout the opening thread cannot be stopped; the daemon then exits anyway.
        async with asyncio.timeout(OPEN_TIMEOUT_S):
            try:
                session = await asyncio.to_thread(zenoh.open, self._zconfig)
            except zenoh.ZError as e:
                raise TeamnetError(f"cannot open the zenoh session: {e}") from None
        self._session = session
        try:
            self._declare(session, data, alive, queries)
        except BaseException:
            await self._close()
            raise
        _LOGGER.info("teamnet: %s/%s up, zid %s", self.team, self.robot, session.zid())
        return self

    def _declare(
        self,
        s: zenoh.Session,
        data: _Inbox[tuple[str, bytes | int, float]] | None,
        alive: _Inbox[tuple[str, bool]],
        queries: _Inbox[zenoh.Query],
    ) -> None:
        max_bytes = self._max_bytes
        now_s = self._clock.now_s

        def on_alive(sample: zenoh.Sample) -> None:  # zenoh thread
            alive.push((str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT))

        data_keys = keys.team_data_pattern(self.team)
        if data is not None:  # stamped on arrival (listeners, observers: see the docstrings)
            inbox = data

            def on_sample(sample: zenoh.Sample) -> None:  # zenoh thread: copy out, no more
                key = str(sample.key_expr)
                n = len(sample.payload)
                inbox.push((key, n if n > max_bytes else sample.payload.to_bytes(), now_s()))

            self._entities.append(
                s.declare_subscriber(
                    data_keys,
                    # On zenoh's receive thread (no Python thread hop per message): the
                    # callback only copies and appends under a lock held for microseconds.
                    zenoh.handlers.Callback(on_sample, indirect=False),
                    allowed_origin=zenoh.Locality.REMOTE,
                )
            )
        else:
            self._drained_s = now_s()
            self._ring = s.declare_subscriber(
                data_keys,
                zenoh.handlers.RingChannel(self._inbox_size),
                allowed_origin=zenoh.Locality.REMOTE,
            )
            self._entities.append(self._ring)
        self._entities.append(
            s.liveliness().declare_subscriber(
                keys.team_alive_pattern(self.team),
                zenoh.handlers.Callback(on_alive, indirect=False),
                history=True,
            )
        )
        self._status_key = keys.topic_key(self.team, self.robot, "status")
        if not self.member:
            return  # an observer: no queryable, no publishers, no token
        self._entities.append(s.declare_queryable(self._status_key, queries.push))
        # One priority for all three: zenoh batches per priority, so a cycle's obs, util
        # (and now and then the status) share one frame per link: one send and one receive
        # per teammate instead of two or three (measured: a third fewer sendto and recvfrom).
        # Under congestion all are dropped alike, and the next cycle carries newer data.
        for topic in ("obs", "util", "status"):
            self._pub[topic] = s.declare_publisher(
                keys.topic_key(self.team, self.robot, topic),
                encoding=ENCODING,
                congestion_control=zenoh.CongestionControl.DROP,
                priority=zenoh.Priority.DATA,
            )
        # Last: teammates see us once we can hear them.
        self._token = s.liveliness().declare_token(keys.alive_key(self.team, self.robot))

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        await self._close()

    async def _close(self) -> None:
        if self._queries is not None:
            self._queries.drain()  # releases held queries: their callers stop waiting
        session, self._session = self._session, None
        if session is None:
            return
        try:
            if self._token is not None:
                # First: the teammates see us leave at once.
                self._token.undeclare()  # type: ignore[no-untyped-call]
            for e in self._entities:
                e.undeclare()
            for p in self._pub.values():
                p.undeclare()  # type: ignore[no-untyped-call]
        except zenoh.ZError as e:
            _LOGGER.warning("teamnet: undeclaring failed: %s", e)
        finally:
            self._token = None
            self._ring = None
            self._entities.clear()
            self._pub.clear()
            try:
                async with asyncio.timeout(CLOSE_TIMEOUT_S):
                    await asyncio.to_thread(session.close)
            except TimeoutError:
                _LOGGER.error("teamnet: the zenoh session did not close in %.0f s", CLOSE_TIMEOUT_S)
        _LOGGER.info("teamnet: %s/%s closed", self.team, self.robot)

    async def run(self) -> None:
        """Handle what zenoh delivered, and publish the status now and then. Until cancelled."""
        wake, alive, queries = self._wake, self._alive, self._queries
        if wake is None or alive is None or queries is None:
            raise TeamnetError("TeamNode.run() needs the node entered (`async with node:`)")
        loop = asyncio.get_running_loop()
        timer: asyncio.TimerHandle | None = None

        period = self._status_period_s
        tick_s = min(period, DRAIN_PERIOD_S)

        def tick() -> None:  # one plain timer: no per-wake-up timeout bookkeeping
            nonlocal timer
            timer = loop.call_later(tick_s, tick)
            now = self._clock.now_s()
            if now - self._drained_s >= tick_s / 2:
                self._drain_data()  # nobody read for a while
            # The control cycle's publishing carries the status when due (same frame); this
            # timer sends it only while no cycle publishes.
            if self.member and now >= self._status_due_s and now - self._last_publish_s >= period:
                self._publish_status()
                self._status_due_s = now + period

        tick()
        try:
            while True:
                await wake.wait()
                wake.clear()
                # Data first: what a teammate sent before it left is older than its leave.
                self._drain_data()
                now = self._clock.now_s()
                for key, joined in alive.drain():
                    self._on_presence(key, joined, now)
                for query in queries.drain():
                    self._answer(query)
        finally:
            if timer is not None:
                timer.cancel()

    def _drain_data(self) -> None:
        """Event-loop thread: handle the data received so far (see the module's docstring
        for the stamps)."""
        ring = self._ring
        if ring is not None:
            # Whatever is in the ring now arrived after the last drain emptied it.
            rx_s, self._drained_s = self._drained_s, self._clock.now_s()
            max_bytes = self._max_bytes
            while (sample := ring.try_recv()) is not None:
                n = len(sample.payload)
                payload = n if n > max_bytes else sample.payload.to_bytes()
                self._on_data(str(sample.key_expr), payload, rx_s)
        elif self._data is not None:
            for key, payload, rx_s in self._data.drain():
                self._on_data(key, payload, rx_s)

    # -- publishing (event-loop thread) --------------------------------------------------

    def _next_header(self, kind: str, stamp_s: float) -> Header:
        seq = self._seq[kind]
        self._seq[kind] = 0 if seq >= MAX_SEQ else seq + 1
        return Header(self.robot, seq, stamp_s)

    def _put(self, kind: str, msg: Message) -> None:
        pub = self._pub.get(kind)
        if pub is None:
            raise TeamnetError("the node is not open")
        try:
            payload = encode(msg)
        except MessageError as e:
            # A value that cannot go on the wire (NaN, out of range) is a bug upstream; it
            # is counted and logged, and the control loop goes on (teammates see the gap).
            self._unsendable[kind] += 1
            _LOGGER.warning("teamnet: %s not sent: %s", kind, e)
            return
        try:
            pub.put(payload)
        except zenoh.ZError as e:
            self._send_failures += 1
            _LOGGER.warning("teamnet: sending %s failed: %s", kind, e)
            return
        self._sent[kind] += 1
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
        header = self._next_header("obs", observation.stamp_s)
        self._put("obs", ObsMessage(header, observation))

    def publish_utilities(self, util: Utilities) -> None:
        """Send this robot's role utilities, the role held and the role wanted. Never blocks."""
        self._put("util", UtilMessage(self._next_header("util", self._clock.now_s()), util))

    def add_listener(self, listener: Listener) -> None:
        """Call `listener(robot, message)` on the event loop for every accepted message
        (after the store is updated), e.g. to react to utilities as soon as they arrive.
        An observation's stamps are on our clock; the header's stamp_s is the sender's.
        Add listeners before entering the node: with one, it subscribes with a callback,
        and every received sample wakes the event loop and is stamped on arrival (without
        one, data wait in zenoh's ring for the next read). A listener that raises is
        logged."""
        if self._session is not None:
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
        header = self._next_header("status", self._clock.now_s())
        return encode(StatusMessage(header, self._snapshot()))

    def _publish_status(self) -> None:
        try:
            payload = self._status_bytes()
        except MessageError as e:
            _LOGGER.warning("teamnet: the status snapshot cannot be sent: %s", e)
            return
        pub = self._pub.get("status")
        if pub is not None:
            try:
                pub.put(payload)
                self._sent["status"] += 1
            except zenoh.ZError as e:
                self._send_failures += 1
                _LOGGER.warning("teamnet: sending status failed: %s", e)

    def _answer(self, query: zenoh.Query) -> None:
        with query:  # releasing the query ends the caller's wait
            try:
                query.reply(self._status_key, self._status_bytes(), encoding=ENCODING)
                self._queries_served += 1
            except MessageError as e:
                query.reply_err(f"status snapshot not encodable: {e}")
            except zenoh.ZError as e:
                _LOGGER.warning("teamnet: replying to a status query failed: %s", e)

    # -- receiving (event-loop thread) ---------------------------------------------------

    def _drop(self, reason: DropReason, key: str, detail: str) -> None:
        self._dropped[reason.value] += 1
        _LOGGER.debug("teamnet: dropped %s from %s: %s", reason.value, key, detail)

    def _on_presence(self, key: str, joined: bool, now: float) -> None:
        parsed = keys.parse_key(key)
        if parsed is None or parsed.team != self.team or parsed.topic != keys.ALIVE:
            self._drop(DropReason.BAD_KEY, key, "not a team liveliness key")
            return
        if parsed.robot == self.robot:
            return  # our own token (liveliness subscribers see it too)
        peer = self._peers.get(parsed.robot)
        if peer is None:
            self._drop(DropReason.INTRUDER, key, "liveliness of a robot not in the roster")
            return
        if peer.present == joined:
            return
        peer.present = joined
        peer.reset_sequence()  # a teammate that comes back starts its sequence anew
        if not joined:
            peer.obs = None
            peer.util = None
        event = PresenceEvent(parsed.robot, joined, now)
        _LOGGER.info("teamnet: %s %s", parsed.robot, "joined" if joined else "left")
        for q in self._presence_queues:
            if q.full():
                q.get_nowait()  # a consumer that does not keep up loses the oldest events
            q.put_nowait(event)

    def _drop_foreign_key(self, key: str) -> None:
        """A data key that is not a teammate's topic: say why."""
        parsed = keys.parse_key(key)
        if parsed is None or parsed.team != self.team or parsed.topic == keys.ALIVE:
            self._drop(DropReason.BAD_KEY, key, "not a team data key")
        elif parsed.robot == self.robot:
            self._drop(DropReason.FORGED, key, "someone else writes under our name")
        else:
            self._drop(DropReason.INTRUDER, key, "not in the roster")

    def _on_data(self, key: str, payload: bytes | int, now: float) -> None:
        known = self._teammate_keys.get(key)
        if known is None:
            self._drop_foreign_key(key)
            return
        robot, topic, peer = known
        if isinstance(payload, int):
            self._drop(DropReason.OVERSIZED, key, f"{payload} bytes > {self._max_bytes}")
            return
        if self._rx_filter is not None and self._rx_filter(key, payload):
            self._drop(DropReason.INJECTED, key, "test hook")
            return
        try:
            msg = decode(payload, self._max_bytes, now)  # stamps land on our clock
        except MessageError as e:
            self._drop(e.reason, key, e.detail)
            return
        if msg.kind != topic:
            self._drop(DropReason.KIND_MISMATCH, key, f"a {msg.kind} message")
            return
        if msg.header.sender != robot:
            self._drop(DropReason.FORGED, key, f"claims to be from {msg.header.sender!r}")
            return
        seq, last = msg.header.seq, peer.last_seq.get(msg.kind)
        if last is not None:
            if seq <= last and last - seq < RESTART_WINDOW:
                self._drop(DropReason.OUT_OF_ORDER, key, f"seq {seq} after {last}")
                return
            if seq > last:
                peer.lost += seq - last - 1
        peer.last_seq[msg.kind] = seq
        peer.received += 1
        peer.received_by_kind[msg.kind] += 1
        peer.last_rx_s = now
        if isinstance(msg, ObsMessage):
            peer.obs, peer.obs_rx_s = msg.observation, now
        elif isinstance(msg, UtilMessage):
            peer.util, peer.util_rx_s = msg.util, now
        else:
            peer.status = msg.status
        for listener in self._listeners:
            try:
                listener(robot, msg)
            except Exception:  # noqa: BLE001 - a faulty listener must not cut the team link
                _LOGGER.exception("teamnet: a listener failed on a %s message", msg.kind)

    # -- what consumers read (event-loop thread) -----------------------------------------

    def _fresh(self, rx_s: float, now: float) -> float | None:
        age = now - rx_s
        return age if age <= self._stale_after_s else None

    def teammates(self) -> dict[str, Teammate]:
        """Teammates with fresh data (an observation or utilities younger than the stale
        limit), by name. A teammate whose data are all stale is absent."""
        self._drain_data()
        now = self._clock.now_s()
        out: dict[str, Teammate] = {}
        for name, p in sorted(self._peers.items()):
            obs_age = None if p.obs is None else self._fresh(p.obs_rx_s, now)
            util_age = None if p.util is None else self._fresh(p.util_rx_s, now)
            if obs_age is None and util_age is None:
                continue
            out[name] = Teammate(
                name,
                p.obs if obs_age is not None else None,
                obs_age,
                p.util if util_age is not None else None,
                util_age,
                self._health(p, now),
            )
        return out

    def _health(self, p: _Peer, now: float) -> LinkHealth:
        total = p.lost + p.received
        return LinkHealth(
            p.present,
            p.received,
            p.lost,
            p.lost / total if total else 0.0,
            None if p.last_rx_s is None else now - p.last_rx_s,
        )

    def present(self) -> frozenset[str]:
        """Teammates whose liveliness token is alive now."""
        return frozenset(n for n, p in self._peers.items() if p.present)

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
        self._drain_data()
        p = self._peers.get(robot)
        return None if p is None else p.status

    def status(self) -> dict[str, Any]:
        """Counters and link health as JSON-like data (for the daemon's status)."""
        self._drain_data()
        now = self._clock.now_s()
        session = self._session
        inboxes = (self._data, self._alive, self._queries)
        return {
            "team": self.team,
            "robot": self.robot,
            "open": session is not None,
            "zid": str(session.zid()) if session is not None else None,
            "zenoh_peers": len(session.info.peers_zid()) if session is not None else 0,
            "present": sorted(self.present()),
            "sent": dict(self._sent),
            "send_failures": self._send_failures,
            "unsendable": dict(sorted(self._unsendable.items())),
            "dropped": dict(sorted(self._dropped.items())),
            "inbox_overflows": sum(i.overflowed for i in inboxes if i is not None),
            "queries_served": self._queries_served,
            "teammates": {
                name: {
                    "present": h.present,
                    "received": h.received,
                    "received_by_kind": dict(sorted(p.received_by_kind.items())),
                    "lost": h.lost,
                    "loss_ratio": round(h.loss_ratio, 4),
                    "last_rx_age_s": None if h.last_rx_age_s is None else round(h.last_rx_age_s, 3),
                }
                for name, p in sorted(self._peers.items())
                for h in (self._health(p, now),)
            },
        }
