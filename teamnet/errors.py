"""The teamnet package's exception tree."""

from __future__ import annotations

import enum


class TeamnetError(Exception):
    """Root of every error teamnet raises on purpose."""


class DropReason(enum.Enum):
    """Why a received message was dropped (the node counts each reason)."""

    OVERSIZED = "oversized"  # longer than the configured maximum
    NOT_MSGPACK = "not_msgpack"  # not one complete msgpack value
    NOT_A_MAP = "not_a_map"  # msgpack, but not a map
    VERSION = "version"  # a schema version we do not speak
    MISSING = "missing"  # a required field is missing
    BAD_TYPE = "bad_type"  # a field has the wrong type
    BAD_VALUE = "bad_value"  # a field is out of range, not finite, or not allowed
    UNKNOWN_KIND = "unknown_kind"  # a message kind we do not know
    BAD_KEY = "bad_key"  # the zenoh key is not one of the team's keys
    INTRUDER = "intruder"  # the sender is not in the team roster
    FORGED = "forged"  # the payload's sender differs from the robot named by the key
    KIND_MISMATCH = "kind_mismatch"  # the payload's kind differs from the key's topic
    OUT_OF_ORDER = "out_of_order"  # older than (or a repeat of) what we already hold
    INBOX_FULL = "inbox_full"  # the bounded zenoh->asyncio inbox overflowed (oldest dropped)
    INJECTED = "injected"  # dropped by the test hook that simulates loss


class MessageError(TeamnetError, ValueError):
    """A message that cannot be encoded or was rejected on receipt, with the reason."""

    def __init__(self, reason: DropReason, detail: str) -> None:
        self.reason = reason
        self.detail = detail
        super().__init__(f"{reason.value}: {detail}")


class InvalidName(TeamnetError, ValueError):
    """A robot or team name that cannot be a chunk of the key space."""
