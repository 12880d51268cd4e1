"""The game log's channels: topic, schema and message encoding of each (docs/logs.md has the
table and the fields).

Our own records are JSON with a JSON Schema (`csfd.*`); poses, laser scans and the field
are Foxglove's well-known protobuf schemas (`foxglove.*`, from foxglove-sdk), so that the
Foxglove app shows them in its 3D panel without a layout of ours. Every file of a log
registers every channel of its writer, so that a rotated file stands on its own.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import foxglove.messages as fg

JSON = "json"
PROTOBUF = "protobuf"
JSON_SCHEMA = "jsonschema"

# The field frame of every pose and scan: origin at the centre spot, x towards the
# opponent goal, metres and radians (docs/architecture.md).
FIELD_FRAME = "field"
FIELD_TOPIC = "/field"
WORLD_PREFIX = "/world"


@dataclass(frozen=True, slots=True)
class ChannelSpec:
    """One channel as the MCAP file declares it."""

    topic: str
    schema_name: str
    schema_encoding: str
    schema_data: bytes
    message_encoding: str


def robot_topic(robot: str, channel: str) -> str:
    """`/robot/<name>/<channel>`: a robot's channels (a robot may be called anything, even
    "world", without meeting the world's topics)."""
    return f"/robot/{robot}/{channel}"


def topic_robot(topic: str) -> tuple[str, str] | None:
    """(robot, channel) of a robot's topic, None for any other."""
    parts = topic.split("/")
    if len(parts) == 4 and parts[0] == "" and parts[1] == "robot":
        return parts[2], parts[3]
    return None


# -- JSON Schemas ----------------------------------------------------------------------------

_NUM: dict[str, Any] = {"type": "number"}
_INT: dict[str, Any] = {"type": "integer"}
_STR: dict[str, Any] = {"type": "string"}
_BOOL: dict[str, Any] = {"type": "boolean"}


def _nullable(schema: Mapping[str, Any]) -> dict[str, Any]:
    return {"anyOf": [dict(schema), {"type": "null"}]}


def _obj(props: Mapping[str, Any], *, required: bool = True) -> dict[str, Any]:
    out: dict[str, Any] = {"type": "object", "properties": dict(props)}
    if required:
        out["required"] = list(props)
    return out


def _array(items: Mapping[str, Any]) -> dict[str, Any]:
    return {"type": "array", "items": dict(items)}


_POINT = _obj({"x_m": _NUM, "y_m": _NUM})
_POSE = _obj({"x_m": _NUM, "y_m": _NUM, "theta_rad": _NUM})
_POSE_ESTIMATE = _obj(
    {
        "x_m": _NUM, "y_m": _NUM, "theta_rad": _NUM, "sigma_xy_m": _NUM,
        "sigma_theta_rad": _NUM,
        "covariance": {**_array(_NUM), "description": "(x, y, theta) row-major 3 x 3"},
        "stamp_s": _NUM,
    }
)  # fmt: skip
_BALL_ESTIMATE = _obj(
    {
        "x_m": _NUM, "y_m": _NUM, "vx_m_s": _NUM, "vy_m_s": _NUM, "sigma_m": _NUM,
        "covariance": {**_array(_NUM), "description": "(x, y) row-major 2 x 2"},
        "stamp_s": _NUM,
    }
)  # fmt: skip
_TEAMMATE = _obj(
    {"name": _STR, "x_m": _NUM, "y_m": _NUM, "theta_rad": _NUM, "sigma_xy_m": _NUM,
     "role": _nullable(_STR), "has_ball": _BOOL, "stamp_s": _NUM}
)  # fmt: skip
_OBSTACLE = _obj(
    {"x_m": _NUM, "y_m": _NUM, "radius_m": _NUM, "sigma_m": _NUM,
     "teammate": _nullable(_STR)}
)  # fmt: skip
# Every record of ours carries its stamp on the writer's clock (`t_s`, monotonic seconds)
# and the control cycle it belongs to where it has one.
_STAMP = {"t_s": _NUM}
_CYCLE = {"t_s": _NUM, "cycle": _INT}

