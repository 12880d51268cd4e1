"""`csfd roles` and `csfd bench roles` on the command line."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from csfd.cli import main
from csfd.model.roles import FIELD_ROLES
from tests.conftest import ETC, REPO

SCENARIOS = ETC / "scenarios" / "roles"
# A CLI run imports matplotlib and numpy and runs a few cycles: generous for a shared box.
CLI_TIMEOUT_S = 60.0


def test_scenario_as_json_in_a_real_process(tmp_path: Path) -> None:
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "csfd",
            "roles",
            "--scenario",
            str(SCENARIOS / "defence.toml"),
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=CLI_TIMEOUT_S,
        cwd=REPO,
        check=False,
    )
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


def test_simulate_prints_the_paper_table(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    png = tmp_path / "timeline.png"
    args = ["roles", "--simulate", "20", "--drop", "bravo:5:10", "--json", "--plot", str(png)]
    assert main(args) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["simulated_s"] == pytest.approx(20.0)
    assert set(data["roles"]) == {"goalkeeper", "active", "strategic", "support"}
    assert data["roles"]["active"]["paper"]["kept_s"] == 5.4
    assert data["takeovers"][0]["robot"] == "bravo"
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert main(["roles", "--simulate", "10"]) == 0
    assert "not unique" in capsys.readouterr().out


def test_bad_simulation_options(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["roles", "--simulate", "10", "--drop", "zulu:1:2"]) == 2
    assert "no robot 'zulu'" in capsys.readouterr().err
    assert main(["roles", "--simulate", "10", "--drop", "bravo:5"]) == 2
    assert "ROBOT:START:END" in capsys.readouterr().err
    assert main(["roles", "--simulate", "10", "--loss", "1.5"]) == 2
    assert "--loss" in capsys.readouterr().err
    assert main(["roles", "--simulate", "0"]) == 2


def test_bench_roles_compares_with_the_art_baseline(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "roles", "--seconds", "15", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert set(data["runs"]) == {"csfd", "art-baseline"}
    assert data["runs"]["csfd"]["decide_median_ms"] > 0.0
    # Without the claim rule and hysteresis roles change far more often.
    ours = data["runs"]["csfd"]["roles"]["active"]["runs"]
    art = data["runs"]["art-baseline"]["roles"]["active"]["runs"]
    assert art > ours
