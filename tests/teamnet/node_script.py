"""A teammate in its own process for the teamnet tests: a TeamNode publishing at 10 Hz.

Usage: python tests/teamnet/node_script.py '{"robot": "alpha", "listen": [...], ...}'
(keys of the JSON: robot, and any [teamnet] field to override). Prints one JSON object per
line: {"ready": true}, {"joined": name}, {"left": name}, {"see": {name: obs_age_s}} every
0.2 s. Ends cleanly when its stdin closes.
"""

from __future__ import annotations

import asyncio
import dataclasses
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from csfd.clock import MonotonicClock  # noqa: E402
from csfd.model.reports import UtilityReport  # noqa: E402
from teamnet.node import TeamNode  # noqa: E402
from tests.teamnet.helpers import ETC_DIR, ROSTER, TEAM, base_config, observation  # noqa: E402

PERIOD_S = 0.1  # the control cycle


def emit(obj: object) -> None:
    sys.stdout.write(json.dumps(obj) + "\n")
    sys.stdout.flush()


async def main(spec: dict[str, object]) -> None:
    robot = str(spec.pop("robot"))
    for k in ("listen", "connect", "readers"):
        if k in spec:
            spec[k] = tuple(spec[k])  # type: ignore[arg-type]
    cfg = dataclasses.replace(base_config(), multicast_scouting=False, **spec)  # type: ignore[arg-type]
    clock = MonotonicClock()
    node = TeamNode.from_config(
        cfg, team=TEAM, robot=robot, roster=ROSTER, base_dir=ETC_DIR, clock=clock
    )
    loop = asyncio.get_running_loop()
    reader = asyncio.StreamReader()
    await loop.connect_read_pipe(lambda: asyncio.StreamReaderProtocol(reader), sys.stdin)

    async def presence() -> None:
        q = node.presence_events()
        while True:
            ev = await q.get()
            emit({"joined" if ev.joined else "left": ev.robot})

    async def publish() -> None:
        scores = {"active": -1.0, "strategic": -2.0, "support": -3.0}
        n = 0
        while True:
            t = clock.now_s()
            node.publish_observation(observation(robot, t, x_m=n % 40 * 0.1))
            node.publish_utilities(UtilityReport(robot, scores, "support", None, t))
            if n % 2 == 0:
                emit({"see": {k: v.obs_age_s for k, v in node.teammates().items()}})
            n += 1
            await asyncio.sleep(PERIOD_S)

    async with node, asyncio.TaskGroup() as tg:
        tasks = [
            tg.create_task(node.run(), name="teamnet"),
            tg.create_task(presence(), name="presence"),
            tg.create_task(publish(), name="publish"),
        ]
        emit({"ready": True})
        await reader.read()  # until stdin closes
        for t in tasks:
            t.cancel()


if __name__ == "__main__":
    asyncio.run(main(json.loads(sys.argv[1])))
