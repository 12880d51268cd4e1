"""etc/behaviour.toml loads into BehaviourConfig; a wrong key or value is one clear error."""

from __future__ import annotations

from pathlib import Path

import pytest

from csfd.behaviour.params import BehaviourConfig, Ramp
from csfd.config import build_section, load_config, read_toml
from csfd.errors import ConfigError
from tests.behaviour.world_models import BEHAVIOUR_TOML, CONFIG
from tests.conftest import copy_etc


def test_the_shipped_file_loads_with_dorers_defaults() -> None:
    n = CONFIG.network
    assert (n.gamma, n.delta, n.beta, n.theta, n.theta_reduction) == (0.8, 0.7, 0.5, 0.8, 0.1)
    assert CONFIG.skills.with_ball_speed_m_s < 0.8  # what the flippers hold in the world


def test_a_ramp_is_one_at_true_at_and_zero_at_false_at_either_way_round() -> None:
    up, down = Ramp(1.0, 3.0), Ramp(3.0, 1.0)
    assert [up(x) for x in (0.0, 1.0, 2.0, 3.0, 4.0)] == [1.0, 1.0, 0.5, 0.0, 0.0]
    assert [down(x) for x in (0.0, 1.0, 2.0, 3.0, 4.0)] == [0.0, 0.0, 0.5, 1.0, 1.0]
    with pytest.raises(ValueError, match="differ"):
        Ramp(1.0, 1.0)


@pytest.mark.parametrize(
    ("section", "key", "value", "message"),
    [
        ("network", "gamma", 1.5, r"network\.gamma.*\[0\.0, 1\.0\]"),
        ("skills", "behind_mm", 1.0, r"skills\.behind_mm.*no such key"),
        ("perception", "near_ball_m", {"true_at": 1.0, "false_at": 1.0}, "differ"),
    ],
)
def test_a_bad_value_names_the_key(section: str, key: str, value: object, message: str) -> None:
    data = read_toml(BEHAVIOUR_TOML)["behaviour"]
    data[section][key] = value
    with pytest.raises(ConfigError, match=message):
        build_section(BehaviourConfig, data, str(BEHAVIOUR_TOML))


def test_the_daemon_s_config_carries_the_file_and_a_robot_may_override_the_mode(
    tmp_path: Path,
) -> None:
    etc = copy_etc(tmp_path)
    assert load_config(etc, "alpha").behaviour.mode == "skills"
    robot = etc / "robots" / "alpha.toml"
    robot.write_text(robot.read_text() + '\n[behaviour]\nmode = "positioning"\n')
    assert load_config(etc, "alpha").behaviour.mode == "positioning"
    assert load_config(etc, "bravo").behaviour == CONFIG


@pytest.mark.parametrize(
    ("line", "replacement", "message"),
    [
        ('mode = "skills"', 'mode = "kick"', r"behaviour\.mode: one of 'skills', 'positioning'"),
        ("gamma = 0.8 ", "gamma = nan ", r"behaviour\.network\.gamma: a finite number"),
        ("behind_m = 0.75 ", "behind_m = inf ", r"behaviour\.skills\.behind_m: a finite"),
    ],
)
def test_a_bad_behaviour_file_is_one_error_naming_it(
    tmp_path: Path, line: str, replacement: str, message: str
) -> None:
    etc = copy_etc(tmp_path)
    path = etc / "behaviour.toml"
    text = path.read_text()
    assert line in text
    path.write_text(text.replace(line, replacement, 1))
    with pytest.raises(ConfigError, match=message) as info:
        load_config(etc, "alpha")
    assert info.value.file == str(path)
