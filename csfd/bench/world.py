"""Match world: the time of one World.step (one control period) with 8 robots and the ball.

A moving 4 v 4 (both teams the "swarm" preset, pushing and colliding) against an empty world
(walls and a resting ball) measured in the same run; medians over --steps steps
(csfd.sim.match.bench_world_step). The match's physics come from etc/match.toml, the field
from [field].
"""

from __future__ import annotations

import argparse
import json

from csfd.cliargs import add_config_dir, positive_int


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--steps", type=positive_int, default=300, help="timed steps (default 300)")
    p.add_argument("--seed", type=int, default=1, help="the opponents' random seed")
    add_config_dir(p)


def run(args: argparse.Namespace) -> int:
    # The match world (numpy, pymunk) only once the work starts: --help stays light.
    from csfd.config import build_section, load_layers
    from csfd.model.field import FieldGeometry
    from csfd.sim.match import bench_world_step
    from csfd.sim.match_config import load_match_config

    merged, origin = load_layers(args.config_dir, None)
    where = origin.get("field.length_m", str(args.config_dir / "defaults.toml"))
    field: FieldGeometry = build_section(FieldGeometry, merged.get("field", {}), where)
    bench = bench_world_step(
        load_match_config(args.config_dir), field, steps=args.steps, seed=args.seed
    )
    figures = bench.summary()
    if args.json:
        print(json.dumps(figures))
        return 0
    print(
        f"World.step of {figures['robots']} robots ({figures['substeps_per_step']} physics "
        f"substeps): median {figures['step_median_us']} us; empty world "
        f"{figures['empty_world_median_us']} us; ratio {figures['ratio']}"
    )
    return 0
