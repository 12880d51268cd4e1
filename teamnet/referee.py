"""The referee on teamnet: its decisions put on `csf/<team>/referee`, and their reading.

`RefereeSender` (the world host, or a fast match on its in-memory bus) puts a team's
decision at once when it changes and every `period_s` while it does not, so a robot that
starts late learns the state within a period. Only the holder of the referee's credential
may put on that key (zenoh's access control, teamnet.zconfig); the reader on top accepts
only messages of kind `referee` from `src` = REFEREE_NAME, news by sequence within an epoch
(a new epoch is a restarted referee), and counts every drop by reason.

    sender = RefereeSender(bus, "csf")                 # the bus open
    sender.offer(decision, clock.now_s())              # every control period
    reader = RefereeReader("csf", max_bytes=4096)
    for key, payload, rx_s in subscription.take():     # bus.subscribe(reader.key, ...)
        reader.receive(key, payload, rx_s)
    heard = reader.latest(now_s)                       # HeardReferee (with its age) or None
"""

from __future__ import annotations

import collections
import dataclasses
import logging
from typing import Any, Final

from csfd.model.referee import HeardReferee, RefereeDecision
from teamnet import keys
from teamnet.bus import Bus
from teamnet.errors import DropReason, MessageError
from teamnet.messages import DEFAULT_MAX_BYTES, RefereeMessage, decode, encode
from teamnet.policy import Sequencer

_LOGGER = logging.getLogger(__name__)

# The referee repeats an unchanged decision this often: a newcomer waits at most this long.
REFEREE_PERIOD_S: Final = 0.5


def _steady(d: RefereeDecision) -> RefereeDecision:
    """The decision without its running clocks: what a change is judged by."""
    return dataclasses.replace(d, half_clock_s=0.0, played_s=0.0)


class RefereeSender:
    """Puts one team's referee decisions on its referee key (see the module doc)."""

    def __init__(self, bus: Bus, team: str, period_s: float = REFEREE_PERIOD_S) -> None:
        self.key = keys.referee_key(team)
        self._bus = bus
        self._period_s = period_s
        self._seq: Sequencer | None = None
        self._last: RefereeDecision | None = None
        self._last_put_s = 0.0
        self.sent = 0
        self.failures = 0

    def offer(self, decision: RefereeDecision, now_s: float) -> bool:
        """Put `decision` if it differs from the last one put (clocks aside) or the last
        put is `period_s` old; whether it was put. The bus must be open."""
        changed = self._last is None or _steady(decision) != _steady(self._last)
        if not changed and now_s - self._last_put_s < self._period_s:
            return False
        if self._seq is None:  # the epoch is drawn once the bus is open
            self._seq = Sequencer(keys.REFEREE_NAME, self._bus.new_epoch())
        payload = encode(RefereeMessage(self._seq.next("referee", now_s), decision))
        if not self._bus.publish(self.key, payload):
            self.failures += 1
            return False
        self.sent += 1
        self._last, self._last_put_s = decision, now_s
        return True


class RefereeReader:
    """The latest accepted referee decision of one team, with drop counters."""

    def __init__(self, team: str, max_bytes: int = DEFAULT_MAX_BYTES) -> None:
        self.key = keys.referee_key(team)
        self._max_bytes = max_bytes
        self._epoch: int | None = None
        self._seq = -1
        self._latest: RefereeMessage | None = None
        self._rx_s = 0.0
        self.received = 0
        self.dropped: collections.Counter[str] = collections.Counter()

    def _drop(self, reason: DropReason, detail: str) -> None:
        self.dropped[reason.value] += 1
        _LOGGER.debug("teamnet: referee message dropped (%s): %s", reason.value, detail)

    def receive(self, key: str, payload: bytes | int, rx_s: float) -> RefereeMessage | None:
        """A sample on the referee key: the message if accepted, else None (counted)."""
        if key != self.key:
            self._drop(DropReason.BAD_KEY, key)
            return None
        if isinstance(payload, int):
            self._drop(DropReason.OVERSIZED, f"{payload} bytes")
            return None
        try:
            msg = decode(payload, self._max_bytes)
        except MessageError as e:
            self._drop(e.reason, e.detail)
            return None
        if not isinstance(msg, RefereeMessage):
            self._drop(DropReason.KIND_MISMATCH, f"a {msg.kind} message")
            return None
        h = msg.header
        if h.sender != keys.REFEREE_NAME:
            self._drop(DropReason.FORGED, f"claims to be from {h.sender!r}")
            return None
        if h.epoch == self._epoch and h.seq <= self._seq:
            self._drop(DropReason.OUT_OF_ORDER, f"seq {h.seq} after {self._seq}")
            return None
        if self._latest is None or h.epoch != self._epoch:
            _LOGGER.info("teamnet: hearing the referee (epoch %d)", h.epoch)
        self._epoch, self._seq = h.epoch, h.seq
        self._latest, self._rx_s = msg, rx_s
        self.received += 1
        return msg

    def latest(self, now_s: float) -> HeardReferee | None:
        """The last accepted decision and its age on our clock; None if none arrived."""
        if self._latest is None:
            return None
        return HeardReferee(self._latest.decision, max(0.0, now_s - self._rx_s),
                            self._latest.header.seq)  # fmt: skip

    def status(self, now_s: float) -> dict[str, Any]:
        heard = self.latest(now_s)
        return {
            "heard": heard is not None,
            "phase": None if heard is None else heard.decision.phase.value,
            "age_s": None if heard is None else round(heard.age_s, 3),
            "seq": None if heard is None else heard.seq,
            "received": self.received,
            "dropped": dict(sorted(self.dropped.items())),
        }
