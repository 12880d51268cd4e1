"""Matches of our skill team (csfd.sim.skill_driver.SkillTeam) against the opponent presets,
and the figure of a goal scored: what docs/skills.md quotes.

    .venv/bin/python -m csfd.sim.skills_bench --seconds 600 --seeds 1,2,3,4,5 \\
        --presets swarm,zonal,reactive --modes skills,positioning
    .venv/bin/python -m csfd.sim.skills_bench --figure docs/figures/skills-goal.png
    .venv/bin/python -m csfd.sim.skills_bench --keeper-shots 60 --seeds 1

Prints one JSON object per match and one total per mode and preset. A stand-in for issue
15's `csfd bench match` until the CLI gets it (the CLI is not this module's).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from csfd.behaviour import goalkeeper
from csfd.behaviour.goalkeeper import KeeperState
from csfd.behaviour.skills import SkillContext
from csfd.config import load_config
from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point, Pose2D
from csfd.paths import default_config_dir
from csfd.sim.match import MatchResult, run_match
from csfd.sim.match_config import MatchConfig, Team, load_match_config
from csfd.sim.skill_driver import Driver, SkillTeam, keeper_cycle, load_behaviour_config
from csfd.sim.world import World
from planners.registry import make_planner


def _emit(record: object) -> None:
    sys.stdout.write(json.dumps(record) + "\n")
    sys.stdout.flush()


def skill_team(config_dir: Path, *, positioning_only: bool = False) -> SkillTeam:
    """Our team with the shipped configuration (the field, planner and motion of robot
    alpha's configuration; etc/behaviour.toml)."""
    config = load_config(config_dir, "alpha")
    match = load_match_config(config_dir)
    return SkillTeam(
        config.field,
        load_behaviour_config(config_dir),
        make_planner(config.field, config.planner),
        config.planner.motion,
        match.control_period_s,
        positioning_only=positioning_only,
    )


def match_record(result: MatchResult, team: SkillTeam, mode: str) -> dict[str, object]:
    summary = result.summary()
    skills = {
        k.value: {"starts": v.starts, "mean_s": round(v.mean_s, 2)} for k, v in team.use.items()
    }
    return {"mode": mode, "finished": result.finished, **summary, "skills": skills}


def measure(
    config_dir: Path,
    seconds: float,
    seeds: Sequence[int],
    presets: Sequence[str],
    modes: Sequence[str],
) -> list[dict[str, object]]:
    """Every match's record and the totals per mode and preset, printed as they come."""
    config = load_config(config_dir, "alpha")
    match = load_match_config(config_dir)
    records: list[dict[str, object]] = []
    for mode in modes:
        for preset in presets:
            total = {"for": 0, "against": 0, "wins": 0, "draws": 0, "losses": 0}
            for seed in seeds:
                team = skill_team(config_dir, positioning_only=mode == "positioning")
                result = run_match(match, config.field, team, seconds, seed, opponents=preset)
                us, them = result.referee.score.us, result.referee.score.them
                total["for"] += us
                total["against"] += them
                total["wins" if us > them else "draws" if us == them else "losses"] += 1
                record = match_record(result, team, mode)
                records.append(record)
                _emit(record)
            line = {"mode": mode, "opponents": preset, "seconds": seconds, "total": total}
            records.append(line)
            _emit(line)
    return records


def goal_figure(
    config_dir: Path, out: Path, preset: str, seed: int, seconds: float = 300.0
) -> float:
    """Plot the last 8 s before our team's first goal of a match; its playing time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Rectangle

    config = load_config(config_dir, "alpha")
    match: MatchConfig = load_match_config(config_dir)
    f: FieldGeometry = config.field
    team = skill_team(config_dir)
    result = run_match(match, f, team, seconds, seed, opponents=preset, trace_every=1)
    goals = [g for g in result.stats.goals if g.team is Team.US and not g.own_goal]
    if not goals:
        raise SystemExit(f"no goal of ours in {seconds:.0f} s against {preset}, seed {seed}")
    hl, hw = f.half_length_m, f.half_width_m
    t_goal = next(s.t_s for s in result.trace if s.ball.x_m > hl)
    window = [s for s in result.trace if t_goal - 8.0 <= s.t_s <= t_goal + 0.1]
    fig, ax = plt.subplots(figsize=(9, 5.4))
    ax.add_patch(Rectangle((-hl, -hw), 2 * hl, 2 * hw, fill=False, lw=1.5))
    gw, pa, pw = f.goal_width_m / 2, f.penalty_area_depth_m, f.penalty_area_width_m
    for x in (hl, -hl - f.goal_depth_m):
        ax.add_patch(Rectangle((x, -gw), f.goal_depth_m, 2 * gw, alpha=0.15, color="gold"))
    for x in (hl - pa, -hl):
        ax.add_patch(Rectangle((x, -pw / 2), pa, pw, fill=False, ls=":", lw=0.8))
    ax.add_patch(Circle((0, 0), f.centre_circle_radius_m, fill=False, ls=":", lw=0.8))
    # The trace keeps build_world's order: our team_size robots first, then theirs.
    for i in range(len(window[0].poses)):
        xs = [s.poses[i].x_m for s in window]
        ys = [s.poses[i].y_m for s in window]
        colour = "tab:blue" if i < match.team_size else "tab:red"
        ax.plot(xs, ys, color=colour, lw=1.2, alpha=0.8)
        ax.plot(xs[0], ys[0], "o", color=colour, ms=3)
        ax.add_patch(Circle((xs[-1], ys[-1]), f.robot_radius_m, color=colour, alpha=0.35))
    ax.plot([s.ball.x_m for s in window], [s.ball.y_m for s in window], color="black", lw=2.0)
    ax.plot(window[0].ball.x_m, window[0].ball.y_m, "ko", ms=4)
    ax.set_aspect("equal")
    ax.set_xlim(-hl - 0.7, hl + 0.7)
    ax.set_ylim(-hw - 0.3, hw + 0.3)
    ax.set_title(
        f"csfd skills vs {preset} (seed {seed}): the last 8 s before our goal at "
        f"{goals[0].played_s:.0f} s played\nblue: us (us-1 keeps goal), red: {preset}, "
        "black: the ball; dots 8 s before, discs at the goal"
    )
    ax.set_xlabel("x (m), we attack towards +x")
    ax.set_ylabel("y (m)")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return goals[0].played_s


@dataclass(frozen=True, slots=True)
class KeeperShots:
    shots: int
    saved: int  # by our goalkeeper
    still_saved: int  # by a keeper standing at the goal centre, the same shots
    left_area: int  # shots during which our keeper was ever outside its penalty area


def keeper_shots(config_dir: Path, shots: int, seed: int = 1) -> KeeperShots:
    """Shots at our goal at the kicker's speed from 2-4 m out, within +-1 rad of the goal's
    axis, aimed within +-0.85 m of its centre: how many our goalkeeper stops (it starts at
    the goal centre and has 1.5 s while the shooter holds the ball) and how many a keeper
    standing at the goal centre stops."""
    config = load_config(config_dir, "alpha")
    match = load_match_config(config_dir)
    f = config.field
    behaviour = load_behaviour_config(config_dir)
    ctx = SkillContext(f, behaviour.skills)
    planner = make_planner(f, config.planner)
    line = goalkeeper.line_x_m(ctx, behaviour.keeper)
    rng = np.random.default_rng(seed)
    period, substep = match.control_period_s, match.physics.substep_s

    def crossed(world: World, seconds: float) -> bool:
        for _ in range(round(seconds / substep)):
            world.step(substep)
            ball = world.ball
            if ball.x_m < -f.half_length_m and abs(ball.y_m) < f.goal_width_m / 2.0:
                return True
        return False

    def setup(start: Point, aim_y: float) -> World:
        world = World(f, match.physics)
        world.add_robot("us-1", Pose2D(line, 0.0, math.pi / 2), team=Team.US.value)
        pose = Pose2D(start.x_m, start.y_m, start.bearing_to(Point(-f.half_length_m, aim_y)))
        world.add_robot("them-2", pose, team=Team.THEM.value)
        reach = f.robot_radius_m + f.ball_radius_m + 0.002
        world.ball = Point(
            pose.x_m + reach * math.cos(pose.theta_rad),
            pose.y_m + reach * math.sin(pose.theta_rad),
        )
        return world

    saved = still_saved = left = 0
    for _ in range(shots):
        d, a = rng.uniform(2.0, 4.0), rng.uniform(-1.0, 1.0)
        start = Point(-f.half_length_m + d * math.cos(a), d * math.sin(a))
        aim_y = rng.uniform(-0.85, 0.85)
        still = setup(start, aim_y)
        still.kick("them-2")
        still_saved += not crossed(still, 4.0)
        world = setup(start, aim_y)
        drive = Driver(planner, f, config.planner.motion)
        state = KeeperState()
        conceded = outside = False
        for cycle in range(round(5.5 / period)):
            if cycle == round(1.5 / period):
                world.kick("them-2")
            state = keeper_cycle(world, "us-1", drive, ctx, behaviour.keeper, state)
            conceded = conceded or crossed(world, period)
            outside = outside or not goalkeeper.in_penalty_area(world.robot("us-1").pose.point, ctx)
        saved += not conceded
        left += outside
    return KeeperShots(shots, saved, still_saved, left)


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m csfd.sim.skills_bench")
    parser.add_argument("--config-dir", type=Path, default=default_config_dir())
    parser.add_argument("--seconds", type=float, default=600.0)
    parser.add_argument("--seeds", default="1,2,3,4,5")
    parser.add_argument("--presets", default="swarm,zonal,reactive")
    parser.add_argument("--modes", default="skills,positioning")
    parser.add_argument("--figure", type=Path, help="plot a goal of ours instead")
    parser.add_argument("--figure-preset", default="swarm")
    parser.add_argument("--figure-seed", type=int, default=1)
    parser.add_argument("--keeper-shots", type=int, help="measure the goalkeeper instead")
    args = parser.parse_args(argv)
    if args.keeper_shots is not None:
        seed = int(args.seeds.split(",")[0])
        _emit(dataclasses.asdict(keeper_shots(args.config_dir, args.keeper_shots, seed)))
        return
    if args.figure is not None:
        played = goal_figure(args.config_dir, args.figure, args.figure_preset, args.figure_seed)
        _emit({"figure": str(args.figure), "goal_played_s": round(played, 1)})
        return
    seeds = [int(s) for s in args.seeds.split(",")]
    measure(args.config_dir, args.seconds, seeds, args.presets.split(","), args.modes.split(","))


if __name__ == "__main__":
    main()
