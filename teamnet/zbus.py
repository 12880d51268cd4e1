"""The zenoh implementation of teamnet's Bus (see teamnet.bus for the contract).

Threads: zenoh delivers samples, liveliness changes and queries on its own threads.
Subscribed data go into a bounded ring inside zenoh (`RingChannel(queue_size)`: when full
the oldest sample goes, so the newest data wins) without touching Python: no GIL and no
Python code on zenoh's thread per message. The event loop takes them out when the node
reads; a sample is then stamped with the time of the take before the one that takes it out
(it was not there yet then): ages are upper bounds, too old by at most the time between two
takes (one control cycle in the daemon), never too young. (A Python callback per sample on
zenoh's thread, stamping on arrival, cost about 0.25 % of a core of the node's 1.9 %, in
paired runs of the `csfd bench teamnet` setup.) A subscription `stamp_on_arrival` takes
that way instead: a callback copies into a bounded `_Inbox` (a deque under a lock held for
microseconds) and wakes the loop. Liveliness changes and queries are rare and always take
an inbox.

Publishing uses `CongestionControl.DROP`: a congested link drops data after at most
zenoh's `wait_before_drop` (1 ms) instead of blocking the control loop, and zenoh keeps
only two batches queued per priority, so stale data never piles up. All publishers share
one priority: zenoh batches per priority, so a cycle's obs, util (and now and then the
status) share one frame per link (measured: a third fewer sendto and recvfrom).
"""

from __future__ import annotations

import asyncio
import collections
import logging
import secrets
import threading
from collections.abc import Iterator, Mapping
from typing import Any, Final, Generic, TypeVar

import zenoh

from teamnet.bus import Answer, Clock, Received
from teamnet.errors import TeamnetError
from teamnet.zconfig import use_runtime_threads

_LOGGER = logging.getLogger(__name__)

# zenoh.open returns at once when it listens; in peer mode it may take ~0.5 s while trying
# unreachable endpoints, and a client gives up at once. Ten seconds means something is wrong.
OPEN_TIMEOUT_S: Final = 10.0
# Closing a session takes about a millisecond; give up waiting (and log) after this.
CLOSE_TIMEOUT_S: Final = 5.0
# Queries waiting for the loop; more at once is a flood, and dropping a query ends it empty.
QUERY_INBOX_SIZE: Final = 16
TOKEN_INBOX_SIZE: Final = 256
ENCODING: Final = "application/msgpack"

T = TypeVar("T")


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


class _RingSubscription:
    """Samples wait in zenoh's ring; stamped with the take before the one that takes them."""

    exact_stamps = False  # a stamp is a lower bound on the arrival (round trips: teamnet.policy)

    def __init__(self, ring: zenoh.Subscriber[zenoh.Handler[zenoh.Sample]], clock: Clock,
                 max_bytes: int) -> None:  # fmt: skip
        self._ring = ring
        self._clock = clock
        self._max_bytes = max_bytes
        self._taken_s = clock.now_s()

    def take(self) -> Iterator[Received]:
        # Whatever is in the ring now arrived after the last take emptied it.
        rx_s, self._taken_s = self._taken_s, self._clock.now_s()
        max_bytes, ring = self._max_bytes, self._ring
        while (sample := ring.try_recv()) is not None:
            n = len(sample.payload)
            yield str(sample.key_expr), (n if n > max_bytes else sample.payload.to_bytes()), rx_s


class _InboxSubscription:
    def __init__(self, inbox: _Inbox[Received]) -> None:
        self.inbox = inbox

    def take(self) -> list[Received]:
        return self.inbox.drain()


