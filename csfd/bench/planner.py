"""Path planning: the paper's experiment (random start, target and players on 8.1 x 5 m).

Plans N random cases (deterministic by --seed) with the potential-field planner and, in the
same loop and on the same grid, with the baseline (scipy.sparse.csgraph Dijkstra, 8-connected)
and the extended visibility graph. Prints mean, p50, p99 and max planning time, cases over
15 ms, failures, collisions, local-minimum escapes, path length against the grid's shortest
path, the time ratios, and the figure-6b comparison of driving times (motion model).
The paper (Pentium MMX 233 MHz): mean < 1.5 ms, 35 of 5000 cases over 15 ms, max ~ 29 ms.
"""

from __future__ import annotations

import argparse
import json
import math
import random
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from csfd.cliargs import add_config_dir, non_negative_int, positive_int
from csfd.config import build_section, load_layers
from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point, Pose2D
from csfd.progress import track
from csfd.scenarios.planner import parse_scenario, run_scenario
from planners.baseline import grid_dijkstra
from planners.errors import PlannerError
from planners.geometry import discs_array, points_array, polyline_clearance
from planners.params import PlannerConfig
from planners.potential_field.planner import PotentialFieldPlanner, search_of
from planners.snapshot import Obstacle, PlanningSnapshot
from planners.visibility import VisibilityGraphPlanner

PAPER_MEAN_MS = 1.5  # "less than 1.5 msec" on a Pentium MMX 233 MHz
PAPER_OVER_15_MS = 35  # of 5000
PAPER_MAX_MS = 29.0
PAPER_FIG6B_S = {"potential_field": 13.0, "visibility": 24.0}
SLOW_MS = 15.0
T = TypeVar("T")


@dataclass(frozen=True, slots=True)
class Figures:
    planner: str
    cases: int
    mean_ms: float
    p50_ms: float
    p99_ms: float
    max_ms: float
    over_15_ms: int
    failures: int
    not_reached: int
    collisions: int
    cases_with_escapes: int
    local_minima_per_plan: float
    length_vs_grid_shortest: float | None


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--cases", type=positive_int, default=5000, help="random cases (the paper: 5000)"
    )
    p.add_argument("--players", type=non_negative_int, default=8, help="other players per case")
    p.add_argument("--seed", type=int, default=1, help="random seed of the cases")
    p.add_argument(
        "--repeat", type=positive_int, default=3, help="runs per case; the fastest one counts"
    )
    p.add_argument(
        "--flip-trials", type=non_negative_int, default=50, help="hysteresis experiment runs"
    )
    p.add_argument("--no-visibility", action="store_true", help="skip the visibility graph")
    add_config_dir(p)


def _cases(
    field: FieldGeometry, n: int, players: int, seed: int
) -> list[tuple[PlanningSnapshot, Point]]:
    rnd = random.Random(seed)
    r = field.robot_radius_m
    hx, hy = field.half_length_m - r, field.half_width_m - r
    out = []
    for _ in range(n):
        obs = tuple(Obstacle(rnd.uniform(-hx, hx), rnd.uniform(-hy, hy), r) for _ in range(players))

        def free(obs: tuple[Obstacle, ...] = obs) -> tuple[float, float]:
            while True:
                x, y = rnd.uniform(-hx, hx), rnd.uniform(-hy, hy)
                if all(math.hypot(x - o.x_m, y - o.y_m) > o.radius_m + r for o in obs):
                    return x, y

        sx, sy = free()
        tx, ty = free()
        snap = PlanningSnapshot(field, Pose2D(sx, sy, rnd.uniform(-math.pi, math.pi)), obs)
        out.append((snap, Point(tx, ty)))
    return out


@dataclass(slots=True)
class _Tally:
    """One planner's counts over the cases, gathered while they run."""

    times_s: list[float] = field(default_factory=list)
    failures: int = 0
    not_reached: int = 0
    collisions: int = 0
    escapes: int = 0
    minima: int = 0

    def figures(self, name: str, ratio: float | None) -> Figures:
        t = np.array(self.times_s) * 1e3 if self.times_s else np.zeros(1)
        return Figures(
            name,
            len(self.times_s),
            float(t.mean()),
            float(np.percentile(t, 50)),
            float(np.percentile(t, 99)),
            float(t.max()),
            int((t > SLOW_MS).sum()),
            self.failures,
            self.not_reached,
            self.collisions,
            self.escapes,
            self.minima / max(len(self.times_s), 1),
            ratio,
        )


