"""`csfd roles`: team coordination on a scenario.

    csfd roles --scenario etc/scenarios/roles/defence.toml [--json] [--plot FILE.png]

It prints every robot's role, wanted role, target and utilities after the team has exchanged
reports for the scenario's cycles, and draws the view robot's three potential fields like the
paper's figures 7-9. The paper's table 1 over whole matches is `csfd bench roles` (our
daemons' fast matches), and `csfd report DIR --plot OUT` draws a match's role timelines.
"""

from __future__ import annotations

import argparse
import json
import tomllib
from pathlib import Path
from typing import TYPE_CHECKING, Any

from csfd.cliargs import add_config_dir, add_plot
from csfd.errors import UsageError
from csfd.runinfo import with_run_info

if TYPE_CHECKING:
    from csfd.coordination.scenario import Scenario, ScenarioResult


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--scenario", type=Path, required=True, help="a situation (TOML, etc/scenarios/roles/)"
    )
    add_config_dir(p)
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    add_plot(p, "draw the view robot's three potential fields")
    p.set_defaults(handler=with_run_info(handle))  # --json carries the run metadata


def load_scenario(path: Path) -> Scenario:
    from csfd.config import build_section
    from csfd.coordination.scenario import Scenario

    try:
        with path.open("rb") as f:
            data = tomllib.load(f)
    except FileNotFoundError:
        raise UsageError(f"{path}: no such scenario file") from None
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise UsageError(f"{path}: cannot read the scenario ({e})") from None
    scn: Scenario = build_section(Scenario, data, str(path))
    return scn


def scenario_json(res: ScenarioResult) -> dict[str, Any]:
    robots = {}
    for name, d in sorted(res.decisions.items()):
        robots[name] = {
            "role": d.role.value,
            "wanted": d.wanted.value,
            "target": {"x_m": d.target.x_m, "y_m": d.target.y_m, "theta_rad": d.target.theta_rad},
            "at_target": d.at_target,
            "utilities": {r.value: u for r, u in d.utilities.items()},
            "positions": {r.value: {"x_m": p.x_m, "y_m": p.y_m} for r, p in d.positions.items()},
        }
    return {"robots": robots}


def handle(args: argparse.Namespace) -> int:
    # The coordination (numpy, numba) only once the work starts: --help stays light.
    from csfd.coordination.scenario import run_scenario
    from csfd.scenarios.match import team_coordination

    config, fg, _names, _keeper = team_coordination(args.config_dir)
    scn = load_scenario(args.scenario)
    res = run_scenario(scn, config, fg)
    if args.plot is not None:
        from csfd.plotting.roles import configured_opponent_goal, plot_fields

        plot_fields(res, scn, fg, configured_opponent_goal(args.config_dir), args.plot)
    if args.json:
        print(json.dumps(scenario_json(res), indent=2))
        return 0
    print(scn.description)
    for name, d in sorted(res.decisions.items()):
        utils = "  ".join(f"{r.value} {u:6.2f}" for r, u in d.utilities.items())
        print(
            f"{name:8s} {d.role.value:10s} (wants {d.wanted.value:10s}) -> "
            f"({d.target.x_m:5.2f}, {d.target.y_m:5.2f})  {utils}"
        )
    return 0
