"""The layered configuration: the shipped etc/ loads, and each kind of mistake is named."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from csfd.config import load_config, load_team
from csfd.errors import ConfigError
from tests.conftest import ETC, copy_etc


def test_shipped_team_has_goalkeeper_and_three_field_players() -> None:
    team = load_team(ETC)
    assert len(team) == 4
    roles = sorted(c.robot.roles for c in team.values())
    assert roles.count(("goalkeeper",)) == 1
    assert roles.count(("active", "strategic", "support")) == 3
    numbers = {c.robot.number for c in team.values()}
    assert len(numbers) == 4


def test_layers_override_in_order(tmp_path: Path) -> None:
    etc = copy_etc(tmp_path)
    with (etc / "team.toml").open("a") as f:
        f.write("\n[loop]\nperiod_s = 0.05\n")
    with (etc / "robots" / "alpha.toml").open("a") as f:
        f.write("\n[loop]\nperiod_s = 0.02\n")
    assert load_config(etc, "alpha").loop.period_s == 0.02
    assert load_config(etc, "bravo").loop.period_s == 0.05
    # A layer only replaces what it names.
    assert load_config(etc, "alpha").loop.watchdog_every_cycles == 1


@pytest.mark.parametrize(
    ("text", "key", "expected"),
    [
        ("[loop]\nperiod_z = 0.1\n", "loop.period_z", "no such key"),
        ('[loop]\nperiod_s = "fast"\n', "loop.period_s", "a number"),
        ("[loop]\nperiod_s = 7.0\n", "loop.period_s", "a value in [0.005, 1.0]"),
        ('[log]\nformat = "xml"\n', "log.format", "one of 'human', 'json'"),
        ("number = 2.5\n", "robot.number", "an integer"),
        ('roles = ["libero"]\n', "robot.roles[0]", "one of"),
        ("[field]\ngoal_width_m = 5.0\n", "field", "goal_width_m must be smaller"),
    ],
)
def test_bad_values_name_file_key_and_expectation(
    tmp_path: Path, text: str, key: str, expected: str
) -> None:
    etc = copy_etc(tmp_path)
    robot_file = etc / "robots" / "alpha.toml"
    lines = robot_file.read_text().splitlines(keepends=True)
    if text.startswith("["):
        lines.append("\n" + text)
    else:  # a key of the [robot] table: replace the line that sets it
        name = text.split(" = ")[0]
        lines = [text if line.startswith(name + " = ") else line for line in lines]
    robot_file.write_text("".join(lines))
    with pytest.raises(ConfigError) as info:
        load_config(etc, "alpha")
    assert info.value.key == key
    assert expected in info.value.expected
    # Keys set by the robot layer are blamed on the robot file.
    if key != "field":
        assert info.value.file == str(robot_file)


def test_missing_key_in_defaults_is_named(tmp_path: Path) -> None:
    etc = copy_etc(tmp_path)
    defaults = etc / "defaults.toml"
    # Drop the [loop] table's period_s line (the first line that sets exactly that key).
    text = re.sub(r"^period_s = .*$", "", defaults.read_text(), count=1, flags=re.M)
    defaults.write_text(text)
    with pytest.raises(ConfigError, match=r"loop\.period_s.*missing"):
        load_config(etc, "alpha")


def test_unknown_robot_and_broken_toml(tmp_path: Path) -> None:
    etc = copy_etc(tmp_path)
    with pytest.raises(ConfigError, match="team.members"):
        load_config(etc, "zeta")
    (etc / "robots" / "alpha.toml").write_text("[robot\n")
    with pytest.raises(ConfigError, match="valid TOML"):
        load_config(etc, "alpha")
    with pytest.raises(ConfigError, match="the file to exist"):
        load_config(tmp_path / "nowhere", "alpha")


def test_robot_name_must_match_its_file(tmp_path: Path) -> None:
    etc = copy_etc(tmp_path)
    f = etc / "robots" / "alpha.toml"
    f.write_text(f.read_text().replace('name = "alpha"', 'name = "bravo"'))
    with pytest.raises(ConfigError, match="robot.name"):
        load_config(etc, "alpha")