@dataclass(slots=True)
class _Run:
    """Everything the random cases give: the three planners' tallies and the comparison of
    the potential field with the grid's shortest path."""

    pf: _Tally = field(default_factory=_Tally)
    grid: _Tally = field(default_factory=_Tally)
    visibility: _Tally = field(default_factory=_Tally)
    pf_errors: dict[str, int] = field(default_factory=dict)
    answered: int = 0  # the target reached, or no path where the grid has none either
    missed: int = 0  # unreached although the 8-connected grid has a path
    length_ratios: list[float] = field(default_factory=list)


def _timer(repeat: int) -> Callable[[Callable[[], T]], tuple[T | PlannerError, float]]:
    def timed(fn: Callable[[], T]) -> tuple[T | PlannerError, float]:
        """The result and the smallest wall time of `repeat` runs (the runs are identical;
        the minimum filters out the other processes on the shared machine)."""
        best = math.inf
        out: T | PlannerError
        for _ in range(repeat):
            t0 = time.perf_counter()
            try:
                out = fn()
            except PlannerError as e:
                out = e
            best = min(best, time.perf_counter() - t0)
        return out, best

    return timed


def _measure(
    cases: list[tuple[PlanningSnapshot, Point]],
    pf: PotentialFieldPlanner,
    vg: VisibilityGraphPlanner | None,
    field_: FieldGeometry,
    repeat: int,
) -> _Run:
    """Every case planned by the potential field, the grid baseline to the same target on
    the same grid, and the visibility graph (unless None)."""
    timed = _timer(repeat)
    run = _Run()
    # Warm up (not timed): load the compiled search, scipy's code paths, the caches.
    for snap, target in cases[:20]:
        for fn in (pf.plan, lambda s, t: grid_dijkstra(pf, s, t)):
            try:
                fn(snap, target)
            except PlannerError:
                pass
    for snap, target in track(cases, "planning the random cases"):
        _case(run, timed, pf, vg, field_, snap, target)
    return run


def _case(
    run: _Run,
    timed: Callable[[Callable[[], Any]], tuple[Any, float]],
    pf: PotentialFieldPlanner,
    vg: VisibilityGraphPlanner | None,
    field_: FieldGeometry,
    snap: PlanningSnapshot,
    target: Point,
) -> None:
    """One case by the three planners, into `run`."""
    res, dt = timed(lambda: pf.plan(snap, target))
    run.pf.times_s.append(dt)
    p = None
    if isinstance(res, PlannerError):
        run.pf.failures += 1
        run.pf_errors[type(res).__name__] = run.pf_errors.get(type(res).__name__, 0) + 1
    else:
        p = res
    # The baseline plans to the same (possibly adjusted) target on the same grid.
    goal = search_of(p).free_target if p is not None else pf.free_target(snap, target)
    gres, dt = timed(lambda: grid_dijkstra(pf, snap, goal))
    run.grid.times_s.append(dt)
    grid = None if isinstance(gres, PlannerError) else gres
    run.grid.failures += grid is None
    run.answered += (p is not None and p.reached_target) or grid is None
    discs = discs_array(snap.obstacles, field_.robot_radius_m)
    if p is not None:
        run.pf.not_reached += not p.reached_target
        run.missed += (not p.reached_target) and grid is not None
        seg = polyline_clearance(points_array(p.waypoints), discs, field_)
        run.pf.collisions += bool(seg.size and seg.min() < -1e-9 and not p.start_in_collision)
        minima = search_of(p).local_minima
        run.pf.escapes += minima > 0
        run.pf.minima += minima
        comparable = grid is not None and p.reached_target and not p.target_adjusted
        if comparable and grid is not None and grid.length_m > 1e-9:
            run.length_ratios.append(p.length_m / grid.length_m)
    if vg is not None:
        vres, dt = timed(lambda: vg.plan(snap, target))
        run.visibility.times_s.append(dt)
        if isinstance(vres, PlannerError):
            run.visibility.failures += 1
        else:
            seg = polyline_clearance(points_array(vres.waypoints), discs, field_)
            run.visibility.collisions += bool(seg.size and seg.min() < -1e-6)


