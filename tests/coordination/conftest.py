"""Shared fixtures: the shipped configuration's coordination section and field."""

from __future__ import annotations

import pytest

from csfd.config import Config, load_config
from csfd.coordination.params import CoordinationConfig
from csfd.model.field import FieldGeometry
from tests.conftest import ETC


@pytest.fixture(scope="session")
def shipped() -> Config:
    return load_config(ETC, "alpha")


@pytest.fixture(scope="session")
def cfg(shipped: Config) -> CoordinationConfig:
    return shipped.coordination


@pytest.fixture(scope="session")
def fg(shipped: Config) -> FieldGeometry:
    return shipped.field
