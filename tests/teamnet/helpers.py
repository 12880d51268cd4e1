"""Shared pieces of the teamnet tests: loopback configs, synthetic data, bounded waits."""

from __future__ import annotations

import asyncio
import dataclasses
import shutil
import socket
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from csfd.config import load_config
from csfd.model.geometry import Point, Pose2D
from csfd.model.world import BallEstimate, Observation, ObstacleEstimate, PoseEstimate
from teamnet.config import TeamnetConfig
from tests.conftest import ETC

TEAM = "csf"
ROSTER = ("goalie", "alpha", "bravo", "charlie")
# Every wait on another session or process in these tests is bounded by this: long enough
# for a loaded 2-core machine, short enough that a hang fails the test quickly.
WAIT_S = 10.0


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def loopback(port: int) -> str:
    return f"tcp/127.0.0.1:{port}"


def base_config() -> TeamnetConfig:
    """The shipped [teamnet] on plain tcp with user/password (the node's own tests; the
    shipped mtls + acl is tested in test_security.py)."""
    cfg: TeamnetConfig = load_config(ETC, "alpha").teamnet
    return dataclasses.replace(cfg, listen=(), connect=(), tls="off", acl=False)


def plain_etc(tmp_path: Path) -> Path:
    """A copy of etc/ whose team runs plain tcp with user/password (for tools pointed at
    tcp/ endpoints in these tests)."""
    etc = tmp_path / "plain-etc"
    shutil.copytree(ETC, etc)
    with (etc / "team.toml").open("a") as f:
        f.write('\n[teamnet]\ntls = "off"\nacl = false\nlisten = ["tcp/0.0.0.0:7447"]\n')
    for robot_file in (etc / "robots").glob("*.toml"):
        robot_file.write_text(robot_file.read_text().replace('"tls/', '"tcp/'))
    return etc


def net_config(listen: Sequence[str], connect: Sequence[str] = (), **changes: Any) -> TeamnetConfig:
    """The repository's [teamnet] section on loopback, multicast off, explicit endpoints."""
    return dataclasses.replace(
        base_config(),
        listen=tuple(listen),
        connect=tuple(connect),
        multicast_scouting=False,
        **changes,
    )


def observation(robot: str, t: float, x_m: float = 0.0) -> Observation:
    return Observation(
        robot,
        PoseEstimate(Pose2D(x_m, 1.0, 0.5), 0.05, 0.02, t),
        BallEstimate(Point(2.0, -1.0), 0.5, 0.0, 0.1, t),
        (ObstacleEstimate(Point(3.0, 0.0), 0.25, 0.1, t, None),),
        t,
    )


async def wait_until(pred: Callable[[], bool], timeout_s: float = WAIT_S) -> None:
    """Poll `pred` every 10 ms until it holds; TimeoutError after `timeout_s`.

    Polling (not an Event): the predicates also publish, to cover the first messages that
    go out before the other side's subscription has arrived."""
    async with asyncio.timeout(timeout_s):
        while not pred():  # noqa: ASYNC110
            await asyncio.sleep(0.01)


ETC_DIR: Path = ETC
