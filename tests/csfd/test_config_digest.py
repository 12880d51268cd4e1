"""The daemon logs its configuration as a digest (the tree only at debug), and
`csfd config show` prints the same digest with the tree."""

from __future__ import annotations

import json
from pathlib import Path

from tests.conftest import log_events, run_csfd


def test_the_daemon_logs_the_digest_config_show_prints(etc_copy: Path) -> None:
    shown = run_csfd("config", "show", "--robot", "alpha", "--config-dir", str(etc_copy), "--json")
    assert shown.returncode == 0, shown.stderr
    record = json.loads(shown.stdout.strip().splitlines()[-1])
    digest = record["digest"]
    assert len(digest) == 12
    assert record["config"]["robot"]["name"] == "alpha"
    ran = run_csfd(
        "run", "--sim", "--robot", "alpha", "--config-dir", str(etc_copy), "--clock", "virtual",
        "--duration", "1", "--log-format", "json",
    )  # fmt: skip
    assert ran.returncode == 0, ran.stderr
    events = log_events(ran.stderr)
    config_events = [e for e in events if e["msg"].startswith("configuration ")]
    assert len(config_events) == 1
    assert digest in config_events[0]["msg"]
    # No info line drowns the others (the whole tree was one 6 KB line).
    assert max(len(line) for line in ran.stderr.splitlines()) < 1000


def test_a_changed_setting_changes_the_digest(etc_copy: Path) -> None:
    def digest() -> str:
        done = run_csfd(
            "config", "show", "--robot", "alpha", "--config-dir", str(etc_copy), "--json"
        )
        assert done.returncode == 0, done.stderr
        return str(json.loads(done.stdout.strip().splitlines()[-1])["digest"])

    before = digest()
    assert digest() == before
    with (etc_copy / "team.toml").open("a") as f:
        f.write("\n[loop]\noverrun_fraction = 0.75\n")
    assert digest() != before
