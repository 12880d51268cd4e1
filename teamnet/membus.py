"""An in-memory implementation of teamnet's Bus, for a fast, deterministic match.

One `MemoryNetwork` is the medium of a match: every node gets a `MemoryBus` from it. A
published payload reaches every other open bus with a matching subscription after a latency
drawn uniformly from `latency_s` +- `jitter_s`, or is lost with probability `loss` (drawn
per receiver); a link never reorders (as a TCP link does not: a message waits for the one
before it). Token changes take the same latency. Each link (sender, receiver) has the
network's `LinkModel` unless `links` gives that pair of named buses its own (a robot far
from the access point, a teammate behind a congested one). Everything random comes from one seeded
`random.Random`, and time only from the injected clock: the same calls in the same order
give the same deliveries, so a fast match in virtual time is repeatable.

Nothing runs by itself: a subscription's `take()` moves what is due by the clock's now into
its bounded queue (the oldest goes when full, as in zenoh's ring) and returns it, stamped
with its exact arrival time.
"""

from __future__ import annotations

import collections
import heapq
import itertools
import random
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Final

from teamnet.bus import Answer, Received, SleepingClock, key_matches
from teamnet.errors import TeamnetError

# A wait() without anything due still returns after at most this (virtual) time.
MAX_IDLE_WAIT_S: Final = 1.0


@dataclass(frozen=True, slots=True)
class LinkModel:
    """The medium between any two nodes."""

    latency_s: float = 0.002
    jitter_s: float = 0.001
    loss: float = 0.0

    def __post_init__(self) -> None:
        if not (0.0 <= self.jitter_s <= self.latency_s):
            raise TeamnetError(f"need 0 <= jitter_s <= latency_s, got {self}")
        if not 0.0 <= self.loss <= 1.0:
            raise TeamnetError(f"loss {self.loss} is not a probability")


class _Queue:
    """One subscription's bounded queue."""

    def __init__(self, bus: MemoryBus, key_expr: str, size: int, wakes: bool) -> None:
        self.bus = bus
        self.key_expr = key_expr
        self.wakes = wakes  # an arrival ends the bus's wait()
        self.items: collections.deque[Received] = collections.deque(maxlen=size)
        self.overflowed = 0

    def put(self, item: Received) -> None:
        if len(self.items) == self.items.maxlen:
            self.overflowed += 1
        self.items.append(item)

    def take(self) -> list[Received]:
        self.bus.network.deliver()
        items = list(self.items)
        self.items.clear()
        return items


class MemoryNetwork:
    """The medium shared by the buses of one match."""

    def __init__(
        self,
        clock: SleepingClock,
        seed: int,
        link: LinkModel | None = None,
        links: Mapping[tuple[str, str], LinkModel] | None = None,
    ) -> None:
        """`link`: every link's model; `links`: the model of a (sender, receiver) pair of
        named buses (`bus(..., name=)`) where it differs."""
        self.clock = clock
        self.link = link or LinkModel()
        self.links = dict(links or {})
        for pair in self.links:
            if len(pair) != 2 or pair[0] == pair[1]:
                raise TeamnetError(f"a link is (sender, receiver) of two buses, got {pair!r}")
        self._pair_link: dict[tuple[int, int], LinkModel] = {}  # by the buses' ids
        self.rng = random.Random(seed)
        self._buses: list[MemoryBus] = []
        self._tokens: dict[str, MemoryBus] = {}
        # (due, order, action): data into a queue, or a token change for a bus
        self._due: list[tuple[float, int, _Queue | MemoryBus, Received | tuple[str, bool]]] = []
        self._order = itertools.count()
        self._link_free_s: dict[tuple[int, int], float] = {}
        self.sent = 0
        self.lost = 0

    def bus(self, max_payload_bytes: int, name: str | None = None) -> MemoryBus:
        """A new node's bus; `name` (unique on the network) selects its links in `links`."""
        if name is not None and any(b.name == name for b in self._buses):
            raise TeamnetError(f"a bus named {name!r} is on this network already")
        bus = MemoryBus(self, max_payload_bytes, name)
        self._buses.append(bus)
        return bus

    def link_between(self, src: MemoryBus, dst: MemoryBus) -> LinkModel:
        """The model of the link from `src` to `dst` (looked up once per pair)."""
        pair = (id(src), id(dst))
        link = self._pair_link.get(pair)
        if link is None:
            named = None if src.name is None or dst.name is None else (src.name, dst.name)
            link = self.links.get(named, self.link) if named is not None else self.link
            self._pair_link[pair] = link
        return link

    def _arrival_s(self, src: MemoryBus, dst: MemoryBus, now: float) -> float:
        link = self.link_between(src, dst)
        t = now + link.latency_s + self.rng.uniform(-link.jitter_s, link.jitter_s)
        pair = (id(src), id(dst))
        t = max(t, self._link_free_s.get(pair, t))  # FIFO per link
        self._link_free_s[pair] = t
        return t

    def send(self, src: MemoryBus, key: str, payload: bytes) -> None:
        now = self.clock.now_s()
        self.sent += 1
        for dst in self._buses:
            if dst is src or not dst.is_open:
                continue
            queues = dst.route(key)
            if not queues:
                continue
            if self.rng.random() < self.link_between(src, dst).loss:
                self.lost += 1
                continue
            t = self._arrival_s(src, dst, now)
            n = len(payload)
            data: bytes | int = n if n > dst.max_payload_bytes else payload
            for q in queues:
                heapq.heappush(self._due, (t, next(self._order), q, (key, data, t)))

    def token(self, src: MemoryBus, key: str, joined: bool) -> None:
        if joined:
            self._tokens[key] = src
        else:
            self._tokens.pop(key, None)
        now = self.clock.now_s()
        for dst in self._buses:
            if dst is src or not dst.is_open:
                continue
            if any(key_matches(expr, key) for expr in dst.watched):
                t = self._arrival_s(src, dst, now)
                heapq.heappush(self._due, (t, next(self._order), dst, (key, joined)))

    def tokens(self, key_expr: str) -> list[str]:
        return sorted(k for k in self._tokens if key_matches(key_expr, k))

    def deliver(self) -> None:
        """Move everything due by now to its queue or bus."""
        now = self.clock.now_s()
        due = self._due
        while due and due[0][0] <= now:
            _, _, target, item = heapq.heappop(due)
            if isinstance(target, _Queue):
                if target.bus.is_open:
                    target.put(item)  # type: ignore[arg-type]
            elif target.is_open:
                target.token_changes.append(item)  # type: ignore[arg-type]

    def next_due_s(self, bus: MemoryBus) -> float | None:
        """When the next token change or stamped arrival for `bus` is due."""
        times = [
            t
            for t, _, target, _ in self._due
            if target is bus or (isinstance(target, _Queue) and target.bus is bus and target.wakes)
        ]
        return min(times, default=None)

    def open_buses(self) -> int:
        return sum(b.is_open for b in self._buses)

    def query(self, key: str) -> bytes | None:
        """What the queryable on `key` answers (None: nobody serves it)."""
        for bus in self._buses:
            answer = bus.queryables.get(key)
            if answer is not None and bus.is_open:
                return answer()
        return None


