"""The Foxglove layout shipped as etc/foxglove/layout.json (Foxglove's layout file format:
`configById` panels and the `layout` split tree, as the app's "Import from file" reads).

    python -m csfd.view.layout > etc/foxglove/layout.json    # after the team changes

Panels: a 3D panel on the scene (the view's `/field/scene`; the logs' `/field`, poses and
laser scans when the app opens an MCAP file directly), seen from above with the field
fixed; a table of the team (`/team`); a plot of every robot's loop lateness (the live
status, the logs' health records); the raw status of the first robot. A test checks that
the shipped file is this one for the shipped team.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from typing import Any

from csfd.view.scene import FIELD_FRAME
from csfd.view.server import SCENE_TOPIC, TEAM_TOPIC, status_topic

LOGGED_FIELD_TOPIC = "/field"  # the game log's field (csfd.gamelog.channels.FIELD_TOPIC)


def logged_topic(robot: str, channel: str) -> str:
    """A robot's topic in the game log (csfd.gamelog.channels.robot_topic)."""
    return f"/robot/{robot}/{channel}"


def layout(robots: Sequence[str]) -> dict[str, Any]:
    """The layout for a team of `robots`: the field in 3D beside the team's table, the loop
    lateness plot and the first robot's raw status."""
    first = robots[0] if robots else "robot"
    raw = {"topicPath": status_topic(first), "diffEnabled": False, "diffMethod": "custom",
           "diffTopicPath": "", "showFullMessageForDiff": False}  # fmt: skip
    return {
        "configById": {
            "3D!field": _field_panel(robots),
            "Table!team": {"topicPath": f"{TEAM_TOPIC}.robots"},
            "Plot!loop": _lateness_plot(robots),
            "RawMessages!status": raw,
        },
        "globalVariables": {},
        "userNodes": {},
        "playbackConfig": {"speed": 1.0},
        "layout": {
            "direction": "row",
            "first": "3D!field",
            "second": {
                "direction": "column",
                "first": "Table!team",
                "second": {"direction": "column", "first": "Plot!loop",
                           "second": "RawMessages!status", "splitPercentage": 50},
                "splitPercentage": 30,
            },
            "splitPercentage": 62,
        },
    }  # fmt: skip


def _field_panel(robots: Sequence[str]) -> dict[str, Any]:
    """The 3D panel: the field seen from above, the scene and each robot's logged pose and
    scan."""
    topics: dict[str, Any] = {SCENE_TOPIC: {"visible": True}, LOGGED_FIELD_TOPIC: {"visible": True}}
    for r in robots:
        topics[logged_topic(r, "pose")] = {"visible": True}
        topics[logged_topic(r, "scan")] = {"visible": True, "pointSize": 3}
    return {
        "cameraState": {
            "perspective": False, "distance": 13.0, "phi": 0.0, "thetaOffset": 90.0,
            "targetOffset": [0.0, 0.0, 0.0], "target": [0.0, 0.0, 0.0],
            "targetOrientation": [0.0, 0.0, 0.0, 1.0], "fovy": 45.0, "near": 0.5, "far": 5000.0,
        },
        "followMode": "follow-none",
        "followTf": FIELD_FRAME,
        "scene": {"enableStats": False, "labelScaleFactor": 1.0},
        "transforms": {},
        "topics": topics,
        "layers": {"grid": {"visible": False, "layerId": "foxglove.Grid", "instanceId": "grid"}},
        "imageMode": {},
    }  # fmt: skip


def _lateness_plot(robots: Sequence[str]) -> dict[str, Any]:
    """Each robot's control-loop lateness, live (its status) and logged (its health)."""
    paths = []
    for r in robots:
        paths.append({"value": f"{status_topic(r)}.loop.lateness_p99_s", "enabled": True,
                      "timestampMethod": "receiveTime", "label": f"{r} (live)"})  # fmt: skip
        paths.append({"value": f"{logged_topic(r, 'health')}.loop.lateness_p99_s",
                      "enabled": True, "timestampMethod": "receiveTime",
                      "label": f"{r} (log)"})  # fmt: skip
    return {
        "title": "control loop lateness, p99 over the last minute (s)",
        "paths": paths,
        "showXAxisLabels": True,
        "showYAxisLabels": True,
        "showLegend": True,
        "legendDisplay": "floating",
        "isSynced": True,
        "xAxisVal": "timestamp",
    }


def layout_json(robots: Sequence[str]) -> str:
    return json.dumps(layout(robots), indent=2) + "\n"


def main() -> None:
    from csfd.config import load_layers
    from csfd.paths import checkout_config_dir

    etc = checkout_config_dir()
    if etc is None:
        raise SystemExit("run this in a checkout: it writes the checkout's etc/foxglove/")
    merged, _ = load_layers(etc, None)
    sys.stdout.write(layout_json([str(m) for m in merged["team"]["members"]]))


if __name__ == "__main__":
    main()
