"""The shipped Foxglove layout: the generator's for the shipped team, on the view's and the
game log's topics."""

from __future__ import annotations

import json
from typing import Any

from csfd.config import load_layers
from csfd.gamelog.channels import FIELD_TOPIC, robot_channels
from csfd.view.layout import layout, layout_json
from csfd.view.server import SCENE_TOPIC, TEAM_TOPIC, status_topic
from tests.conftest import ETC

SHIPPED = ETC / "foxglove" / "layout.json"


def members() -> list[str]:
    merged, _ = load_layers(ETC, None)
    return [str(m) for m in merged["team"]["members"]]


def test_the_shipped_layout_is_the_generated_one() -> None:
    assert SHIPPED.read_text() == layout_json(members()), (
        "etc/foxglove/layout.json is stale: python -m csfd.view.layout > etc/foxglove/layout.json"
    )


def _topics(config: dict[str, Any]) -> set[str]:
    three_d = config["3D!field"]["topics"]
    plotted = {p["value"].split(".", 1)[0] for p in config["Plot!loop"]["paths"]}
    table = config["Table!team"]["topicPath"].split(".", 1)[0]
    return {*three_d, *plotted, table, config["RawMessages!status"]["topicPath"]}


def test_every_panel_shows_a_topic_the_view_or_the_game_log_has() -> None:
    team = members()
    config = json.loads(SHIPPED.read_text())["configById"]
    view = {SCENE_TOPIC, TEAM_TOPIC, *(status_topic(r) for r in team)}
    logged = {FIELD_TOPIC, *(c.topic for r in team for c in robot_channels(r))}
    assert _topics(config) <= view | logged
    assert SCENE_TOPIC in config["3D!field"]["topics"]
    assert config["3D!field"]["followTf"] == "field"
    # the layout's panel tree names exactly the configured panels
    tree = json.dumps(layout(team)["layout"])
    assert all(f'"{panel}"' in tree for panel in config)
