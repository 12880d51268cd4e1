"""The daemon: one asyncio.TaskGroup supervising named tasks around the 100 ms control loop.

Tasks: `control-loop` (deadline-scheduled cycles), `status-server` (local socket for
`csfd status`), and one task per component (device drivers, simulators, teamnet, camera),
each of which reconnects or retries inside itself and reports through `status()`. A component
whose task fails takes the daemon down with exit code 1, so that systemd restarts it.

Shutdown (SIGTERM/SIGINT): STOPPING=1 to systemd, motion stopped first, then the tasks are
cancelled; each component's cleanup is bounded by its own named timeout.
"""

from __future__ import annotations

import asyncio
import logging
import signal
from collections.abc import Awaitable, Callable, Mapping
from typing import Any, Protocol

from csfd.clock import Clock
from csfd.collector import CycleCollector
from csfd.config import Config
from csfd.loop import ControlLoop, Cycle, LoopStats
from csfd.notify import Notifier
from csfd.status import StatusBoard, StatusServer, socket_path

_LOGGER = logging.getLogger(__name__)

# Stopping motion is the first thing shutdown does; a base that does not confirm within this
# long is left to its own watchdog (P2OS stops by itself), so shutdown stays under 1 s.
STOP_MOTION_TIMEOUT_S = 0.4
# Everything that shutdown waits for (stopping motion, each component's goodbye to its
# device) shares this budget, so the daemon exits within 1 s of SIGTERM.
SHUTDOWN_BUDGET_S = 0.8
# In simulation, SIGUSR2 makes one control cycle stall this long (fault injection that lets
# tests check that a stuck loop stops the systemd watchdog pings).
INJECTED_STALL_S = 3.0

EXIT_OK = 0
EXIT_FAILURE = 1


class Component(Protocol):
    """A long-running part of the daemon, supervised in the TaskGroup."""

    name: str

    async def run(self) -> None: ...

    def status(self) -> Mapping[str, Any]: ...


class KernelWatch(Protocol):
    """The compiled kernels, warmed before the loop (csfd.warmup.KernelWarmUp)."""

    def report(self) -> None:
        """Log which kernels compiled after the warm-up (the daemon's last word on them)."""
        ...

    def status(self) -> Mapping[str, Any]: ...


class MotionStopper(Protocol):
    async def stop(self) -> None:
        """Command zero velocity and wait for the base to accept it."""
        ...


Step = Callable[[Cycle], Awaitable[None]]


