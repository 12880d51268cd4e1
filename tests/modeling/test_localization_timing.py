"""The LMS200's sweep: when each beam was measured, and the scan put back together."""

from __future__ import annotations

import numpy as np
import pytest

from csfd.model.geometry import Pose2D
from csfd.modeling.localization.lines import Sweep, extract_lines
from csfd.modeling.localization.timing import LMS200_REVOLUTION_S, ScanTiming
from csfd.sim.localization_route import BEAM_ANGLES_RAD, LASER_MOUNT, Motion, swept_scan
from csfd.sim.world import World
from tests.modeling.test_localization_lines import FIELD, off_model_m


def test_a_half_degree_scan_interlaces_two_revolutions() -> None:
    offsets = ScanTiming().beam_offsets_s(BEAM_ANGLES_RAD)
    rev = LMS200_REVOLUTION_S
    # -90 deg (whole degrees) on the first revolution, half a turn before its end ...
    assert offsets[0] == pytest.approx(-1.5 * rev)
    assert offsets[-1] == pytest.approx(-rev)  # +90 deg ends the first revolution
    # ... and the half degrees on the second, which ends at the stamp.
    assert offsets[1] == pytest.approx(-0.5 * rev * (179.5 / 180.0))
    assert offsets[-2] == pytest.approx(-0.5 * rev * (0.5 / 180.0))
    assert offsets.max() <= 0.0


def test_a_one_degree_scan_is_one_revolution_and_no_timing_is_the_stamp() -> None:
    offsets = ScanTiming().beam_offsets_s(BEAM_ANGLES_RAD[::2])
    assert offsets[0] == pytest.approx(-0.5 * LMS200_REVOLUTION_S)
    assert offsets[-1] == pytest.approx(0.0)
    assert np.all(np.diff(offsets) > 0)
    assert not ScanTiming(0.0).beam_offsets_s(BEAM_ANGLES_RAD).any()


class Spinning(Motion):
    """Turning on the spot at `rate` rad/s while driving at `v` m/s."""

    def __init__(self, start: Pose2D, v: float, rate: float) -> None:
        self.start, self.v, self.rate = start, v, rate

    def pose(self, t_s: float) -> Pose2D:
        moved = self.start.compose(Pose2D(self.v * t_s, 0.0, 0.0))
        return Pose2D(moved.x_m, moved.y_m, self.start.theta_rad + self.rate * t_s)


def test_a_scan_swept_while_turning_fast_is_put_back_together() -> None:
    """At 3 rad/s the two interlaced revolutions of a 0.5 deg scan lie 2.3 deg apart: walls
    come out doubled or bent. Put where the robot was at the scan's mean beam time, they lie
    on the model."""
    world = World(FIELD)
    motion = Spinning(Pose2D(-1.0, 0.3, 0.2), 1.0, 3.0)
    world.add_robot("me", motion.pose(0.0))
    stamp = 0.5
    r = swept_scan(world, motion, stamp, ScanTiming(), 0.005, np.random.default_rng(0))
    offsets = ScanTiming().beam_offsets_s(BEAM_ANGLES_RAD)
    t_ref = stamp + float(offsets.mean())
    at_ref = motion.pose(t_ref)
    raw = extract_lines(r, BEAM_ANGLES_RAD, LASER_MOUNT)
    sweep = Sweep(offsets - offsets.mean(), (1.0, 0.0, 3.0))
    fixed = extract_lines(r, BEAM_ANGLES_RAD, LASER_MOUNT, sweep=sweep)
    assert max(off_model_m(s, at_ref) for s in fixed) < 0.03
    # Taken as one instant, the revolutions zigzag: most of the walls are lost to the split.
    assert sum(s.length_m for s in fixed) > 1.5 * sum(s.length_m for s in raw)
    assert np.mean([s.residual_m for s in fixed]) < np.mean([s.residual_m for s in raw])
