"""The [coordination] config section: shipped defaults load, mistakes are named."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from csfd.config import load_config
from csfd.coordination.params import CoordinationConfig
from csfd.errors import ConfigError
from csfd.model.roles import FIELD_ROLES
from tests.conftest import ETC


def test_shipped_defaults(cfg: CoordinationConfig) -> None:
    assert sorted(cfg.role_priority) == sorted(FIELD_ROLES)
    assert 0.0 < cfg.hysteresis_factor <= 1.0
    assert cfg.claim_rule
    assert cfg.report_timeout_s <= 1.0  # a lost teammate's role is taken within a second


@pytest.mark.parametrize(
    ("old", "new", "key"),
    [
        (
            'role_priority = ["active", "strategic", "support"]',
            'role_priority = ["active", "active", "support"]',
            "role_priority must list",
        ),
        (
            'role_priority = ["active", "strategic", "support"]',
            'role_priority = ["keeper"]',
            "role_priority[0]",
        ),
        ("offence_ball_x_m = 1.5", "offence_ball_x_m = -2.0", "offence_ball_x_m must be larger"),
        ("report_timeout_s = 0.5", "report_timeout_s = 0.0", "coordination.report_timeout_s"),
        ("hysteresis_factor = 0.85", "hysteresis_fact = 0.85", "coordination.hysteresis_fact"),
    ],
)
def test_mistakes_are_named(tmp_path: Path, old: str, new: str, key: str) -> None:
    etc = tmp_path / "etc"
    shutil.copytree(ETC, etc)
    text = (etc / "defaults.toml").read_text()
    assert old in text
    (etc / "defaults.toml").write_text(text.replace(old, new, 1))
    with pytest.raises(ConfigError) as e:
        load_config(etc, "alpha")
    assert key in str(e.value)
    assert "defaults.toml" in str(e.value)