def run(args: argparse.Namespace) -> int:
    merged, _ = load_layers(args.config_dir, None)
    config: PlannerConfig = build_section(PlannerConfig, merged["planner"], "planner")
    field9: FieldGeometry = build_section(FieldGeometry, merged["field"], "field")
    field_ = replace(field9, length_m=8.1, width_m=5.0)
    cases = _cases(field_, args.cases, args.players, args.seed)
    pf = PotentialFieldPlanner(field_, config.potential)
    pf.warm_up()
    vg = None if args.no_visibility else VisibilityGraphPlanner(field_, config.visibility)
    repeat = max(1, args.repeat)
    m = _measure(cases, pf, vg, field_, repeat)
    ratio = float(np.mean(m.length_ratios)) if m.length_ratios else None
    rows = [
        m.pf.figures("potential field (CS Freiburg 2001)", ratio),
        m.grid.figures("grid Dijkstra, scipy csgraph (baseline)", 1.0),
    ]
    if vg is not None:
        rows.append(m.visibility.figures("extended visibility graph", None))
    base = rows[1]
    speedup = {
        "mean": base.mean_ms / rows[0].mean_ms,
        "p50": base.p50_ms / rows[0].p50_ms,
    }
    fig6b = _fig6b(args.config_dir, merged)
    flips = _flip_trials(field_, config, args.flip_trials, args.seed)
    reached = 1.0 - (m.pf.failures + m.pf.not_reached) / max(len(cases), 1)
    solved = m.answered / max(len(cases), 1)
    if args.json:
        doc: dict[str, Any] = {
            "cases": len(cases),
            "players": args.players,
            "seed": args.seed,
            "repeat": repeat,
            "field_m": [field_.length_m, field_.width_m],
            "planners": [asdict(r) for r in rows],
            "baseline_over_potential_field": speedup,
            "solved_share": solved,
            "reached_share": reached,
            "unreached_but_grid_reachable": m.missed,
            "potential_field_errors": m.pf_errors,
            "paper": {
                "mean_ms": PAPER_MEAN_MS,
                "over_15_ms": PAPER_OVER_15_MS,
                "max_ms": PAPER_MAX_MS,
            },
            "fig6b": fig6b,
            "hysteresis_flips": {"trials": args.flip_trials, "replans": 20, **flips},
        }
        print(json.dumps(doc))
        return 0
    print(
        f"{len(cases)} random cases, {args.players} players, {field_.length_m} x "
        f"{field_.width_m} m, {config.potential.cell_m * 100:g} cm cells, seed {args.seed}, "
        f"fastest of {repeat} runs per case"
    )
    _print_rows(rows)
    _print_figures(m, speedup, solved, reached, args.flip_trials, flips, fig6b)
    return 0


def _print_figures(
    m: _Run,
    speedup: dict[str, float],
    solved: float,
    reached: float,
    flip_trials: int,
    flips: dict[str, int],
    fig6b: dict[str, dict[str, dict[str, float]]],
) -> None:
    print(
        f"baseline / potential field: {speedup['mean']:.1f}x (mean), {speedup['p50']:.1f}x (p50); "
        f"solved {solved * 100:.2f} % (target reached, or no path where the grid has none "
        f"either); reached {reached * 100:.2f} %; unreached although the grid has a path: "
        f"{m.missed}; errors: {m.pf_errors or 'none'}"
    )
    print(
        f"paper (Pentium MMX 233 MHz): mean < {PAPER_MEAN_MS} ms, {PAPER_OVER_15_MS} of 5000 "
        f"over 15 ms, max ~ {PAPER_MAX_MS:g} ms"
    )
    print(
        f"hysteresis: left/right flips in {flip_trials} x 20 replans approaching a noisy "
        f"obstacle: {flips['with shift']} with the shift, {flips['without']} without"
    )
    for name, f in fig6b.items():
        print(
            f"{name}: "
            + ", ".join(
                f"{k} {v['length_m']:.2f} m, drives {v['drive_time_s']:.1f} s "
                f"(paper {PAPER_FIG6B_S[k]:g} s)"
                for k, v in f.items()
            )
        )


