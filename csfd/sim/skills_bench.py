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
from typing import TYPE_CHECKING, Any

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

if TYPE_CHECKING:
    from csfd.plotting.goal import Frame

# The daemons' goal figure samples the world this often.
FIGURE_FRAME_S = 0.1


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


GOAL_WINDOW_S = 8.0  # the figure shows this long before a goal


def _frames_before_goal(frames: Sequence[Frame], fg: FieldGeometry) -> list[Frame]:
    """The frames of the GOAL_WINDOW_S before the ball first crossed the opponent goal line."""
    t_goal = next(f.t_s for f in frames if f.ball.x_m > fg.half_length_m)
    return [f for f in frames if t_goal - GOAL_WINDOW_S <= f.t_s <= t_goal + 0.1]


def goal_figure(
    config_dir: Path, out: Path, preset: str, seed: int, seconds: float = 300.0
) -> float:
    """Plot the last 8 s before our SkillTeam's first goal of a match; its playing time."""
    from csfd.plotting.goal import Frame, plot_goal

    config = load_config(config_dir, "alpha")
    match: MatchConfig = load_match_config(config_dir)
    f: FieldGeometry = config.field
    team = skill_team(config_dir)
    result = run_match(match, f, team, seconds, seed, opponents=preset, trace_every=1)
    goals = [g for g in result.stats.goals if g.team is Team.US and not g.own_goal]
    if not goals:
        raise SystemExit(f"no goal of ours in {seconds:.0f} s against {preset}, seed {seed}")
    # The trace keeps build_world's order: our team_size robots first, then theirs.
    frames = [
        Frame(
            s.t_s,
            tuple(
                (
                    f"{'us' if i < match.team_size else 'them'}-{i}",
                    "us" if i < match.team_size else "them",
                    p,
                )
                for i, p in enumerate(s.poses)
            ),  # fmt: skip
            s.ball,
        )
        for s in result.trace
    ]
    title = (
        f"csfd skills vs {preset} (seed {seed}): the last 8 s before our goal at "
        f"{goals[0].played_s:.0f} s played\nblue: us, red: {preset}, black: the ball; "
        "dots 8 s before, discs at the goal"
    )
    plot_goal(_frames_before_goal(frames, f), f, title, out, config.vision.opponent_goal)
    return goals[0].played_s


def daemons_goal_figure(
    config_dir: Path, out: Path, preset: str, seed: int, seconds: float
) -> dict[str, object]:
    """A fast match of the four daemons (csfd match --fast: drivers, cameras, localization,
    the skills) against `preset`; the last 8 s before our first goal plotted from the
    world's ground truth. Its summary's score and our first goal's playing time."""

    from csfd.plotting.goal import Frame, plot_goal
    from csfd.sim.fast import FastMatch, FastOptions, fast_loop, match_logging
    from csfd.sim.host import MatchPlay

    config = load_config(config_dir, "alpha")
    f = config.field
    frames: list[Frame] = []

    def record(play: MatchPlay) -> None:
        snap = play.world.snapshot()
        if frames and snap.time_s - frames[-1].t_s < FIGURE_FRAME_S:
            return
        robots = tuple((b.name, b.team, b.pose) for b in snap.robots)
        frames.append(Frame(snap.time_s, robots, snap.ball))

    async def play() -> dict[str, Any]:
        match = FastMatch(FastOptions(config_dir, preset, seconds, seed))
        match.on_step = record
        with match_logging(match.clock):
            return await match.run()

    loop = fast_loop()
    try:
        summary = loop.run_until_complete(play())
    finally:
        loop.close()
    goals = [g for g in summary["goals"] if g["team"] == "us"]
    if not goals:
        raise SystemExit(f"no goal of ours in {seconds:.0f} s against {preset}, seed {seed}")
    title = (
        f"csfd match --fast vs {preset} (seed {seed}), the daemons with their skills: the "
        f"last 8 s before our goal at {goals[0]['t_s']:.0f} s played\nblue: us, red: "
        f"{preset}, black: the ball; dots 8 s before, discs at the goal"
    )
    plot_goal(_frames_before_goal(frames, f), f, title, out, config.vision.opponent_goal)
    return {"score": summary["score"], "goal_played_s": goals[0]["t_s"]}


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
    parser.add_argument(
        "--match-figure", type=Path, help="plot a goal of the daemons' fast match instead"
    )
    args = parser.parse_args(argv)
    if args.keeper_shots is not None:
        seed = int(args.seeds.split(",")[0])
        _emit(dataclasses.asdict(keeper_shots(args.config_dir, args.keeper_shots, seed)))
        return
    if args.match_figure is not None:
        seed, seconds = args.figure_seed, args.seconds
        _emit(
            daemons_goal_figure(
                args.config_dir, args.match_figure, args.figure_preset, seed, seconds
            )
        )
        return
    if args.figure is not None:
        played = goal_figure(args.config_dir, args.figure, args.figure_preset, args.figure_seed)
        _emit({"figure": str(args.figure), "goal_played_s": round(played, 1)})
        return
    seeds = [int(s) for s in args.seeds.split(",")]
    measure(args.config_dir, args.seconds, seeds, args.presets.split(","), args.modes.split(","))


if __name__ == "__main__":
    main()
