"""Suite-wide hygiene: no test may leave asyncio tasks behind."""

from __future__ import annotations

import asyncio
import shutil
from collections.abc import AsyncIterator
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
ETC = REPO / "etc"


@pytest.fixture(autouse=True)
async def no_lingering_tasks() -> AsyncIterator[None]:
    """Fail any async test that leaves tasks running (they would leak into later tests)."""
    before = asyncio.all_tasks()
    yield
    current = asyncio.current_task()
    # Give cancelled tasks one chance to finish their cleanup.
    await asyncio.sleep(0)
    left = [t for t in asyncio.all_tasks() - before if t is not current and not t.done()]
    for t in left:
        t.cancel()
    assert not left, f"test left tasks behind: {[t.get_name() for t in left]}"


def copy_etc(target_dir: Path, team_overrides: str = "") -> Path:
    """A private copy of etc/ whose status sockets live under `target_dir`.

    `team_overrides` is TOML appended to the copy's team.toml (the team layer).
    """
    etc = target_dir / "etc"
    shutil.copytree(ETC, etc)
    with (etc / "team.toml").open("a") as f:
        f.write(f'\n[status]\nsocket_dir = "{target_dir / "run"}"\n{team_overrides}')
    return etc


@pytest.fixture
def etc_copy(tmp_path: Path) -> Path:
    return copy_etc(tmp_path)
