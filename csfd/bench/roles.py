"""Role assignment over a simulated match: the paper's table 1 and formation figures.

Runs csfd.coordination.simulation (noisy, disagreeing world models; message latency and
loss; scripted ball and opponents) twice on the same seed: once with the configured
coordination and once with the baseline of the paper's comparison, ART-style assignment
(the wanted role is taken at once, no hysteresis, no minimum role time). Prints both tables
next to the paper's, the ratio of the not-unique shares, and the median compute time of
one decide() call.

`--daemons` measures the same on our own daemons instead, in fast matches of the one world
read back from their game logs (csfd.bench.roles_daemons); the drop-a-robot runs (`--drop`)
stay on the simulation.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import sys
import time
from pathlib import Path
from typing import Any

from csfd.cliargs import add_config_dir, positive_float, positive_int
from csfd.coordination.assignment import CoordinationState, decide
from csfd.coordination.params import CoordinationConfig
from csfd.coordination.simulation import SimResult, simulate
from csfd.coordination.stats import team_stats
from csfd.model.field import FieldGeometry
from csfd.model.roles import FIELD_ROLES
from csfd.progress import steps
from csfd.scenarios.match import (
    add_sim_arguments,
    format_stats,
    sim_params,
    stats_json,
    team_coordination,
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seconds", type=positive_float, default=600.0, help="simulated match time")
    add_sim_arguments(p)
    add_config_dir(p)
    daemons = p.add_argument_group("--daemons: table 1 of our daemons in fast matches")
    daemons.add_argument(
        "--daemons", action="store_true",
        help="measure on our daemons in fast matches (csfd.bench.roles_daemons)",
    )  # fmt: skip
    daemons.add_argument("--matches", type=positive_int, default=1, help="fast matches per run")
    daemons.add_argument("--opponents", default="zonal", help="the other team of the matches")
    daemons.add_argument("--keep", type=Path, metavar="DIR", help="keep the matches' logs here")


def art_baseline(config: CoordinationConfig) -> CoordinationConfig:
    """ART-style assignment: no claim rule, no hysteresis, no minimum role time, no swap delay."""
    return dataclasses.replace(
        config,
        claim_rule=False,
        hysteresis_factor=1.0,
        hysteresis_bonus_s=0.0,
        min_role_time_s=0.0,
        swap_delay_s=0.0,
    )


def decide_time_ms(result: SimResult, config: CoordinationConfig, fg: FieldGeometry) -> float:
    """Median wall time of one decide() on situations of the match (a few hundred calls)."""
    from csfd.coordination.scenario import Scenario, ScenarioPoint, ScenarioRobot, world_of

    times = []
    step = max(1, len(result.ticks) // 300)
    for tick in result.ticks[::step]:
        robots = tuple(
            ScenarioRobot(s.robot, s.position.x_m, s.position.y_m, 0.0, s.role.value)
            for s in tick.robots
        )
        field_players = [r for r in robots if r.role != "goalkeeper"]
        if not field_players:
            continue
        scn = Scenario("", ScenarioPoint(0.0, 0.0), robots, (), field_players[0].name, 1)
        me = field_players[0].name
        world = world_of(scn, me, {}, tick.t_s)
        state = CoordinationState.initial(me, False, tick.t_s)
        t0 = time.perf_counter()
        decide(world, {}, state, config, fg, tick.t_s)
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1e3 if times else float("nan")


def run(args: argparse.Namespace) -> int:
    if args.daemons:
        if args.drop:
            print("csfd: error: --drop is for the simulation (a fast match cannot take a "
                  "robot off yet)", file=sys.stderr)  # fmt: skip
            return 2
        from csfd.bench.roles_daemons import run as run_daemons

        return run_daemons(args)
    config, fg, names, keeper = team_coordination(args.config_dir)
    params = sim_params(args, args.seconds, names, keeper)
    runs: dict[str, Any] = {}
    texts = []
    shares = {}
    for label, cfg in (("csfd", config), ("art-baseline", art_baseline(config))):
        cycles = round(params.duration_s / params.period_s)
        with steps(f"{label}: simulating {params.duration_s:g} s", cycles) as advance:
            result = simulate(params, cfg, fg, advance)
        stats = team_stats(result.ticks, result.period_s, len(FIELD_ROLES))
        runs[label] = stats_json(stats, result, params)
        texts.append(f"== {label}\n{format_stats(stats, result, params)}")
        shares[label] = sum(stats.role(r).not_unique_share for r in FIELD_ROLES)
        if label == "csfd":
            runs[label]["decide_median_ms"] = decide_time_ms(result, cfg, fg)
    ratio = shares["csfd"] / shares["art-baseline"] if shares["art-baseline"] else float("nan")
    if args.json:
        print(json.dumps({"runs": runs, "not_unique_ratio_vs_baseline": ratio}, indent=2))
        return 0
    print("\n\n".join(texts))
    print(
        f"\nnot-unique time, csfd / art-baseline: {ratio:.2f}; "
        f"median decide(): {runs['csfd']['decide_median_ms']:.2f} ms"
    )
    return 0