def _print_rows(rows: list[Figures]) -> None:
    print(
        f"{'planner':<40}{'mean':>8}{'p50':>8}{'p99':>8}{'max':>8}{'>15ms':>7}{'fail':>6}"
        f"{'unreach':>8}{'coll':>6}{'escapes':>8}{'min/plan':>9}{'len/grid':>9}"
    )
    for r in rows:
        lr = f"{r.length_vs_grid_shortest:.3f}" if r.length_vs_grid_shortest else "-"
        print(
            f"{r.planner:<40}{r.mean_ms:>6.3f}ms{r.p50_ms:>6.3f}ms{r.p99_ms:>6.3f}ms"
            f"{r.max_ms:>6.2f}ms{r.over_15_ms:>7}{r.failures:>6}{r.not_reached:>8}"
            f"{r.collisions:>6}{r.cases_with_escapes:>8}{r.local_minima_per_plan:>9.2f}{lr:>9}"
        )


def _flip_trials(
    field: FieldGeometry, config: PlannerConfig, trials: int, seed: int
) -> dict[str, int]:
    """The hysteresis experiment: the robot advances 0.1 m per cycle towards an obstacle on
    the straight line whose position is noisy (sigma 2 cm along, 3 cm across); count the
    replans that pass it on the other side than the cycle before, with and without shift."""
    out = {}
    for label, shift in (("with shift", config.potential.hysteresis_shift_m), ("without", 0.0)):
        params = replace(config.potential, hysteresis_shift_m=shift, k_heading=0.0)
        planner = PotentialFieldPlanner(field, params)
        rnd = random.Random(seed)
        flips = 0
        for _ in track(range(trials), f"hysteresis trials {label}"):
            robot = Pose2D(-3.0, 0.0, 0.0)
            previous: tuple[Point, ...] = ()
            last_side = 0
            for _cycle in range(20):
                o = Obstacle(rnd.gauss(0.0, 0.02), rnd.gauss(0.0, 0.03), field.robot_radius_m)
                snap = PlanningSnapshot(field, robot, (o,), previous_path=previous)
                try:
                    p = planner.plan(snap, Point(3.0, 0.0))
                except PlannerError:
                    break
                pts = points_array(p.waypoints)
                order = np.argsort(pts[:, 0])
                side = 1 if np.interp(0.0, pts[order, 0], pts[order, 1]) > 0.0 else -1
                flips += last_side != 0 and side != last_side
                last_side = side
                previous = p.waypoints
                a, b = p.waypoints[0], p.waypoints[1]
                step = min(0.1, a.distance_to(b)) / max(a.distance_to(b), 1e-9)
                robot = Pose2D(a.x_m + (b.x_m - a.x_m) * step, a.y_m + (b.y_m - a.y_m) * step, 0.0)
        out[label] = flips
    return out


def _fig6b(config_dir: Path, merged: dict[str, Any]) -> dict[str, dict[str, dict[str, float]]]:
    """The figure-6b comparison on the shipped scenarios: driving times of both paths."""
    defaults = {"field": merged.get("field", {}), "planner": merged.get("planner", {})}
    out: dict[str, dict[str, dict[str, float]]] = {}
    for path in sorted((config_dir / "scenarios" / "planner").glob("fig6b*.json")):
        sc = parse_scenario(json.loads(path.read_text()), defaults, str(path))
        sc = replace(sc, algorithm="both")
        res = {}
        for o in run_scenario(sc):
            if o.drive is not None:
                res[o.algorithm] = {
                    "length_m": o.drive.length_m,
                    "drive_time_s": o.drive.time_s,
                    "plan_time_ms": o.time_ms,
                }
        out[path.stem] = res
    return out