class MemoryBus:
    """One node's side of a MemoryNetwork."""

    def __init__(
        self, network: MemoryNetwork, max_payload_bytes: int, name: str | None = None
    ) -> None:
        self.network = network
        self.max_payload_bytes = max_payload_bytes
        self.name = name  # selects this bus's links in the network's `links`
        self.is_open = False
        self.queues: list[_Queue] = []
        self.watched: list[str] = []
        self.token_changes: list[tuple[str, bool]] = []
        self.queryables: dict[str, Answer] = {}
        self._own_tokens: list[str] = []
        self._routes: dict[str, list[_Queue]] = {}  # key -> the queues it matches

    def route(self, key: str) -> list[_Queue]:
        """The subscriptions `key` goes to (matched once per key, not per message)."""
        queues = self._routes.get(key)
        if queues is None:
            queues = [q for q in self.queues if key_matches(q.key_expr, key)]
            self._routes[key] = queues
        return queues

    def new_epoch(self) -> int:
        return self.network.rng.getrandbits(32)

    async def open(self) -> None:
        self.is_open = True

    async def close(self) -> None:
        for key in self._own_tokens:
            self.network.token(self, key, False)
        self._own_tokens.clear()
        self.is_open = False
        self.queues.clear()
        self._routes.clear()
        self.watched.clear()
        self.queryables.clear()

    def publish(self, key: str, payload: bytes) -> bool:
        if not self.is_open:
            return False
        self.network.send(self, key, payload)
        return True

    def subscribe(self, key_expr: str, queue_size: int, stamp_on_arrival: bool) -> _Queue:
        q = _Queue(self, key_expr, queue_size, stamp_on_arrival)
        self.queues.append(q)
        self._routes.clear()
        return q

    def declare_token(self, key: str) -> None:
        self._own_tokens.append(key)
        self.network.token(self, key, True)

    def watch_tokens(self, key_expr: str) -> None:
        self.watched.append(key_expr)
        # Tokens alive already come as joins (zenoh's history=True).
        own = set(self._own_tokens)
        self.token_changes += [(k, True) for k in self.network.tokens(key_expr) if k not in own]

    def poll_tokens(self) -> list[tuple[str, bool]]:
        self.network.deliver()
        changes, self.token_changes = self.token_changes, []
        return changes

    def declare_queryable(self, key: str, answer: Answer) -> None:
        self.queryables[key] = answer

    async def wait(self, timeout_s: float) -> None:
        clock = self.network.clock
        now = clock.now_s()
        deadline = now + min(timeout_s, MAX_IDLE_WAIT_S)
        due = self.network.next_due_s(self)
        if self.token_changes:
            due = now
        await clock.sleep_until(deadline if due is None else min(deadline, due))

    def info(self) -> Mapping[str, Any]:
        return {
            "open": self.is_open,
            "zid": None,
            "zenoh_peers": self.network.open_buses() - self.is_open,
            "inbox_overflows": sum(q.overflowed for q in self.queues),
        }
