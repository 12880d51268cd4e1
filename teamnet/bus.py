"""What the team node needs of a transport: the `Bus` protocol.

Two implementations: `teamnet.zbus.ZenohBus` (the robots' zenoh sessions) and
`teamnet.membus.MemoryBus` (an in-memory medium with modelled latency and loss on an
injected clock, for a fast, deterministic match in virtual time). The node's policy
(sequence numbers and epochs, staleness, rates, the teammate table, drop counters) lives in
`teamnet.policy` and `teamnet.node` and runs unchanged on both.

Contract (every method but `open`, `close` and `wait` is called on the event loop's thread
and never blocks):

- `publish(key, payload)`: send bytes on one key; False when the transport refused (the
  caller counts it); never raises for a congested link.
- `subscribe(key_expr, queue_size, stamp_on_arrival)`: a bounded queue of what arrives on
  the keys of `key_expr` (zenoh's `*` and `**` chunks), from other nodes only; when full the
  oldest sample goes. `take()` returns what arrived since the last take, oldest first, as
  (key, payload, rx_s): the payload, or its length when it is longer than the bus's
  `max_payload_bytes` (not copied); rx_s is on the node's clock, exact with
  `stamp_on_arrival`, else an upper bound on the age (see ZenohBus). With
  `stamp_on_arrival` an arrival also ends `wait()`.
- `declare_token(key)` / `watch_tokens(key_expr)` / `poll_tokens()`: presence. A node's
  token is alive while its bus is open; `poll_tokens()` returns the (key, joined) changes
  seen since the last poll (tokens alive when watching started come as joins).
- `declare_queryable(key, answer)`: `answer()` gives the reply's bytes (a TeamnetError from
  it becomes an error reply); queries are answered from `poll_tokens()`'s call.
- `wait(timeout_s)`: until a token change, a query or a stamped arrival, or the timeout.
- `new_epoch()`: a session epoch for the node's messages (random per session; drawn from
  the medium's seed in memory).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from typing import Any, Protocol

# (key, payload or its length when oversized, receipt stamp on the node's clock)
Received = tuple[str, bytes | int, float]
Answer = Callable[[], bytes]


class Clock(Protocol):
    """What teamnet needs of a clock (csfd.clock.MonotonicClock and VirtualClock fit).

    With samples stamped on arrival, now_s() is also called on zenoh's thread: it must be
    thread-safe (reading a float is)."""

    def now_s(self) -> float: ...


class SleepingClock(Clock, Protocol):
    """A clock that can also be waited on (csfd.clock.Clock's shape)."""

    async def sleep_until(self, deadline_s: float) -> None: ...


class Subscription(Protocol):
    def take(self) -> Iterable[Received]: ...


class Bus(Protocol):
    max_payload_bytes: int

    def new_epoch(self) -> int: ...

    async def open(self) -> None: ...

    async def close(self) -> None: ...

    def publish(self, key: str, payload: bytes) -> bool: ...

    def subscribe(self, key_expr: str, queue_size: int, stamp_on_arrival: bool) -> Subscription: ...

    def declare_token(self, key: str) -> None: ...

    def watch_tokens(self, key_expr: str) -> None: ...

    def poll_tokens(self) -> list[tuple[str, bool]]: ...

    def declare_queryable(self, key: str, answer: Answer) -> None: ...

    async def wait(self, timeout_s: float) -> None: ...

    def info(self) -> Mapping[str, Any]:
        """Transport facts for the status: `open`, `zid`, `zenoh_peers` (or their likes)."""
        ...


def key_matches(key_expr: str, key: str) -> bool:
    """Whether `key` is one of the keys of `key_expr` (`*`: one chunk, `**`: any number)."""
    return _match(key_expr.split("/"), key.split("/"))


def _match(expr: list[str], chunks: list[str]) -> bool:
    if not expr:
        return not chunks
    head, rest = expr[0], expr[1:]
    if head == "**":
        return any(_match(rest, chunks[i:]) for i in range(len(chunks) + 1))
    if not chunks:
        return False
    return (head == "*" or head == chunks[0]) and _match(rest, chunks[1:])
