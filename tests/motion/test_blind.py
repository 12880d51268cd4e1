"""The blind guard: the forward speed allowed falls with the laser scan's age."""

from __future__ import annotations

import math

import pytest

from csfd.modeling.obstacles import SCAN_MAX_AGE_S
from csfd.motion.blind import FULL_SPEED_SCAN_AGE_S, limit, speed_factor


def test_full_speed_on_a_fresh_scan_none_on_a_stale_one_linear_between() -> None:
    assert speed_factor(0.0) == 1.0
    assert speed_factor(FULL_SPEED_SCAN_AGE_S) == 1.0
    middle = 0.5 * (FULL_SPEED_SCAN_AGE_S + SCAN_MAX_AGE_S)
    assert speed_factor(middle) == pytest.approx(0.5)
    assert speed_factor(SCAN_MAX_AGE_S) == 0.0
    assert speed_factor(SCAN_MAX_AGE_S + 5.0) == 0.0


def test_no_scan_at_all_allows_no_speed() -> None:
    assert speed_factor(math.inf) == 0.0
    assert speed_factor(math.nan) == 0.0


def test_driving_keeps_its_curvature_turning_on_the_spot_stays_allowed() -> None:
    assert limit(1.0, 0.4, 0.25) == (0.25, 0.1)
    assert limit(1.0, 0.4, 0.0) == (0.0, 0.0)
    assert limit(0.0, 2.0, 0.0) == (0.0, 2.0)
