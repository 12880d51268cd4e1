"""The view's Foxglove WebSocket server (foxglove-sdk) and its channels.

The channels (docs/view.md), the same live and in a replay of the view's own records:

| topic | schema | what |
|---|---|---|
| `/field/scene` | `foxglove.SceneUpdate` | the field (1 Hz); the team, balls, truth (each update) |
| `/team` | JSON | one row per robot: pose, role, skill, ball, ages (for a Table panel) |
| `/robots/<name>/status` | JSON | the robot's status snapshot (loop timing, devices), 1 Hz |
| `/truth` | JSON | the world's ground truth, when a simulated world runs |

One server per `foxglove.Context`, so that two views (or a test's) in one process do not
share channels.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any, Final

import foxglove
from foxglove.channels import SceneUpdateChannel

from csfd.view.errors import ViewError
from csfd.view.foxglove_scene import to_scene_update
from csfd.view.scene import Scene

_LOGGER = logging.getLogger(__name__)

SCENE_TOPIC: Final = "/field/scene"
TEAM_TOPIC: Final = "/team"
TRUTH_TOPIC: Final = "/truth"
DEFAULT_PORT: Final = 8765
# What the Foxglove app needs of a JSON channel's schema over the WebSocket: an object.
ANY_OBJECT: Final[dict[str, Any]] = {"type": "object"}


def status_topic(robot: str) -> str:
    return f"/robots/{robot}/status"


@dataclass(frozen=True, slots=True)
class ChannelSpec:
    """A channel the server declares before it serves: its topic, and a schema and encoding
    (none: a JSON object channel)."""

    topic: str
    schema: foxglove.Schema | None = None
    encoding: str = "json"


class ViewServer:
    """A foxglove-sdk WebSocket server on (host, port) with the view's channels. `port=0`
    takes a free one (`port` says which).

    Every channel in `channels` (and the scene's) is made before the server starts, so a
    client is told of all of them when it connects. A channel made later is advertised to
    connected clients before the sdk (0.30) records it for them: a client that subscribes
    at once, as the Foxglove app does, is answered "Unknown channel ID" and gets nothing on
    it (the view's test of a real daemon hung on this about once in ten runs)."""

    def __init__(
        self, host: str, port: int, name: str = "csfd view", channels: Iterable[ChannelSpec] = ()
    ) -> None:
        self.context = foxglove.Context()
        self._scene = SceneUpdateChannel(SCENE_TOPIC, context=self.context)
        self._channels: dict[str, foxglove.Channel] = {}
        for spec in channels:
            self.channel(spec.topic, spec.schema, spec.encoding)
        try:
            self._server = foxglove.start_server(
                name=name, host=host, port=port, context=self.context
            )
        except Exception as e:  # noqa: BLE001 - the sdk raises its own RuntimeError kinds
            self._close_channels()
            raise ViewError(f"cannot serve on {host}:{port}: {e}") from None
        self.port: int = self._server.port
        self.host = host
        self.unsendable: dict[str, int] = {}
        _LOGGER.info("view: serving on ws://%s:%d", host, self.port)

    def publish_scene(self, scene: Scene, stamp_ns: int) -> None:
        self._scene.log(to_scene_update(scene, stamp_ns), log_time=stamp_ns)

    def channel(
        self, topic: str, schema: foxglove.Schema | None = None, encoding: str = "json"
    ) -> foxglove.Channel:
        """The channel of `topic`, made on first use (a JSON object channel unless a schema
        and encoding are given, as a replay does for the logs' own channels)."""
        ch = self._channels.get(topic)
        if ch is None:
            ch = foxglove.Channel(topic, schema=schema or ANY_OBJECT, message_encoding=encoding,
                                  context=self.context)  # fmt: skip
            self._channels[topic] = ch
        return ch

    def publish_json(self, topic: str, record: Mapping[str, Any], stamp_ns: int) -> None:
        """`record` as JSON on `topic`; one that JSON cannot carry (NaN, infinity) is counted
        in `unsendable` and logged once per topic."""
        try:
            data = json.dumps(record, allow_nan=False, default=str).encode()
        except ValueError as e:
            self.unsendable[topic] = self.unsendable.get(topic, 0) + 1
            if self.unsendable[topic] == 1:
                _LOGGER.warning("view: a %s record not sent (%s); further ones counted", topic, e)
            return
        self.channel(topic).log(data, log_time=stamp_ns)

    def publish_raw(self, topic: str, data: bytes, stamp_ns: int) -> None:
        """Bytes on a channel made before with `channel` (a replay's)."""
        self._channels[topic].log(data, log_time=stamp_ns)

    def _close_channels(self) -> None:
        self._scene.close()
        for ch in self._channels.values():
            ch.close()

    def close(self) -> None:
        self._close_channels()
        self._server.stop()
