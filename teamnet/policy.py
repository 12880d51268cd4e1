"""The node's receiving policy, apart from any transport: the teammate table.

What arrives (key, payload, receipt stamp) is judged here, in this order, and every drop is
counted by its reason (teamnet.errors.DropReason): the key must be a teammate's topic; the
payload must fit, decode, validate, be of the key's kind and name the key's robot; and it
must be news in that sender's sequence:

- Each message carries the sender's session epoch (random per session) and a per-kind
  sequence number. A new epoch is a restarted sender: its sequence starts anew at once.
- Within an epoch a higher number is news (a gap counts as lost: the transport's queue
  overflowed or the link lost it). A lower or equal one is dropped as `out_of_order`, except
  that a second message that follows the first one dropped (seq = that one + 1) is the
  sender's real stream running below a jump ahead (a forged or corrupted seq): it is taken,
  and the sequence follows it. So a jump blinds a receiver for one message per kind (one
  cycle), never for longer.

A teammate's observation and utilities older than `stale_after_s` are absent: a teammate
whose data are lost (a flood, a dead link) drops out of `teammates()` and so out of the
coordination, which then stays a permutation of roles over the robots it does hear.
"""

from __future__ import annotations

import collections
import dataclasses
import logging
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from csfd.model.reports import UtilityReport
from csfd.model.world import Observation
from teamnet import keys
from teamnet.errors import DropReason, MessageError, TeamnetError
from teamnet.messages import (
    Header,
    Kind,
    Message,
    ObsMessage,
    StatusMessage,
    UtilMessage,
    decode,
)

_LOGGER = logging.getLogger(__name__)

RxFilter = Callable[[str, bytes], bool]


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
    util: UtilityReport | None  # stamped on our clock at its arrival
    util_age_s: float | None
    link: LinkHealth


@dataclass(slots=True)
class _Stream:
    """One sender's sequence of one kind."""

    epoch: int
    last: int
    behind: int | None = None  # the last number dropped as not news, if the one before was


@dataclass(slots=True)
class _Peer:
    """What we hold of one teammate."""

    streams: dict[str, _Stream] = dataclasses.field(default_factory=dict)
    obs: Observation | None = None
    obs_rx_s: float = 0.0
    util: UtilityReport | None = None
    util_rx_s: float = 0.0
    status: Mapping[str, Any] | None = None
    present: bool = False
    received: int = 0
    received_by_kind: collections.Counter[str] = dataclasses.field(
        default_factory=collections.Counter
    )
    lost: int = 0
    lost_by_kind: collections.Counter[str] = dataclasses.field(default_factory=collections.Counter)
    restarts: int = 0  # new epochs seen
    resyncs: int = 0  # streams followed below a jump ahead
    last_rx_s: float | None = None

    def admit(self, kind: str, epoch: int, seq: int) -> str | None:
        """None if the message is news (and the stream follows it), else why not."""
        s = self.streams.get(kind)
        if s is None or s.epoch != epoch:
            if s is not None:
                self.restarts += 1
            self.streams[kind] = _Stream(epoch, seq)
            return None
        if seq > s.last:
            gap = seq - s.last - 1
            self.lost += gap
            self.lost_by_kind[kind] += gap
            s.last, s.behind = seq, None
            return None
        if s.behind is not None and seq == s.behind + 1:
            self.resyncs += 1
            s.last, s.behind = seq, None
            return None
        s.behind = seq
        return f"seq {seq} after {s.last}"


class Sequencer:
    """The sending side: one epoch per session, one sequence per kind."""

    def __init__(self, sender: str, epoch: int) -> None:
        self.sender = sender
        self.epoch = epoch
        self._seq: dict[str, int] = collections.defaultdict(int)

    def next(self, kind: Kind, stamp_s: float) -> Header:
        seq = self._seq[kind]
        self._seq[kind] = (seq + 1) & 0xFFFFFFFF  # wraps within the wire's 32 bits
        return Header(self.sender, seq, stamp_s, self.epoch)


