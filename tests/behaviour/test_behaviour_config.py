"""etc/behaviour.toml loads into BehaviourConfig; a wrong key or value is one clear error."""

from __future__ import annotations

import pytest

from csfd.behaviour.params import BehaviourConfig, Ramp
from csfd.config import build_section, read_toml
from csfd.errors import ConfigError
from tests.behaviour.world_models import BEHAVIOUR_TOML, CONFIG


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
