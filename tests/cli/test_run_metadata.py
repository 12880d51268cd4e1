"""The run metadata (csfd.runinfo) in the `--json` outputs of the commands: `run` in a
single object, a first line `{"run": {...}}` before a JSON-lines stream (docs/cli.md)."""

from __future__ import annotations

import argparse
import json
import os
import re
from typing import Any

import pytest

from csfd.runinfo import with_run_line
from tests.cli.helpers import REPO, csfd

SCENARIOS = REPO / "etc" / "scenarios" / "planner"
EXAMPLES = REPO / "etc" / "calibration" / "examples"
COMMIT = re.compile(r"[0-9a-f]{12}(\+dirty)?|unknown")


def check_run(
    run: dict[str, Any], config_digest: str | None = None, seed: int | None = None
) -> None:
    """`run` is the metadata of a run on this machine (`seed`: the command's, or none)."""
    assert COMMIT.fullmatch(run["commit"]), run
    assert run["seed"] == seed
    assert run["config_digest"] == config_digest
    assert len(run["load_avg"]) == 3
    assert all(x >= 0.0 for x in run["load_avg"])
    assert run["cpus"] == os.cpu_count()
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ", run["started_utc"])


@pytest.mark.parametrize(
    ("args", "seed"),
    [
        (("plan", "--scenario", str(SCENARIOS / "fig6b.json"), "--json"), None),
        (("vision", "--pose", "-1,0,0", "--ball", "-0.4,0.1", "--seed", "7", "--json"), 7),
        (
            (
                "calibrate",
                "tsai",
                "--points",
                str(EXAMPLES / "tsai-points.txt"),
                "--dry-run",
                "--json",
            ),
            None,
        ),  # fmt: skip
    ],
    ids=["plan", "vision", "calibrate-tsai"],
)
async def test_a_single_object_carries_run(args: tuple[str, ...], seed: int | None) -> None:
    r = await csfd(*args)
    assert r.code == 0, r.err
    (line,) = r.out.splitlines()
    doc = json.loads(line)
    check_run(doc["run"], seed=seed)
    assert len(doc) > 1  # the command's own result is there beside it


async def test_config_show_carries_the_digest_it_shows() -> None:
    r = await csfd("config", "show", "--robot", "alpha", "--json")
    assert r.code == 0, r.err
    doc = json.loads(r.out)
    assert re.fullmatch(r"[0-9a-f]+", doc["digest"])
    check_run(doc["run"], config_digest=doc["digest"])


async def test_a_json_lines_stream_starts_with_run() -> None:
    scenarios = (SCENARIOS / "all.jsonl").read_text()
    r = await csfd("plan", "--scenario", str(SCENARIOS / "all.jsonl"), "--json")
    assert r.code == 0, r.err
    first, *plans = map(json.loads, r.out.splitlines())
    assert set(first) == {"run"}
    check_run(first["run"])
    assert len(plans) == len([x for x in scenarios.splitlines() if x.strip()])
    assert all("run" not in p for p in plans)


async def test_without_json_there_is_no_run_metadata() -> None:
    r = await csfd("plan", "--scenario", str(SCENARIOS / "fig6b.json"))
    assert r.code == 0, r.err
    assert '"run"' not in r.out
    assert "commit" not in r.out


def test_a_stream_gets_its_run_line_before_anything_else(
    capsys: pytest.CaptureFixture[str],
) -> None:
    def handler(args: argparse.Namespace) -> int:
        print(json.dumps({"seq": 1}))
        return 4

    assert with_run_line(handler)(argparse.Namespace(json=True, seed=5)) == 4
    first, record = map(json.loads, capsys.readouterr().out.splitlines())
    assert first["run"]["seed"] == 5
    assert set(first) == {"run"}
    assert record == {"seq": 1}
    assert with_run_line(handler)(argparse.Namespace(json=False)) == 4
    assert capsys.readouterr().out == '{"seq": 1}\n'
