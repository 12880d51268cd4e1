"""`csfd calibrate`: the shipped example inputs work, and the command says where it writes."""

from __future__ import annotations

import asyncio
import json
import shutil
import sys
from pathlib import Path

from tests import processes
from tests.cli.helpers import REPO, STEP_S, csfd

EXAMPLES = REPO / "etc" / "calibration" / "examples"


async def test_tsai_example_dry_run() -> None:
    result = await csfd(
        "calibrate", "tsai", "--points", str(EXAMPLES / "tsai-points.txt"), "--dry-run", "--json"
    )
    assert result.code == 0, result.err
    assert result.err.splitlines() == ["dry run: nothing is written"]
    doc = json.loads(result.out)
    assert doc["points"] == 66
    assert doc["written"] is None
    assert doc["distorted_error_mean_px"] < 0.5  # the points carry 0.2 px of noise


async def test_delaunay_example_dry_run() -> None:
    samples = str(EXAMPLES / "delaunay-samples.csv")
    result = await csfd("calibrate", "delaunay", "--samples", samples, "--dry-run", "--json")
    assert result.code == 0, result.err
    doc = json.loads(result.out)
    assert doc["samples"] >= 20, doc
    assert doc["triangles"] > doc["samples"], doc


async def test_colours_example_learns_the_ball() -> None:
    frame, mask = str(EXAMPLES / "colours-frame.png"), str(EXAMPLES / "colours-mask.png")
    result = await csfd("calibrate", "colours", "--colour", "orange", "--example", frame, mask,
                        "--json")  # fmt: skip
    assert result.code == 0, result.err
    box = json.loads(result.out)
    # Orange in YUV: more red (V) than blue (U).
    assert box["colour"] == "orange"
    assert box["v_min"] > box["u_max"], box


async def test_default_destination_is_said_before_writing(tmp_path: Path) -> None:
    config = tmp_path / "etc"
    shutil.copytree(REPO / "etc", config, ignore=shutil.ignore_patterns("examples"))
    samples = str(EXAMPLES / "delaunay-samples.csv")
    result = await csfd("calibrate", "delaunay", "--samples", samples, "--config-dir", str(config))
    assert result.code == 0, result.err
    written = config / "calibration" / "alpha-front.toml"
    assert result.err.splitlines()[0].startswith(f"writing {written} (the configuration's"), (
        result.err
    )
    assert written.read_text(encoding="utf-8").count("\n") > 20


async def test_shipped_examples_are_what_the_generator_makes(tmp_path: Path) -> None:
    async with processes.spawned(
        sys.executable, "-m", "csfd.tools.calibration_examples", str(tmp_path),
        cwd=REPO, stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE,
    ) as proc:  # fmt: skip
        async with asyncio.timeout(STEP_S):
            out, err = await proc.communicate()
    assert proc.returncode == 0, (out, err)
    stale = "etc/calibration/examples/ is stale: python -m csfd.tools.calibration_examples"
    assert _contents(tmp_path) == _contents(EXAMPLES), stale


def _contents(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in folder.iterdir()}
