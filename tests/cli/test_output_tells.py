"""Output that tells: every `--plot` says where the file went, `--kick` is confirmed."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.cli.helpers import REPO, csfd, simulated_pioneer


@pytest.mark.parametrize(
    "command",
    [
        ("vision", "--ball", "1.5,0.2"),
        ("plan", "--scenario", str(REPO / "etc/scenarios/planner/fig6b.json")),
        ("roles", "--scenario", str(REPO / "etc/scenarios/roles/defence.toml")),
    ],
    ids=lambda c: c[0],
)
async def test_plot_says_where_the_file_went(command: tuple[str, ...], tmp_path: Path) -> None:
    figure = tmp_path / "figure.png"
    result = await csfd(*command, "--json", "--plot", str(figure))
    assert result.code == 0, result.err
    assert f"wrote {figure}" in result.err.splitlines(), result.err
    assert figure.stat().st_size > 0
    json.loads(result.out)  # stdout stays machine-readable


async def test_kick_is_confirmed_in_the_device_lines() -> None:
    async with simulated_pioneer() as port:
        human = await csfd("device", "pioneer", "--port", port, "--kick", "--count", "8")
        machine = await csfd(
            "device", "pioneer", "--port", port, "--kick", "--count", "8", "--json"
        )
    assert human.code == 0, human.err
    assert any(line.startswith("kick sent: DIGOUT bit 0 on for") for line in human.out.splitlines())
    assert machine.code == 0, machine.err
    records = [json.loads(line) for line in machine.out.splitlines()]
    assert {"kick": "sent", "kicker_bit": 0, "pulse_s": 0.05} in records
