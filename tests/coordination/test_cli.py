"""`csfd roles` and `csfd bench roles`'s options on the command line (the bench's matches:
tests/gamelog/test_report.py)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from csfd.cli import main
from csfd.model.roles import FIELD_ROLES
from tests.conftest import ETC, run_csfd

SCENARIOS = ETC / "scenarios" / "roles"


def test_scenario_as_json_in_a_real_process(tmp_path: Path) -> None:
    out = run_csfd("roles", "--scenario", str(SCENARIOS / "defence.toml"), "--json")
    assert out.returncode == 0, out.stderr
    robots = json.loads(out.stdout)["robots"]
    assert robots["goalie"]["role"] == "goalkeeper"
    field_roles = sorted(robots[n]["role"] for n in ("alpha", "bravo", "charlie"))
    assert field_roles == sorted(r.value for r in FIELD_ROLES)
    for name in ("alpha", "bravo", "charlie"):
        assert set(robots[name]["utilities"]) == {r.value for r in FIELD_ROLES}
        assert robots[name]["wanted"] == robots[name]["role"]


@pytest.mark.parametrize("name", ["defence.toml", "offence.toml"])
def test_scenarios_plot_the_three_fields(
    tmp_path: Path, name: str, capsys: pytest.CaptureFixture[str]
) -> None:
    png = tmp_path / "fields.png"
    assert main(["roles", "--scenario", str(SCENARIOS / name), "--plot", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    text = capsys.readouterr().out
    for role in FIELD_ROLES:
        assert role.value in text


def test_offence_assigns_roles_from_scratch(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["roles", "--scenario", str(SCENARIOS / "offence.toml"), "--json"]) == 0
    robots = json.loads(capsys.readouterr().out)["robots"]
    # alpha is nearest the ball in the opponent half: it plays it.
    assert robots["alpha"]["role"] == "active"
    # The strategic player stays in our half, the supporter goes forward.
    strategic = next(r for r in robots.values() if r["role"] == "strategic")
    support = next(r for r in robots.values() if r["role"] == "support")
    assert strategic["target"]["x_m"] < 0.0
    assert support["target"]["x_m"] > 1.0


def test_bad_scenarios_are_one_line_errors(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.toml"
    text = (SCENARIOS / "defence.toml").read_text()
    bad.write_text(text.replace('view = "alpha"', 'view = "zulu"'))
    assert main(["roles", "--scenario", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert "view must name one of the robots" in err
    assert len(err.splitlines()) == 1
    bad.write_text(text.replace('role = "support"', 'role = "striker"'))
    assert main(["roles", "--scenario", str(bad)]) == 2
    assert "striker" in capsys.readouterr().err
    bad.write_text("ball = {")
    assert main(["roles", "--scenario", str(bad)]) == 2
    assert "cannot read" in capsys.readouterr().err
    assert main(["roles", "--scenario", str(tmp_path / "missing.toml")]) == 2
    assert "no such scenario" in capsys.readouterr().err


def test_bad_bench_roles_options_are_one_line_errors(capsys: pytest.CaptureFixture[str]) -> None:
    for args, said in (
        (["--drop", "zulu:1:2"], "no robot 'zulu'"),
        (["--drop", "bravo:5"], "ROBOT:START:END"),
        (["--drop", "bravo:5:4"], "0 <= START < END"),
        (["--seconds", "10", "--drop", "bravo:12:14"], "START is after the match"),
        (["--drop", "bravo:1:2", "--drop", "bravo:1.5:3"], "taken off twice"),
        (["--loss", "1.5"], "--loss"),
        (["--latency-s", "0.01", "--jitter-s", "0.02"], "--jitter-s"),
    ):
        assert main(["bench", "roles", *args]) == 2, args
        err = capsys.readouterr().err.strip()
        assert said in err, (args, err)
        assert len(err.splitlines()) == 1, err


def test_the_bench_link_defaults_are_the_fast_match_s() -> None:
    # Written out in csfd.scenarios.match so that `--help` needs no match code: kept equal.
    from csfd.scenarios.match import DEFAULT_JITTER_S, DEFAULT_LATENCY_S, DEFAULT_LOSS
    from csfd.sim.fast import DEFAULT_LINK

    link = DEFAULT_LINK
    assert (link.latency_s, link.jitter_s, link.loss) == (
        DEFAULT_LATENCY_S, DEFAULT_JITTER_S, DEFAULT_LOSS,
    )  # fmt: skip
