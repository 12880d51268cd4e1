"""The compiled kernels, loaded before the control loop's first deadline, and watched after.

numba compiles a kernel at its first call for every new combination of argument types
(dtype, dimensions, layout, read-only or writable), or loads that specialisation from its
on-disk cache (`cache=True`: `__pycache__/*.nbc` beside the module): milliseconds with a warm
cache, seconds with a cold one (a robot's first start, a fresh clone, CI). Inside the loop a
cold kernel is a cycle seconds past its deadline: in a real-time match every daemon's cycle 5
computed 7.5-8.8 s and skipped 76-87 ticks (docs/match.md, real time).

So every module with kernels has a `warm_up()` that calls them once on tiny inputs of the
types the daemon passes (a different type would compile another specialisation at the first
real call), and the daemon runs them all at start-up (`KernelWarmUp.run`, from
csfd.compose). Afterwards `compiled_since_warm_up()` names every kernel that gained a
specialisation all the same (a warm-up that missed a type): the daemon's status part
`kernels` and its last log line say it.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import ModuleType
from typing import Any

from numba.core.dispatcher import Dispatcher

from csfd.config import Config
from csfd.coordination import _fields
from csfd.modeling import _disc_fit, _tracking_kernels
from csfd.modeling.localization import _kernels as localization_kernels
from csfd.sim import _raycast, _render
from csfd.vision import _kernels as vision_kernels
from drivers.lms200 import _kernels as lms200_kernels
from drivers.lms200 import codec as lms200_codec
from planners.potential_field import kernels as planner_kernels

_LOGGER = logging.getLogger(__name__)

# The status names at most this many of the kernels that compiled after the warm-up.
STATUS_NAMES = 3
# systemd's start timeout (30 s in etc/systemd/csfd@.service) is extended by this much for
# the warm-up: on a cold cache it compiles for 40-70 s on the 2-core development machine.
WARM_UP_START_BUDGET_S = 300.0

# Every module with compiled kernels, each with its warm_up(). A new kernel module goes here
# (tests/csfd/test_warm_up.py fails for a kernel the daemon compiles inside its loop).
KERNEL_MODULES: tuple[ModuleType, ...] = (
    _fields,
    _disc_fit,
    _tracking_kernels,
    localization_kernels,
    _raycast,
    _render,
    vision_kernels,
    lms200_kernels,
    lms200_codec,
    planner_kernels,
)


def daemon_modules(config: Config, *, sim: bool) -> tuple[ModuleType, ...]:
    """The kernel modules a daemon calls: all but the simulators' that it does not run (on a
    robot's first start the ray cast and the renderer would compile for nothing, about 5 s).
    `sim`: the daemon serves simulated devices and its cameras render the simulated world,
    whatever their configured source."""
    vision = config.vision
    renders = vision.enabled and (
        sim
        or any(c.source == "synthetic" or c.source.startswith("truth:")
               for c in vision.cameras.values())
    )  # fmt: skip
    unused = set() if sim else {_raycast}
    if not renders:
        unused.add(_render)
    return tuple(m for m in KERNEL_MODULES if m not in unused)


def kernels(modules: tuple[ModuleType, ...] = KERNEL_MODULES) -> dict[str, Dispatcher]:
    """Every compiled kernel defined in `modules`, by its qualified name."""
    found: dict[str, Dispatcher] = {}
    for module in modules:
        for name, value in vars(module).items():
            if isinstance(value, Dispatcher) and value.py_func.__module__ == module.__name__:
                found[f"{module.__name__}.{name}"] = value
    return found


def specialisations(dispatchers: Mapping[str, Dispatcher]) -> dict[str, int]:
    """How many specialisations each kernel has compiled or loaded so far."""
    return {name: len(d.overloads) for name, d in dispatchers.items()}


@dataclass(frozen=True, slots=True)
class WarmUpFigures:
    """What one warm-up did: its wall time and the specialisations loaded or compiled."""

    took_s: float
    kernels: int
    specialisations: int


class KernelWarmUp:
    """Warms kernel modules once (`run`), then tells which of the `watched` modules' kernels
    compiled after it (by default those of the warmed modules)."""

    def __init__(
        self,
        modules: tuple[ModuleType, ...] = KERNEL_MODULES,
        *,
        watched: tuple[ModuleType, ...] | None = None,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        self._modules = modules
        self._clock = clock
        self._warmed = kernels(modules)
        self._kernels = kernels(modules if watched is None else watched)
        self._after_warm_up: dict[str, int] | None = None
        self.figures: WarmUpFigures | None = None

    def run(self) -> WarmUpFigures:
        """Call every module's warm_up(); log and return how long it took."""
        t0 = self._clock()
        for module in self._modules:
            module.warm_up()
        took_s = self._clock() - t0
        self._after_warm_up = specialisations(self._kernels)
        warmed = specialisations(self._warmed)
        self.figures = WarmUpFigures(took_s, len(warmed), sum(warmed.values()))
        _LOGGER.info(
            "compiled kernels in %.2f s (%d specialisations of %d kernels loaded or compiled)",
            took_s, self.figures.specialisations, self.figures.kernels,
            extra={"warm_up_s": round(took_s, 3)},
        )  # fmt: skip
        return self.figures

    def compiled_since_warm_up(self) -> tuple[str, ...]:
        """The kernels that gained a specialisation after `run()` (all of them before it)."""
        baseline = self._after_warm_up or {}
        now = specialisations(self._kernels)
        return tuple(name for name, n in now.items() if n > baseline.get(name, 0))

    def report(self) -> None:
        """One log line: which kernels compiled after the warm-up (the daemon's last word)."""
        late = self.compiled_since_warm_up()
        if late:
            _LOGGER.warning(
                "kernels compiled after the warm-up, inside the loop (a warm-up missed their "
                "argument types, or their module's was not run): %s", ", ".join(late),
                extra={"compiled_in_loop": list(late)},
            )  # fmt: skip
        else:
            _LOGGER.info(
                "no kernel compiled after the warm-up (%d watched)", len(self._kernels),
                extra={"compiled_in_loop": []},
            )  # fmt: skip

    def status(self) -> dict[str, Any]:
        f = self.figures
        late = self.compiled_since_warm_up()
        # A few names only: the status goes to the teammates too, within their message limit.
        return {
            "warm_up_s": None if f is None else round(f.took_s, 3),
            "kernels": len(self._kernels),
            "compiled_after_warm_up": len(late),
            "compiled_names": list(late[:STATUS_NAMES]),
        }