class ZenohBus:
    """One zenoh session. `open()` it (in a task: it may take a while), then declare."""

    def __init__(self, config: zenoh.Config, clock: Clock, *, max_payload_bytes: int,
                 zenoh_threads: int = 0) -> None:  # fmt: skip
        """`zenoh_threads`: see `use_runtime_threads` (applied when the bus opens, if zenoh
        has not started yet)."""
        self.max_payload_bytes = max_payload_bytes
        self._config = config
        self._clock = clock
        self._threads = zenoh_threads
        self._session: zenoh.Session | None = None
        self._entities: list[Any] = []
        self._tokens: list[zenoh.LivelinessToken] = []
        self._publishers: dict[str, zenoh.Publisher] = {}
        self._inboxes: list[_Inbox[Any]] = []
        self._wake: asyncio.Event | None = None
        self._alive: _Inbox[tuple[str, bool]] | None = None
        self._queries: _Inbox[tuple[zenoh.Query, str, Answer]] | None = None
        self.queries_served = 0

    def new_epoch(self) -> int:
        return secrets.randbits(32)

    def _session_or_raise(self) -> zenoh.Session:
        if self._session is None:
            raise TeamnetError("the zenoh bus is not open")
        return self._session

    async def open(self) -> None:
        loop = asyncio.get_running_loop()
        self._wake = wake = asyncio.Event()
        self._alive = _Inbox(loop, wake, TOKEN_INBOX_SIZE)
        self._queries = _Inbox(loop, wake, QUERY_INBOX_SIZE)
        self._inboxes += [self._alive, self._queries]
        use_runtime_threads(self._threads)
        # On a timeout the opening thread cannot be stopped; the daemon then exits anyway.
        async with asyncio.timeout(OPEN_TIMEOUT_S):
            try:
                self._session = await asyncio.to_thread(zenoh.open, self._config)
            except zenoh.ZError as e:
                raise TeamnetError(f"cannot open the zenoh session: {e}") from None

    def subscribe(self, key_expr: str, queue_size: int, stamp_on_arrival: bool
                  ) -> _RingSubscription | _InboxSubscription:  # fmt: skip
        s = self._session_or_raise()
        if not stamp_on_arrival:
            ring = s.declare_subscriber(key_expr, zenoh.handlers.RingChannel(queue_size),
                                        allowed_origin=zenoh.Locality.REMOTE)  # fmt: skip
            self._entities.append(ring)
            return _RingSubscription(ring, self._clock, self.max_payload_bytes)
        if self._wake is None:
            raise TeamnetError("the zenoh bus is not open")
        inbox: _Inbox[Received] = _Inbox(asyncio.get_running_loop(), self._wake, queue_size)
        self._inboxes.append(inbox)
        max_bytes, now_s = self.max_payload_bytes, self._clock.now_s

        def on_sample(sample: zenoh.Sample) -> None:  # zenoh thread: copy out, no more
            n = len(sample.payload)
            payload = n if n > max_bytes else sample.payload.to_bytes()
            inbox.push((str(sample.key_expr), payload, now_s()))

        # On zenoh's receive thread (no Python thread hop per message): the callback only
        # copies and appends under a lock held for microseconds.
        self._entities.append(
            s.declare_subscriber(
                key_expr,
                zenoh.handlers.Callback(on_sample, indirect=False),
                allowed_origin=zenoh.Locality.REMOTE,
            )  # fmt: skip
        )
        return _InboxSubscription(inbox)

    def publish(self, key: str, payload: bytes) -> bool:
        pub = self._publishers.get(key)
        if pub is None:
            pub = self._session_or_raise().declare_publisher(
                key,
                encoding=ENCODING,
                congestion_control=zenoh.CongestionControl.DROP,
                priority=zenoh.Priority.DATA,
            )
            self._publishers[key] = pub
        try:
            pub.put(payload)
        except zenoh.ZError as e:
            _LOGGER.warning("teamnet: sending on %s failed: %s", key, e)
            return False
        return True

    def declare_token(self, key: str) -> None:
        self._tokens.append(self._session_or_raise().liveliness().declare_token(key))

    def watch_tokens(self, key_expr: str) -> None:
        alive = self._alive
        if alive is None:
            raise TeamnetError("the zenoh bus is not open")

        def on_alive(sample: zenoh.Sample) -> None:  # zenoh thread
            alive.push((str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT))

        self._entities.append(
            self._session_or_raise()
            .liveliness()
            .declare_subscriber(
                key_expr, zenoh.handlers.Callback(on_alive, indirect=False), history=True
            )
        )

    def declare_queryable(self, key: str, answer: Answer) -> None:
        queries = self._queries
        if queries is None:
            raise TeamnetError("the zenoh bus is not open")
        self._entities.append(
            self._session_or_raise().declare_queryable(
                key, lambda q: queries.push((q, key, answer))
            )
        )

    def poll_tokens(self) -> list[tuple[str, bool]]:
        if self._queries is not None:
            for query, key, answer in self._queries.drain():
                self._answer(query, key, answer)
        return [] if self._alive is None else self._alive.drain()

    def _answer(self, query: zenoh.Query, key: str, answer: Answer) -> None:
        with query:  # releasing the query ends the caller's wait
            try:
                query.reply(key, answer(), encoding=ENCODING)
                self.queries_served += 1
            except TeamnetError as e:
                query.reply_err(f"status snapshot not encodable: {e}")
            except zenoh.ZError as e:
                _LOGGER.warning("teamnet: replying to a query failed: %s", e)

    async def wait(self, timeout_s: float) -> None:
        wake = self._wake
        if wake is None:
            raise TeamnetError("the zenoh bus is not open")
        if not wake.is_set():
            # A plain timer that sets the event: cheaper per wake-up than asyncio.timeout.
            timer = asyncio.get_running_loop().call_later(timeout_s, wake.set)
            try:
                await wake.wait()
            finally:
                timer.cancel()
        wake.clear()

    @property
    def overflows(self) -> int:
        """Samples, token changes and queries the inboxes dropped (oldest first)."""
        return sum(i.overflowed for i in self._inboxes)

    def info(self) -> Mapping[str, Any]:
        s = self._session
        return {
            "open": s is not None,
            "zid": str(s.zid()) if s is not None else None,
            "zenoh_peers": len(s.info.peers_zid()) if s is not None else 0,
            "inbox_overflows": self.overflows,
            "queries_served": self.queries_served,
        }

    async def close(self) -> None:
        if self._queries is not None:
            self._queries.drain()  # releases held queries: their callers stop waiting
        session, self._session = self._session, None
        if session is None:
            return
        try:
            for token in self._tokens:
                # First: the teammates see us leave at once.
                token.undeclare()  # type: ignore[no-untyped-call]
            for e in self._entities:
                e.undeclare()
            for p in self._publishers.values():
                p.undeclare()  # type: ignore[no-untyped-call]
        except zenoh.ZError as e:
            _LOGGER.warning("teamnet: undeclaring failed: %s", e)
        finally:
            self._tokens.clear()
            self._entities.clear()
            self._publishers.clear()
            try:
                async with asyncio.timeout(CLOSE_TIMEOUT_S):
                    await asyncio.to_thread(session.close)
            except TimeoutError:
                _LOGGER.error("teamnet: the zenoh session did not close in %.0f s", CLOSE_TIMEOUT_S)
