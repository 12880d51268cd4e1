"""Structured logs: one event per line, as human-readable text or as JSON objects.

Extra fields passed with `extra={...}` appear as key=value pairs (human) or JSON members.
"""

from __future__ import annotations

import json
import logging
import sys
import time
from pathlib import Path
from typing import Any, TextIO

from csfd.errors import UsageError

TRACE = 5  # below DEBUG: raw device bytes
logging.addLevelName(TRACE, "TRACE")

_STANDARD_ATTRS = set(logging.makeLogRecord({}).__dict__) | {"message", "asctime"}


def _extras(record: logging.LogRecord) -> dict[str, Any]:
    return {k: v for k, v in record.__dict__.items() if k not in _STANDARD_ATTRS}


def _utc(ts: float) -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(ts)) + f".{int(ts % 1 * 1000):03d}Z"


class JsonFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        event: dict[str, Any] = {
            "ts": _utc(record.created),
            "level": record.levelname.lower(),
            "logger": record.name,
            "msg": record.getMessage(),
        }
        event.update(_extras(record))
        if record.exc_info:
            event["exc"] = self.formatException(record.exc_info)
        return json.dumps(event, default=str, separators=(",", ":"))


class HumanFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        extra = _extras(record)
        robot = extra.pop("robot", None)
        extras = " ".join(f"{k}={v}" for k, v in extra.items())
        who = f"[{robot}] " if robot is not None else ""
        line = (
            f"{_utc(record.created)} {record.levelname:<7} {who}{record.name}: "
            f"{record.getMessage()}"
        )
        if extras:
            line += f"  {extras}"
        if record.exc_info:
            # Keep one event per line: the traceback's newlines are escaped.
            line += "  exc=" + self.formatException(record.exc_info).replace("\n", "\\n")
        return line


class _RobotFilter(logging.Filter):
    """Stamps every event with the robot's name (a team's logs interleave on one machine)."""

    def __init__(self, robot: str) -> None:
        super().__init__()
        self.robot = robot

    def filter(self, record: logging.LogRecord) -> bool:
        record.robot = self.robot
        return True


def setup_logging(fmt: str, level: str, file: str = "", robot: str | None = None) -> None:
    """Configure the root logger once for the process. An unwritable file is a UsageError."""
    stream: TextIO
    if file:
        try:
            Path(file).parent.mkdir(parents=True, exist_ok=True)
            stream = open(file, "a", buffering=1, encoding="utf-8")  # noqa: SIM115 (process-long)
        except OSError as e:
            raise UsageError(f"cannot write the log file {file}: {e.strerror}") from None
    else:
        stream = sys.stderr
    handler = logging.StreamHandler(stream)
    handler.setFormatter(JsonFormatter() if fmt == "json" else HumanFormatter())
    if robot is not None:
        handler.addFilter(_RobotFilter(robot))
    root = logging.getLogger()
    root.handlers[:] = [handler]
    root.setLevel(TRACE if level == "trace" else getattr(logging, level.upper()))