class TeamTable:
    """The teammates' latest data and every drop, fed with what a transport received."""

    def __init__(self, *, team: str, robot: str, roster: Sequence[str], max_bytes: int,
                 stale_after_s: float, member: bool = True,
                 rx_filter: RxFilter | None = None) -> None:  # fmt: skip
        """`rx_filter` is a test hook: called with (key, payload) of every received sample;
        True drops it (counted as `injected`), to simulate WLAN loss."""
        self.team = keys.check_name(team, "team")
        self.robot = keys.check_name(robot, "robot")
        self.roster = frozenset(keys.check_name(r, "robot") for r in roster)
        if member and robot not in self.roster:
            raise TeamnetError(f"robot {robot!r} is not in the roster {sorted(self.roster)}")
        self.max_bytes = max_bytes
        self.stale_after_s = stale_after_s
        self.rx_filter = rx_filter
        self.dropped: collections.Counter[str] = collections.Counter()
        self.peers = {r: _Peer() for r in sorted(self.roster) if r != robot}
        # The keys teammates publish on, looked up per message instead of parsed.
        self.teammate_keys = {
            keys.topic_key(self.team, r, topic): (r, topic, peer)
            for r, peer in self.peers.items()
            for topic in keys.TOPICS
        }
        self.first_rx_s: float | None = None  # the first message accepted from any teammate

    def _drop(self, reason: DropReason, key: str, detail: str) -> None:
        self.dropped[reason.value] += 1
        _LOGGER.debug("teamnet: dropped %s from %s: %s", reason.value, key, detail)

    def presence(self, key: str, joined: bool, now_s: float) -> PresenceEvent | None:
        """A liveliness change; the event if it changes a teammate's presence."""
        parsed = keys.parse_key(key)
        if parsed is None or parsed.team != self.team or parsed.topic != keys.ALIVE:
            self._drop(DropReason.BAD_KEY, key, "not a team liveliness key")
            return None
        if parsed.robot == self.robot:
            return None  # our own token (liveliness subscribers see it too)
        peer = self.peers.get(parsed.robot)
        if peer is None:
            self._drop(DropReason.INTRUDER, key, "liveliness of a robot not in the roster")
            return None
        if peer.present == joined:
            return None
        peer.present = joined
        peer.streams.clear()  # a teammate that comes back starts its sequence anew
        if not joined:
            peer.obs = None
            peer.util = None
        _LOGGER.info("teamnet: %s %s", parsed.robot, "joined" if joined else "left")
        return PresenceEvent(parsed.robot, joined, now_s)

    def foreign(self, key: str, payload: bytes | int, rx_s: float) -> None:
        """What the catch-all subscription received: teammates' keys have queues of their
        own (and are skipped here); anything else is dropped with its reason."""
        if key in self.teammate_keys:
            return
        parsed = keys.parse_key(key)
        if parsed is None or parsed.team != self.team or parsed.topic == keys.ALIVE:
            self._drop(DropReason.BAD_KEY, key, "not a team data key")
        elif parsed.robot == self.robot:
            self._drop(DropReason.FORGED, key, "someone else writes under our name")
        else:
            self._drop(DropReason.INTRUDER, key, "not in the roster")

    def receive(self, key: str, payload: bytes | int, now_s: float) -> tuple[str, Message] | None:
        """A sample on a teammate's key: (robot, message) if accepted, else None (counted)."""
        known = self.teammate_keys.get(key)
        if known is None:
            self.foreign(key, payload, now_s)
            return None
        robot, topic, peer = known
        if isinstance(payload, int):
            self._drop(DropReason.OVERSIZED, key, f"{payload} bytes > {self.max_bytes}")
            return None
        if self.rx_filter is not None and self.rx_filter(key, payload):
            self._drop(DropReason.INJECTED, key, "test hook")
            return None
        try:
            msg = decode(payload, self.max_bytes, now_s)  # stamps land on our clock
        except MessageError as e:
            self._drop(e.reason, key, e.detail)
            return None
        if msg.kind != topic:
            self._drop(DropReason.KIND_MISMATCH, key, f"a {msg.kind} message")
            return None
        h = msg.header
        if h.sender != robot:
            self._drop(DropReason.FORGED, key, f"claims to be from {h.sender!r}")
            return None
        why = peer.admit(msg.kind, h.epoch, h.seq)
        if why is not None:
            self._drop(DropReason.OUT_OF_ORDER, key, why)
            return None
        peer.received += 1
        peer.received_by_kind[msg.kind] += 1
        peer.last_rx_s = now_s
        if self.first_rx_s is None:
            self.first_rx_s = now_s
        if isinstance(msg, ObsMessage):
            peer.obs, peer.obs_rx_s = msg.observation, now_s
        elif isinstance(msg, UtilMessage):
            peer.util, peer.util_rx_s = msg.report, now_s
        elif isinstance(msg, StatusMessage):  # a topic's kind is never the referee's
            peer.status = msg.status
        return robot, msg

    def _fresh(self, rx_s: float, now_s: float) -> float | None:
        age = now_s - rx_s
        return age if age <= self.stale_after_s else None

    def teammates(self, now_s: float) -> dict[str, Teammate]:
        """Teammates with fresh data (an observation or utilities younger than the stale
        limit), by name. A teammate whose data are all stale is absent."""
        out: dict[str, Teammate] = {}
        for name, p in self.peers.items():
            obs_age = None if p.obs is None else self._fresh(p.obs_rx_s, now_s)
            util_age = None if p.util is None else self._fresh(p.util_rx_s, now_s)
            if obs_age is None and util_age is None:
                continue
            out[name] = Teammate(
                name,
                p.obs if obs_age is not None else None,
                obs_age,
                p.util if util_age is not None else None,
                util_age,
                self.health(p, now_s),
            )
        return out

    def health(self, p: _Peer, now_s: float) -> LinkHealth:
        total = p.lost + p.received
        return LinkHealth(
            p.present,
            p.received,
            p.lost,
            p.lost / total if total else 0.0,
            None if p.last_rx_s is None else now_s - p.last_rx_s,
        )

    def present(self) -> frozenset[str]:
        return frozenset(n for n, p in self.peers.items() if p.present)

    def status(self, now_s: float) -> dict[str, Any]:
        return {
            "present": sorted(self.present()),
            "dropped": dict(sorted(self.dropped.items())),
            "teammates": {
                name: {
                    "present": h.present,
                    "received": h.received,
                    "received_by_kind": dict(sorted(p.received_by_kind.items())),
                    "lost": h.lost,
                    "lost_by_kind": {k: n for k, n in sorted(p.lost_by_kind.items()) if n},
                    "loss_ratio": round(h.loss_ratio, 4),
                    "restarts": p.restarts,
                    "resyncs": p.resyncs,
                    "last_rx_age_s": None if h.last_rx_age_s is None else round(h.last_rx_age_s, 3),
                }
                for name, p in self.peers.items()
                for h in (self.health(p, now_s),)
            },
        }
