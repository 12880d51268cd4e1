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

Each teammate's one-way latency is measured from round trips, NTP-style, because clocks are
never compared: our `util` echoes each teammate's last `t_ms` with how long we held it
(`echoes()`), and a teammate's echo of our stamp gives the round trip on our clock alone,
(received now - our t then) - held. Half a low quantile of the last `LATENCY_WINDOW` round
trips is the estimate (queueing only adds delay, so the low end is the flight; a quantile
rather than NTP's minimum, so a few forged or lucky echoes cannot pull it), with its spread
from their interquartile range. An echo that cannot be a round trip of ours (held < 0 or
too long, a stamp we never sent, a round trip < 0 or too long) is dropped and counted by
reason (`echo_dropped`); the message it came with is kept.
"""

from __future__ import annotations

import collections
import dataclasses
import logging
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Final

from csfd.model.reports import UtilityReport
from csfd.model.world import Observation
from teamnet import keys
from teamnet.errors import DropReason, MessageError, TeamnetError
from teamnet.messages import (
    Echo,
    Header,
    Kind,
    Message,
    ObsMessage,
    StatusMessage,
    UtilMessage,
    decode,
)
from teamnet.schema import ms

_LOGGER = logging.getLogger(__name__)

RxFilter = Callable[[str, bytes], bool]

# Round trips kept per teammate (a util a cycle at 10 Hz: about 3 s), how many make a first
# estimate, and the quantile of them whose half is the one-way latency.
LATENCY_WINDOW: Final = 32
LATENCY_MIN_SAMPLES: Final = 8
LATENCY_QUANTILE: Final = 0.25
# An echo held longer than this, or a round trip longer, is not a live link's (a teammate's
# data are stale after about a second).
MAX_HELD_MS: Final = 5000
MAX_ROUND_TRIP_S: Final = 5.0
# ms rounding of t_ms and held_ms on either side can make a short round trip a hair negative.
ROUND_TRIP_ROUNDING_S: Final = 0.002
# Our own stamps an echo may name (obs + util at 10 Hz: 6 s).
SENT_STAMPS_KEPT: Final = 128
# The kinds whose stamps a sender remembers (TeamNode sends its status a few ms after a
# util and does not keep its stamp): only their stamps are echoed back.
ECHOED_KINDS: Final = frozenset({"obs", "util"})
# The gain of the running mean of the stamps' lead on the arrival (a few dozen messages).
STAMP_LEAD_GAIN: Final = 0.05
# The spread of a normal distribution from its interquartile range.
IQR_PER_SIGMA: Final = 1.349


@dataclass(frozen=True, slots=True)
class LatencyEstimate:
    """A teammate's one-way message latency (its `t_ms` to our receipt), from round trips."""

    one_way_s: float
    sigma_s: float  # the flight's spread about it (symmetric legs assumed)
    samples: int  # round trips in the window
    # How much earlier than their arrival its data are stamped, on the mean: 0 with exact
    # arrival stamps; with the zenoh ring's "the take before", half the interval between
    # takes (an arrival falls anywhere in it).
    stamp_lead_s: float = 0.0

    @property
    def data_delay_s(self) -> float:
        """How much older a teammate's data are than their stamps on our clock say (the
        flight, less what the stamping took off already): what the fusion moves them back."""
        return self.one_way_s - self.stamp_lead_s


def latency_from_round_trips(round_trips_s: Sequence[float]) -> LatencyEstimate | None:
    """Half the `LATENCY_QUANTILE` of the round trips, and the one-way spread from their
    interquartile range (a round trip's spread is sqrt(2) one leg's); None for too few."""
    n = len(round_trips_s)
    if n < LATENCY_MIN_SAMPLES:
        return None
    s = sorted(round_trips_s)
    low, q3 = s[int(LATENCY_QUANTILE * (n - 1))], s[int(0.75 * (n - 1))]
    q1 = s[int(0.25 * (n - 1))]
    sigma = max((q3 - q1) / IQR_PER_SIGMA / math.sqrt(2.0), ROUND_TRIP_ROUNDING_S / 2)
    return LatencyEstimate(low / 2.0, sigma, n)


@dataclass(frozen=True, slots=True)
class PresenceEvent:
    robot: str
    joined: bool  # True: the teammate's liveliness token appeared; False: it went away
    stamp_s: float  # our clock


def _latency_fields(latency: LatencyEstimate | None) -> dict[str, float | None]:
    if latency is None:
        return {"latency_ms": None, "latency_sigma_ms": None, "data_delay_ms": None}
    return {
        "latency_ms": round(1000 * latency.one_way_s, 1),
        "latency_sigma_ms": round(1000 * latency.sigma_s, 1),
        "data_delay_ms": round(1000 * latency.data_delay_s, 1),
    }


@dataclass(frozen=True, slots=True)
class LinkHealth:
    present: bool  # its liveliness token is alive
    received: int  # accepted messages
    lost: int  # messages missing from its sequence numbers
    loss_ratio: float  # lost / (lost + received), 0 when nothing arrived
    last_rx_age_s: float | None  # since its last accepted message
    latency: LatencyEstimate | None = None  # None until enough round trips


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
    # Its last two stamps heard (t_ms, our receipt), to echo back; the round trips measured.
    heard: collections.deque[tuple[int, float]] = dataclasses.field(
        default_factory=lambda: collections.deque(maxlen=2)
    )
    round_trips: collections.deque[float] = dataclasses.field(
        default_factory=lambda: collections.deque(maxlen=LATENCY_WINDOW)
    )
    latency: LatencyEstimate | None = None
    echoed_ms: int | None = None  # our stamp its last echo named (a cycle may repeat it)
    stamp_lead_s: float | None = None  # a running mean of (take - stamp) / 2 (LatencyEstimate)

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

    def next(self, kind: Kind, stamp_s: float, echoes: tuple[Echo, ...] = ()) -> Header:
        seq = self._seq[kind]
        self._seq[kind] = (seq + 1) & 0xFFFFFFFF  # wraps within the wire's 32 bits
        return Header(self.sender, seq, stamp_s, self.epoch, echoes)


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
        self.echo_dropped: collections.Counter[str] = collections.Counter()
        self._sent_ms: collections.OrderedDict[int, None] = collections.OrderedDict()

    # -- round trips -----------------------------------------------------------------------

    def sent(self, stamp_s: float) -> None:
        """Our obs or util with this header stamp went out: an echo may name it."""
        t_ms = ms(stamp_s)
        self._sent_ms[t_ms] = None
        self._sent_ms.move_to_end(t_ms)
        if len(self._sent_ms) > SENT_STAMPS_KEPT:
            self._sent_ms.popitem(last=False)

    def echoes(self, stamp_s: float, limit: int) -> tuple[Echo, ...]:
        """What a message of ours stamped `stamp_s` echoes: per teammate heard lately, its
        newest stamp that arrived before `stamp_s` and how long before."""
        out = []
        for name, p in self.peers.items():
            for t_ms, rx_s in reversed(p.heard):
                held_s = stamp_s - rx_s
                if 0.0 <= held_s <= self.stale_after_s:
                    out.append(Echo(name, t_ms, ms(held_s)))
                    break
            if len(out) == limit:
                break
        return tuple(out)

    def _round_trip(self, peer: _Peer, e: Echo, now_s: float) -> None:
        rtt_s = now_s - e.t_ms / 1000.0 - e.held_ms / 1000.0
        if e.held_ms < 0:
            why = "negative_held"
        elif e.held_ms > MAX_HELD_MS:
            why = "held_too_long"
        elif e.t_ms not in self._sent_ms:
            why = "not_our_stamp"
        elif rtt_s < -ROUND_TRIP_ROUNDING_S:
            why = "negative_round_trip"
        elif rtt_s > MAX_ROUND_TRIP_S:
            why = "round_trip_too_long"
        elif e.t_ms == peer.echoed_ms:
            return  # the same stamp again: one round trip, counted once
        else:
            peer.echoed_ms = e.t_ms
            peer.round_trips.append(max(rtt_s, 0.0))
            est = latency_from_round_trips(peer.round_trips)
            peer.latency = (
                None
                if est is None
                else dataclasses.replace(est, stamp_lead_s=peer.stamp_lead_s or 0.0)
            )
            return
        self.echo_dropped[why] += 1
        _LOGGER.debug("teamnet: echo dropped (%s): %s", why, e)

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

    def receive(
        self, key: str, payload: bytes | int, now_s: float, arrived_s: float | None = None
    ) -> tuple[str, Message] | None:
        """A sample on a teammate's key: (robot, message) if accepted, else None (counted).
        `now_s` stamps its data; `arrived_s` (default `now_s`), never before its true
        arrival, times its round trips."""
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
        arrived = now_s if arrived_s is None else arrived_s
        lead = (arrived - now_s) / 2.0
        mean = peer.stamp_lead_s
        peer.stamp_lead_s = lead if mean is None else mean + STAMP_LEAD_GAIN * (lead - mean)
        if msg.kind in ECHOED_KINDS:
            peer.heard.append((ms(h.stamp_s), arrived))
        for echo in h.echoes:
            if echo.to == self.robot:
                self._round_trip(peer, echo, arrived)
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
            p.latency,
        )

    def present(self) -> frozenset[str]:
        return frozenset(n for n, p in self.peers.items() if p.present)

    def status(self, now_s: float) -> dict[str, Any]:
        return {
            "present": sorted(self.present()),
            "dropped": dict(sorted(self.dropped.items())),
            "echo_dropped": dict(sorted(self.echo_dropped.items())),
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
                    **_latency_fields(p.latency),
                }
                for name, p in self.peers.items()
                for h in (self.health(p, now_s),)
            },
        }
