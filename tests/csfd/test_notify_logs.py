"""sd_notify datagrams (path and abstract sockets) and the two log formats."""

from __future__ import annotations

import json
import logging
import os
import socket
from pathlib import Path

import pytest

from csfd.logs import HumanFormatter, JsonFormatter
from csfd.notify import Notifier

# The datagrams are queued before the test reads them: this only guards against a hang.
RECV_TIMEOUT_S = 30.0


@pytest.mark.parametrize("abstract", [False, True])
def test_notifications_reach_the_socket(tmp_path: Path, abstract: bool) -> None:
    name = f"csfd-test-{os.getpid()}" if abstract else str(tmp_path / "n.sock")
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    listener.bind("\0" + name if abstract else name)
    listener.settimeout(RECV_TIMEOUT_S)
    try:
        n = Notifier({"NOTIFY_SOCKET": "@" + name if abstract else name})
        assert n.extend_timeout(2.5, "warming")
        assert n.ready("up")
        assert n.watchdog()
        assert n.stopping()
        got = [listener.recv(1024).decode() for _ in range(4)]
        assert got == ["EXTEND_TIMEOUT_USEC=2500000\nSTATUS=warming", "READY=1\nSTATUS=up",
                       "WATCHDOG=1", "STOPPING=1"]  # fmt: skip
        n.close()
    finally:
        listener.close()


def test_without_systemd_nothing_is_sent() -> None:
    n = Notifier({})
    assert not n.enabled
    assert not n.ready()


def test_a_missing_socket_is_counted_not_raised(tmp_path: Path) -> None:
    n = Notifier({"NOTIFY_SOCKET": str(tmp_path / "gone.sock")})
    assert not n.watchdog()
    assert not n.watchdog()
    assert n.failures == 2
    n.close()


def test_watchdog_usec_is_read_only_for_our_pid() -> None:
    assert Notifier({"WATCHDOG_USEC": "2000000"}).watchdog_timeout_s == 2.0
    other = str(os.getpid() + 1)
    assert Notifier({"WATCHDOG_USEC": "2000000", "WATCHDOG_PID": other}).watchdog_timeout_s is None


def record(msg: str, **extra: object) -> logging.LogRecord:
    r = logging.makeLogRecord({"name": "csfd.x", "levelno": 20, "levelname": "INFO", "msg": msg})
    r.__dict__.update(extra)
    return r


def test_json_log_is_one_object_per_event_with_extras() -> None:
    line = JsonFormatter().format(record("cycle %d late", robot="alpha"))
    event = json.loads(line)
    assert event["msg"] == "cycle %d late"
    assert event["robot"] == "alpha"
    assert event["level"] == "info"


def test_human_log_keeps_tracebacks_on_one_line() -> None:
    try:
        raise RuntimeError("boom\nsecond line")
    except RuntimeError:
        import sys

        r = record("failed")
        r.exc_info = sys.exc_info()
    line = HumanFormatter().format(r)
    assert "\n" not in line
    assert "RuntimeError: boom" in line
