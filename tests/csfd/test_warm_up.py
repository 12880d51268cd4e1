"""The daemon loads its compiled kernels before its loop starts (csfd.warmup).

After the warm-up, real cycles of a `csfd run --sim` daemon playing its role on the virtual
clock (the laser's codec both ways, the simulator's ray cast, localization, obstacle discs,
the ball's tracking, coordination's fields, the planner, the camera's renderer and
segmentation: every top-level kernel, counted once by hand) compile no new
specialisation of any kernel: a new one would be a cycle seconds past its deadline on a cold
cache. It runs as a process of its own: in this one another test may already have compiled
the very specialisation a warm-up misses.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
from numba import njit

from csfd.config import Config, load_config
from csfd.model.geometry import Point, Pose2D
from csfd.modeling.obstacles import ObstacleDetectionParams
from csfd.sim import _raycast, _render
from csfd.warmup import KERNEL_MODULES, KernelWarmUp, daemon_modules, kernels
from planners.potential_field.planner import PotentialFieldPlanner
from planners.snapshot import Obstacle, PlanningSnapshot
from tests.conftest import log_events, run_csfd


def test_the_daemon_compiles_no_kernel_in_its_loop(etc_copy: Path) -> None:
    done = run_csfd(
        "run", "--sim", "--robot", "alpha", "--config-dir", str(etc_copy), "--clock", "virtual",
        "--duration", "12", "--sim-obstacle", "0.5,0.3", "--log-format", "json",
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    events = log_events(done.stderr)
    messages = [e["msg"] for e in events]
    warm = [e for e in events if e["msg"].startswith("compiled kernels in")]
    assert len(warm) == 1, messages
    verdicts = [e for e in events if "compiled_in_loop" in e]
    assert len(verdicts) == 1, messages
    assert verdicts[0]["compiled_in_loop"] == [], verdicts[0]["msg"]
    # The cycles ran the stages: coordination gave it a role (its fields), and with a role
    # every cycle plans (a count of the kernels' calls in such a run, once by hand: every
    # one called; whether it also arrives in 12 s varies from run to run).
    assert "role none -> active" in messages, messages


def test_the_planners_first_plan_builds_no_tables_after_its_warm_up(etc_copy: Path) -> None:
    # Each contact distance's tables take 10-50 ms to build: the ball's, built in the first
    # plan that went around it, took a daemon's cycle 3 to 129 ms (one tick skipped).
    config = load_config(etc_copy, "alpha")
    field = config.field
    planner = PotentialFieldPlanner(field, config.planner.potential)  # not the shared one
    planner.warm_up()
    built = planner.model.tables_built
    mate = Obstacle(1.0, 1.0, field.robot_radius_m, "bravo")
    seen = Obstacle(0.0, -1.0, ObstacleDetectionParams().radius_m)  # a laser's obstacle disc
    snapshot = PlanningSnapshot(
        field, Pose2D(-2.0, 0.0, 0.0), (mate, seen), ball=Point(0.5, 0.2), avoid_ball=True
    )
    planner.plan(snapshot, Point(2.0, 0.5))
    assert planner.model.tables_built == built


def _module_with_a_kernel(name: str = "kernel_example") -> ModuleType:
    module = ModuleType(f"tests.csfd.{name}")

    def double(x: Any) -> Any:
        return 2 * x

    double.__module__ = module.__name__
    kernel = njit(double)  # no cache: nothing lands in the repository's __pycache__
    module.double = kernel  # type: ignore[attr-defined]
    module.warm_up = lambda: kernel(np.zeros(2))  # type: ignore[attr-defined]
    return module


def test_a_kernel_compiled_after_the_warm_up_is_named() -> None:
    module = _module_with_a_kernel()
    watch = KernelWarmUp((module,))
    figures = watch.run()
    assert (figures.kernels, figures.specialisations) == (1, 1)
    module.double(np.ones(3))  # the warmed type: nothing new
    assert watch.compiled_since_warm_up() == ()
    module.double(np.ones(3, dtype=np.float32))  # a type the warm-up missed
    assert watch.compiled_since_warm_up() == ("tests.csfd.kernel_example.double",)
    status = watch.status()
    assert status["compiled_after_warm_up"] == 1
    assert status["compiled_names"] == ["tests.csfd.kernel_example.double"]


def test_every_kernel_module_is_warmed() -> None:
    # A module with kernels beside the listed ones would compile them in the loop unseen.
    listed = {m.__name__ for m in KERNEL_MODULES}
    assert all(callable(getattr(m, "warm_up", None)) for m in KERNEL_MODULES)
    found = {name.rsplit(".", 1)[0] for name in kernels()}
    assert found == listed
    root = Path(__file__).resolve().parents[2]
    with_cache = {
        ".".join(p.relative_to(root).with_suffix("").parts)
        for package in ("csfd", "drivers", "planners")
        for p in (root / package).rglob("*.py")
        if "cache=True" in p.read_text()
    }
    assert with_cache - {"csfd.warmup"} == listed


def test_a_watched_kernel_whose_module_was_not_warmed_is_named() -> None:
    warmed, unwarmed = _module_with_a_kernel("warmed"), _module_with_a_kernel("unwarmed")
    watch = KernelWarmUp((warmed,), watched=(warmed, unwarmed))
    assert watch.run().kernels == 1
    unwarmed.double(np.ones(2))
    assert watch.compiled_since_warm_up() == ("tests.csfd.unwarmed.double",)


def _cameras_from(config: Config, source: str) -> Config:
    vision = config.vision
    cameras = {n: dataclasses.replace(c, source=source) for n, c in vision.cameras.items()}
    return dataclasses.replace(config, vision=dataclasses.replace(vision, cameras=cameras))


def test_a_daemon_warms_no_simulator_kernels_it_does_not_run(etc_copy: Path) -> None:
    config = load_config(etc_copy, "alpha")
    on_a_robot = daemon_modules(_cameras_from(config, "opencv:/dev/video0"), sim=False)
    assert set(KERNEL_MODULES) - set(on_a_robot) == {_raycast, _render}
    in_a_match = daemon_modules(_cameras_from(config, "truth:/tmp/truth.sock"), sim=False)
    assert set(KERNEL_MODULES) - set(in_a_match) == {_raycast}  # the world host casts rays
    assert daemon_modules(config, sim=True) == KERNEL_MODULES  # --sim renders, whatever source
