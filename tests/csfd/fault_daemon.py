"""`csfd run --sim` for one robot, plus one fault that the daemon cannot make by itself.

    python -m tests.csfd.fault_daemon --robot ROBOT --config-dir DIR --end-on-sigusr1 TASK

The daemon is the real one (build_daemon, run_until_stopped, JSON logs on stderr); on SIGUSR1
the task named TASK ends (is cancelled) while the rest runs on. A driver's task never ends
by itself: it reconnects inside, and an error it does not handle fails the TaskGroup, which
takes the whole daemon down (tested on its own). This script makes the one case that the
watchdog rule guards against, a critical component gone while the loop still cycles.
"""

from __future__ import annotations

import argparse
import asyncio
import logging
import signal
import sys
from pathlib import Path

from csfd.app import run_until_stopped
from csfd.clock import MonotonicClock
from csfd.compose import build_daemon
from csfd.config import load_config
from csfd.logs import setup_logging

_LOGGER = logging.getLogger(__name__)


def end_task(name: str) -> None:
    for task in asyncio.all_tasks():
        if task.get_name() == name:
            _LOGGER.warning("fault injection: ending task %s", name)
            task.cancel()


async def main(config_dir: Path, robot: str, victim: str) -> int:
    config = load_config(config_dir, robot)
    setup_logging("json", "info", robot=robot)
    daemon = build_daemon(config, MonotonicClock(), sim=True, config_dir=config_dir)
    asyncio.get_running_loop().add_signal_handler(signal.SIGUSR1, end_task, victim)
    return await run_until_stopped(daemon)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", required=True)
    parser.add_argument("--config-dir", type=Path, required=True)
    parser.add_argument("--end-on-sigusr1", metavar="TASK", required=True)
    args = parser.parse_args()
    sys.exit(asyncio.run(main(args.config_dir, args.robot, args.end_on_sigusr1)))