class Daemon:
    """One robot's daemon. Build it, add components and steps, then `await run()`."""

    def __init__(
        self,
        config: Config,
        clock: Clock,
        *,
        sim: bool,
        duration_s: float | None = None,
        notifier: Notifier | None = None,
        handle_signals: bool = True,
    ) -> None:
        """`handle_signals=False`: SIGTERM/SIGINT are left to whoever runs several daemons in
        one process (a fast match), which stops them with `request_stop()`."""
        self.config = config
        self.clock = clock
        self.sim = sim
        self._handle_signals = handle_signals
        self._duration_s = duration_s
        self.notifier = notifier if notifier is not None else Notifier()
        self.stats = LoopStats()
        self.board = StatusBoard(config.robot.name, clock, self.stats)
        # A daemon that owns its process (and its signals) owns the garbage collector too:
        # full collections right after a cycle (csfd.collector). Several daemons in one
        # process (a fast match, virtual time) leave it as it is.
        self.collector = CycleCollector() if handle_signals else None
        if self.collector is not None:
            self.board.add_part("collector", self.collector.status)
        self.loop = ControlLoop(
            clock,
            config.loop.period_s,
            self._cycle,
            overrun_fraction=config.loop.overrun_fraction,
            on_cycle_done=self._cycle_done,
            stats=self.stats,
        )
        self.components: list[Component] = []
        self.steps: list[Step] = []
        self.critical: set[str] = set()
        self.motion: MotionStopper | None = None
        self.kernels: KernelWatch | None = None
        self._tasks: dict[str, asyncio.Task[None]] = {}
        self._stop = asyncio.Event()
        self._failures: list[Exception] = []  # tasks that failed: run() raises them at the end
        self._stall_next_cycle = False
        self._on_time_cycles = 0
        self._ready_sent = False
        self._t0_s = clock.now_s()

    # -- composition ------------------------------------------------------------------------

    def add_component(self, component: Component, *, critical: bool = False) -> None:
        """Supervise `component`; a critical one must be alive for watchdog pings to go out."""
        self.components.append(component)
        self.board.add_device(component.name, component.status)
        if critical:
            self.critical.add(component.name)

    def watch_kernels(self, kernels: KernelWatch) -> None:
        """Report (status part `kernels`, and when the daemon stops) which compiled kernels
        the loop compiled after their warm-up: each is a cycle that stalled for seconds."""
        self.kernels = kernels
        self.board.add_part("kernels", kernels.status)

    def add_step(self, step: Step) -> None:
        """Run `step` in every control cycle, in the order added."""
        self.steps.append(step)

    def request_stop(self) -> None:
        self._stop.set()

    # -- the control cycle ------------------------------------------------------------------

    async def _cycle(self, cycle: Cycle) -> None:
        if self._stall_next_cycle:
            self._stall_next_cycle = False
            self.board.faults.update(stall_requested=False, stalling=True)
            _LOGGER.warning(
                "injected stall: control cycle %d waits %.1f s", cycle.index, INJECTED_STALL_S
            )
            await asyncio.sleep(INJECTED_STALL_S)
            self.board.faults["stalling"] = False
        for step in self.steps:
            await step(cycle)

    def _critical_alive(self) -> bool:
        return all(name in self._tasks and not self._tasks[name].done() for name in self.critical)

    def _cycle_done(self, cycle: Cycle, compute_s: float, overrun: bool) -> None:
        self._supervise_cycle(cycle, overrun)
        if self.collector is not None:
            # Heavy but not urgent: after the cycle, never across the next deadline.
            now_s = self.clock.now_s()
            self.collector.start(now_s)
            self.collector.after_cycle(now_s, cycle.deadline_s + self.loop.period_s)

    def _supervise_cycle(self, cycle: Cycle, overrun: bool) -> None:
        if not self._ready_sent:
            # READY once the first cycle ran with every task started.
            self._ready_sent = True
            self.board.state = "running"
            devices = ", ".join(c.name for c in self.components) or "no devices"
            self.notifier.ready(f"running: {devices}")
            _LOGGER.info("ready after first cycle", extra={"devices": devices})
        if self._duration_s is not None and self.clock.now_s() - self._t0_s >= self._duration_s:
            self.request_stop()
        if overrun or not self._critical_alive():
            # A late or crippled loop must let systemd's watchdog run out.
            self._on_time_cycles = 0
            return
        self._on_time_cycles += 1
        if self._on_time_cycles % self.config.loop.watchdog_every_cycles == 0:
            self.notifier.watchdog()

    # -- supervision ------------------------------------------------------------------------

    async def _control_loop(self) -> None:
        await self.loop.run()

    async def _watch_stop(self, tg_tasks: Mapping[str, asyncio.Task[None]]) -> None:
        await self._stop.wait()
        self.board.state = "stopping"
        self.notifier.stopping()
        _LOGGER.info("stopping")
        self.loop.stop()
        deadline = asyncio.get_running_loop().time() + SHUTDOWN_BUDGET_S
        if self.motion is not None:
            try:
                async with asyncio.timeout(STOP_MOTION_TIMEOUT_S):
                    await self.motion.stop()
                _LOGGER.info("motion stopped")  # the shutdown order's first step, for its test
            except TimeoutError:
                _LOGGER.warning(
                    "the base did not confirm the stop within %.1f s", STOP_MOTION_TIMEOUT_S
                )
        # Components stop in the reverse order of their start: the drivers say goodbye to
        # their devices (stop the laser, CLOSE the base) before the simulators go away.
        order = [c.name for c in reversed(self.components)]
        rest = [n for n in tg_tasks if n not in order and n != "shutdown"]
        for name in order + rest:
            task = tg_tasks[name]
            task.cancel()
            remaining = deadline - asyncio.get_running_loop().time()
            if name in order and remaining > 0:
                await asyncio.wait({task}, timeout=remaining)

    def _install_signals(self) -> list[signal.Signals]:
        if not self._handle_signals:
            return []
        loop = asyncio.get_running_loop()
        installed = [signal.SIGTERM, signal.SIGINT]
        for sig in installed:
            loop.add_signal_handler(sig, self.request_stop)
        if self.sim:
            loop.add_signal_handler(signal.SIGUSR2, self._inject_stall)
            installed.append(signal.SIGUSR2)
        return installed

    def _inject_stall(self) -> None:
        self._stall_next_cycle = True
        self.board.faults["stall_requested"] = True

    async def run(self) -> int:
        """Run until stopped; the exit code for systemd (0 clean stop, 1 failure)."""
        self._t0_s = self.clock.now_s()
        timeout_s = self.notifier.watchdog_timeout_s
        ping_s = self.config.loop.period_s * self.config.loop.watchdog_every_cycles
        if timeout_s is not None and ping_s > timeout_s / 2:
            _LOGGER.warning(
                "watchdog pings every %.2f s but systemd's WatchdogSec is %.2f s: ping at least "
                "twice per timeout (loop.watchdog_every_cycles)", ping_s, timeout_s,
            )  # fmt: skip
        status_path = socket_path(self.config.status.socket_dir, self.config.robot.name)
        installed = self._install_signals()
        try:
            async with asyncio.TaskGroup() as tg:
                named: dict[str, Awaitable[None]] = {
                    "status-server": StatusServer(self.board, status_path).serve(),
                }
                for component in self.components:
                    named[component.name] = component.run()
                named["control-loop"] = self._control_loop()
                for name, coro in named.items():
                    self._tasks[name] = tg.create_task(self._tracked(name, coro), name=name)
                tg.create_task(self._watch_stop(self._tasks), name="shutdown")
        finally:
            if self.collector is not None:
                self.collector.stop()
            if self.kernels is not None:
                self.kernels.report()
            loop = asyncio.get_running_loop()
            for sig in installed:
                loop.remove_signal_handler(sig)
            self.notifier.close()
        if self._failures:
            raise ExceptionGroup("daemon tasks failed", self._failures)
        return EXIT_OK

    async def _tracked(self, name: str, coro: Awaitable[None]) -> None:
        self.board.tasks[name] = "running"
        try:
            await coro
        except asyncio.CancelledError:
            self.board.tasks[name] = "stopped"
            raise
        except Exception as e:
            # Not raised into the TaskGroup, which would cancel everything at once: the daemon
            # stops in its order (motion first, drivers before simulators) and run() raises it.
            self.board.tasks[name] = "failed"
            _LOGGER.exception("task %s failed", name)
            self._failures.append(e)
            self.request_stop()
        else:
            self.board.tasks[name] = "finished"
            if name == "control-loop":
                self.request_stop()


async def run_until_stopped(daemon: Daemon) -> int:
    """Run a daemon; a failed task becomes exit code 1 after the error is logged."""
    code = EXIT_FAILURE
    try:
        code = await daemon.run()
    except* Exception as group:  # noqa: BLE001 (the supervisor's last line: log, exit 1)
        for e in group.exceptions:
            _LOGGER.error("daemon failed: %s: %s", type(e).__name__, e)
    return code
