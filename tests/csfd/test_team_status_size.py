"""The status a daemon sends its team fits the team's message limit: the whole snapshot (with
every device's details) did not, and every teammate dropped it as oversized, so `csfd team
watch` never showed a real daemon's skill."""

from __future__ import annotations

from pathlib import Path

from csfd.clock import VirtualClock
from csfd.compose import build_daemon
from csfd.config import load_config
from csfd.team import TeamComponent
from teamnet.messages import Header, StatusMessage, encode
from tests.conftest import copy_etc


async def test_the_status_a_daemon_sends_its_team_fits_the_message_limit(tmp_path: Path) -> None:
    config = load_config(copy_etc(tmp_path), "alpha")
    clock = VirtualClock(autojump=True)
    daemon = build_daemon(
        config, clock, sim=True, config_dir=tmp_path / "etc", duration_s=3.0, memory_links=True
    )
    await daemon.run()
    team = next(c for c in daemon.components if isinstance(c, TeamComponent))
    header = Header("alpha", 1, clock.now_s(), 1)
    limit = config.teamnet.max_message_bytes
    whole = daemon.board.snapshot()
    sent = team.status_for_teammates()
    assert len(encode(StatusMessage(header, sent))) <= limit
    # What teammates and the viewers read is all there: the loop, the control part with
    # the skill, every device by name with its state.
    assert sent["loop"] == whole["loop"]
    assert sent["control"]["skill"] == whole["control"]["skill"]
    assert set(sent["devices"]) == set(whole["devices"])
    assert sent["devices"]["pioneer"]["state"] == whole["devices"]["pioneer"]["state"]
