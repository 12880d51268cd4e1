"""Run metadata: in every game log (tests/gamelog/test_recording.py) and in the `--json`
figures of the benchmarks."""

from __future__ import annotations

import argparse
import json

import pytest

from csfd.runinfo import run_info, with_run_info
from tests.conftest import run_csfd

RUN_KEYS = {"commit", "seed", "config_digest", "load_avg", "started_utc", "host", "python"}


def test_a_bench_json_carries_the_run_metadata() -> None:
    done = run_csfd("bench", "p2os", "--json")
    assert done.returncode == 0, done.stderr
    figures = json.loads(done.stdout.splitlines()[-1])
    assert "decode_us" in figures  # the bench's own figures are all still there
    assert set(figures["run"]) >= RUN_KEYS
    assert figures["run"]["commit"] == run_info().commit


def test_the_last_json_line_gains_run_and_the_rest_is_kept(
    capsys: pytest.CaptureFixture[str],
) -> None:
    def handler(args: argparse.Namespace) -> int:
        print("a line before")
        print(json.dumps({"median_us": 1.5}))
        return 3

    assert with_run_info(handler)(argparse.Namespace(json=True, seed=11)) == 3
    head, last = capsys.readouterr().out.splitlines()
    assert head == "a line before"
    value = json.loads(last)
    assert value["median_us"] == 1.5
    assert value["run"]["seed"] == 11


def test_an_indented_json_object_gains_run(capsys: pytest.CaptureFixture[str]) -> None:
    def handler(args: argparse.Namespace) -> int:
        print(json.dumps({"runs": {"csfd": {}}}, indent=2))
        return 0

    with_run_info(handler)(argparse.Namespace(json=True))
    value = json.loads(capsys.readouterr().out)
    assert value["runs"] == {"csfd": {}}
    assert set(value["run"]) >= RUN_KEYS


def test_without_json_the_output_is_untouched(capsys: pytest.CaptureFixture[str]) -> None:
    def handler(args: argparse.Namespace) -> int:
        print('{"median_us": 1.5}')
        return 0

    with_run_info(handler)(argparse.Namespace(json=False))
    assert capsys.readouterr().out == '{"median_us": 1.5}\n'
