"""The decoder plugin through the real `zenoh` command of zenoh-cli, against a live node."""

from __future__ import annotations

import asyncio
import contextlib
import json
import sys
from pathlib import Path

import pytest

from csfd.clock import MonotonicClock
from csfd.model.reports import UtilityReport
from teamnet.zcli import decode_csf, decode_msgpack, encode_msgpack
from tests import processes
from tests.conftest import CLI_STEP_S
from tests.teamnet.helpers import (
    free_port,
    loopback,
    make_node,
    net_config,
    observation,
)

ZENOH = Path(sys.executable).with_name("zenoh")


async def _first_line_with(proc: asyncio.subprocess.Process, prefix: str) -> str:
    assert proc.stdout is not None
    while True:
        raw = await proc.stdout.readline()
        if not raw:
            raise EOFError("zenoh ended")
        line = raw.decode()
        if line.startswith(prefix):
            return line


async def test_zenoh_subscribe_prints_live_team_messages_as_json() -> None:
    port = free_port()
    clock = MonotonicClock()
    node = make_node("alpha", net_config([loopback(port)]), clock)
    async with node:
        run = asyncio.create_task(node.run(), name="teamnet-alpha")

        async with processes.spawned(
            str(ZENOH),
            "--mode",
            "client",
            "--connect",
            loopback(port),
            "--cfg",
            "scouting/multicast/enabled:false",
            "--cfg",
            'transport/auth/usrpwd:{user:"watch",password:"test-only-watch-pw"}',
            "subscribe",
            "-k",
            "csf/**",
            "--decoder",
            "csf",
            "--line",
            "{key} {value}",
            stdout=asyncio.subprocess.PIPE,
            stderr=asyncio.subprocess.DEVNULL,
        ) as cli:

            async def publish() -> None:
                scores = {"active": -1.0, "strategic": -2.0, "support": -3.0}
                util = UtilityReport("alpha", scores, "active", None, 0.0)
                while True:
                    node.publish_observation(observation("alpha", clock.now_s(), x_m=-0.5))
                    node.publish_utilities(util)
                    await asyncio.sleep(0.05)

            pub = asyncio.create_task(publish(), name="publish")
            try:
                async with asyncio.timeout(CLI_STEP_S):  # the CLI starts a Python interpreter
                    obs_line = await _first_line_with(cli, "csf/csf/alpha/obs ")
                    util_line = await _first_line_with(cli, "csf/csf/alpha/util ")
            finally:
                pub.cancel()
                run.cancel()
                for t in (pub, run):
                    with contextlib.suppress(asyncio.CancelledError):
                        await t
    obs = json.loads(obs_line.split(" ", 1)[1])
    assert obs["k"] == "obs"
    assert obs["src"] == "alpha"
    assert obs["pose"]["x_m"] == -0.5
    assert obs["obst"]["r_m"] == [0.25]
    # The covariances (issue 14.4), float32 shown as the shortest decimal.
    assert obs["pose"]["cxx"] == 0.0025
    assert obs["ball"]["cyy"] == 0.01
    assert obs["ball"]["vx_m_s"] == 0.5
    util = json.loads(util_line.split(" ", 1)[1])
    assert util["u"] == {"active": -1.0, "strategic": -2.0, "support": -3.0}
    assert util["held"] == "active"


def test_decoders_on_bad_payloads_print_why() -> None:
    assert json.loads(decode_csf("k", b"\x81\xa1v\x09")) == {
        "dropped": "version",
        "detail": "schema version 9 != 2",
        "raw": {"v": 9},
    }
    assert json.loads(decode_csf("k", b"\xc1"))["raw"] == {"hex": "c1"}
    assert json.loads(decode_msgpack("k", b"\xc1"))["hex"] == "c1"
    assert json.loads(decode_msgpack("k", b"\x92\xc4\x02\x01\x02\xc0")) == [{"hex": "0102"}, None]
    assert encode_msgpack("k", '{"role": "active"}') == b"\x81\xa4role\xa6active"
    with pytest.raises(json.JSONDecodeError):
        encode_msgpack("k", "{not json")