SCHEMAS: dict[str, dict[str, Any]] = {
    "csfd.WorldModel": _obj(
        {
            **_CYCLE,
            "pose": _POSE_ESTIMATE,
            "ball": _nullable(_BALL_ESTIMATE),
            "teammates": _array(_TEAMMATE),
            "opponents": _array(_OBSTACLE),
        }
    ),
    "csfd.Percepts": _obj(
        {
            **_CYCLE,
            "odometry": _nullable(_obj({**_POSE["properties"], "stamp_s": _NUM})),
            "ball_sightings": _array(
                _obj({"x_m": _NUM, "y_m": _NUM, "distance_m": _NUM, "stamp_s": _NUM})
            ),
            "scan": _nullable(_obj({"stamp_s": _NUM, "beams": _INT, "returns": _INT})),
        }
    ),
    "csfd.Plan": _obj(
        {
            **_CYCLE,
            "manoeuvre": _nullable(_STR),
            "target": _nullable(_POSE),
            "at_target": _BOOL,
            "waypoints": _array(_POINT),
        }
    ),
    "csfd.Role": _obj(
        {
            **_CYCLE,
            "role": _nullable(_STR),
            "wanted": _nullable(_STR),
            "at_target": _BOOL,
            "target": _nullable(_POSE),
            "utilities": {"type": "object", "additionalProperties": _NUM},
            "positions": {"type": "object", "additionalProperties": _POINT},
            "assignment": {"type": "object", "additionalProperties": _STR},
            "skill": _nullable(_STR),
        }
    ),
    "csfd.MotionCommand": _obj(
        {
            **_CYCLE,
            "v_m_s": _NUM,
            "omega_rad_s": _NUM,
            "waypoints": _INT,
            "note": _STR,
            "plan_failed": _BOOL,
        }
    ),  # fmt: skip
    "csfd.LoopCycle": _obj({**_CYCLE, "lateness_s": _NUM}),
    "csfd.Health": _obj(
        {
            **_STAMP,
            "state": _STR,
            "loop": {"type": "object", "additionalProperties": _nullable(_NUM)},
            "tasks": {"type": "object", "additionalProperties": _STR},
            "devices": {"type": "object"},
            "control": {"type": "object"},
            "recorder": {"type": "object", "additionalProperties": _INT},
        },
        required=False,
    ),
    "csfd.GroundTruth": _obj(
        {
            **_STAMP,
            "world_s": _NUM,
            "played_s": _NUM,
            "phase": _STR,
            "ball": _POINT,
            "robots": _array(
                _obj({"name": _STR, "team": _STR, "x_m": _NUM, "y_m": _NUM, "theta_rad": _NUM})
            ),
        }
    ),
    "csfd.RefereeEvent": _obj(
        {
            **_STAMP,
            "played_s": _NUM,
            "kind": _STR,
            "team": _nullable(_STR),
            "detail": _STR,
            "spot": _nullable(_POINT),
        }
    ),  # fmt: skip
    "csfd.MatchStatus": _obj(
        {
            **_STAMP,
            "phase": _STR,
            "half": _INT,
            "played_s": _NUM,
            "score": _obj({"us": _INT, "them": _INT}),
        },
        required=False,
    ),  # fmt: skip
    "csfd.MatchSummary": {"type": "object", "description": "csfd match's world summary"},
}


def json_channel(topic: str, schema_name: str) -> ChannelSpec:
    schema = {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": schema_name}
    data = json.dumps(schema | SCHEMAS[schema_name], sort_keys=True).encode()
    return ChannelSpec(topic, schema_name, JSON_SCHEMA, data, JSON)


def foxglove_channel(topic: str, message_class: Any) -> ChannelSpec:
    """A channel of one of foxglove-sdk's well-known messages (protobuf)."""
    schema = message_class.get_schema()
    return ChannelSpec(topic, schema.name, schema.encoding, bytes(schema.data), PROTOBUF)


# A robot's JSON channels: channel name -> schema.
ROBOT_JSON = {
    "world_model": "csfd.WorldModel",
    "percepts": "csfd.Percepts",
    "plan": "csfd.Plan",
    "role": "csfd.Role",
    "command": "csfd.MotionCommand",
    "loop": "csfd.LoopCycle",
    "health": "csfd.Health",
}
WORLD_JSON = {
    "truth": "csfd.GroundTruth",
    "referee": "csfd.RefereeEvent",
    "status": "csfd.MatchStatus",
    "summary": "csfd.MatchSummary",
}


def robot_channels(robot: str) -> tuple[ChannelSpec, ...]:
    return (
        *(json_channel(robot_topic(robot, c), s) for c, s in ROBOT_JSON.items()),
        foxglove_channel(robot_topic(robot, "pose"), fg.PoseInFrame),
        foxglove_channel(robot_topic(robot, "scan"), fg.LaserScan),
        foxglove_channel(FIELD_TOPIC, fg.SceneUpdate),
    )


def world_channels() -> tuple[ChannelSpec, ...]:
    return (
        *(json_channel(f"{WORLD_PREFIX}/{c}", s) for c, s in WORLD_JSON.items()),
        foxglove_channel(FIELD_TOPIC, fg.SceneUpdate),
    )
