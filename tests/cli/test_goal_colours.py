"""Which goal is whose has one source, `[vision] opponent_goal`: the plots draw the opponent
goal (+x in our frame) in that colour, and our own goal (-x) in the other."""

from __future__ import annotations

import shutil
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest

from csfd.config import load_config
from csfd.plotting.roles import GOAL_COLOURS, configured_opponent_goal
from csfd.plotting.team import plot_team
from tests.cli.helpers import REPO, csfd

FIELD = load_config(REPO / "etc", "alpha").field
# matplotlib's named colours as 8-bit RGB
RGB = {"gold": (255, 215, 0), "royalblue": (65, 105, 225), "orange": (255, 165, 0)}


def _config(tmp_path: Path, opponent_goal: str) -> Path:
    config = tmp_path / "etc"
    shutil.copytree(REPO / "etc", config, ignore=shutil.ignore_patterns("examples"))
    defaults = config / "defaults.toml"
    text = defaults.read_text(encoding="utf-8")
    assert 'opponent_goal = "yellow"' in text
    defaults.write_text(
        text.replace('opponent_goal = "yellow"', f'opponent_goal = "{opponent_goal}"'),
        encoding="utf-8",
    )
    return config


def _columns(png: Path, colour: str) -> np.ndarray:
    """The x pixel columns where the figure shows `colour` (within a few levels)."""
    image = matplotlib.image.imread(png)[..., :3] * 255.0
    near = np.all(np.abs(image - np.array(RGB[colour])) < 6, axis=2)
    return np.nonzero(near)[1]


@pytest.mark.parametrize("opponent_goal", ["yellow", "blue"])
async def test_roles_plot_draws_the_opponent_goal_at_plus_x(
    opponent_goal: str, tmp_path: Path
) -> None:
    config = _config(tmp_path, opponent_goal)
    png = tmp_path / "fields.png"
    scenario = str(REPO / "etc/scenarios/roles/defence.toml")
    result = await csfd(
        "roles", "--scenario", scenario, "--config-dir", str(config), "--plot", str(png)
    )
    assert result.code == 0, result.err
    theirs = _columns(png, GOAL_COLOURS[opponent_goal])
    ours = _columns(png, GOAL_COLOURS["blue" if opponent_goal == "yellow" else "yellow"])
    assert theirs.size > 100
    assert ours.size > 100
    # Three panels, each with our goal at its left end and theirs at its right end.
    assert np.median(theirs) > np.median(ours)


def _snapshot(ball: list[float] | None) -> dict[str, object]:
    robot = {"pose": [-1.0, 0.5, 0.0], "role": "active", "ball": ball}
    return {"team": "csf", "robots": {"alpha": robot}}


@pytest.mark.parametrize("opponent_goal", ["yellow", "blue"])
def test_team_plot_takes_the_goal_colours_from_the_config(
    opponent_goal: str, tmp_path: Path
) -> None:
    goal = configured_opponent_goal(_config(tmp_path, opponent_goal))
    assert goal == opponent_goal
    png = tmp_path / "team.png"
    plot_team(_snapshot([1.0, -0.5]), FIELD, goal, png)
    theirs = _columns(png, GOAL_COLOURS[opponent_goal])
    ours = _columns(png, GOAL_COLOURS["blue" if opponent_goal == "yellow" else "yellow"])
    assert theirs.min() > ours.max()  # one panel: their goal wholly right of ours


def test_team_plot_draws_the_ball_when_seen(tmp_path: Path) -> None:
    seen, unseen = tmp_path / "seen.png", tmp_path / "unseen.png"
    plot_team(_snapshot([1.0, -0.5]), FIELD, "yellow", seen)
    plot_team(_snapshot(None), FIELD, "yellow", unseen)
    assert _columns(seen, "orange").size > 20
    assert _columns(unseen, "orange").size == 0
