"""Composition: which components and control steps a robot's daemon runs.

The only module that knows every part; `csfd run` calls `build_daemon`.
"""

from __future__ import annotations

import logging

from csfd.app import Daemon
from csfd.clock import Clock
from csfd.config import Config
from csfd.model.geometry import Pose2D

_LOGGER = logging.getLogger(__name__)


def build_daemon(
    config: Config, clock: Clock, *, sim: bool, duration_s: float | None = None
) -> Daemon:
    daemon = Daemon(config, clock, sim=sim, duration_s=duration_s)
    if sim:
        assert daemon.world is not None
        start = config.robot.sim_start
        daemon.world.add_robot(config.robot.name, Pose2D(start.x_m, start.y_m, start.theta_rad))
    daemon.board.add_part(
        "composition",
        lambda: {
            "mode": "sim" if sim else "hardware",
            "devices": [c.name for c in daemon.components],
        },
    )
    return daemon
