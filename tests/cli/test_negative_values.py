"""Negative numbers as option values, written without `=` (half the field has x < 0)."""

from __future__ import annotations

import json
from typing import Any

import pytest

from csfd.cli import build_parser
from csfd.model.geometry import Point
from tests.cli.helpers import assert_one_error_line, csfd, simulated_pioneer


@pytest.mark.parametrize(
    ("argv", "dest", "value"),
    [
        (["run", "--robot", "alpha", "--goto", "-2,0"], "goto", Point(-2.0, 0.0)),
        (
            ["run", "--robot", "alpha", "--sim-obstacle", "-0.8,0", "--sim-obstacle", "-1,-.5"],
            "sim_obstacle",
            [Point(-0.8, 0.0), Point(-1.0, -0.5)],
        ),
        (["device", "pioneer", "--drive", "-0.2,0"], "drive", (-0.2, 0.0)),
        (["vision", "--pose", "-1,0,0"], "pose", (-1.0, 0.0, 0.0)),
        (["vision", "--ball", "-1e-1,-2"], "ball", (-0.1, -2.0)),
        (["bench", "loop", "--load-ms", "0", "--seconds", "2"], "seconds", 2.0),
    ],
)
def test_a_negative_value_after_its_option_is_the_value(
    argv: list[str], dest: str, value: Any
) -> None:
    args = build_parser().parse_args(argv)
    assert getattr(args, dest) == value


async def test_goto_outside_the_field_is_judged_as_a_number() -> None:
    r = await csfd("run", "--robot", "alpha", "--goto", "-20,0")
    assert_one_error_line(r, "--goto -20.0,0.0 is outside")


async def test_goto_and_sim_obstacle_take_negative_positions() -> None:
    r = await csfd("run", "--robot", "alpha", "--goto", "-2,0", "--sim-obstacle", "-0.8,0")
    # Both parsed; what is left to say is that obstacles are for the simulation.
    assert_one_error_line(r, "--sim-obstacle needs --sim")


async def test_vision_pose_without_equals_is_the_same_as_with() -> None:
    spaced = await csfd("vision", "--pose", "-1,0,0", "--ball", "-0.4,0.1", "--json")
    joined = await csfd("vision", "--pose=-1,0,0", "--ball=-0.4,0.1", "--json")
    assert spaced.code == 0, spaced.err
    first, second = json.loads(spaced.out), json.loads(joined.out)
    # The figures compared are the command's result: its timing and the run metadata (the
    # machine load, the start time) differ between two runs.
    for doc in (first, second):
        doc.pop("processing_ms", None)
        assert doc.pop("run")["seed"] == 1  # --seed's default
    assert first == second
    assert first["ball"] is not None  # the ball ahead of the robot at x = -1 is seen


async def test_drive_backwards_with_a_negative_speed() -> None:
    async with simulated_pioneer() as port:
        dev = await csfd(
            "device", "pioneer", "--port", port, "--drive", "-0.2,0", "--for", "1.5", "--json",
        )  # fmt: skip
    assert dev.code == 0, dev.err
    odometry = [r for r in map(json.loads, dev.out.splitlines()) if "x_m" in r]
    assert odometry, dev.out
    # Commanded backwards: the robot moves to -x in its odometry frame.
    assert odometry[-1]["x_m"] < odometry[0]["x_m"] - 0.02
