"""Deployment as docs/deployment.md describes it: the wheel, a laid-out /etc/csfd-like
directory, and the daemon and `csfd status` run from a fresh virtual environment.

The wheel is built from the files git tracks (what a fresh clone has) without network
(`--no-build-isolation`, setuptools is a dev dependency). The fresh venv gets only the wheel;
its dependencies are the suite's own venv's, reached through a .pth file, so the test stays
fast and offline while csfd itself comes from the wheel alone.
"""

from __future__ import annotations

import asyncio
import json
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

from tests import processes
from tests.conftest import REPO, SHIPPED_TEAM_PORTS, free_tcp_ports

# Bound on building and installing (a loaded machine takes tens of seconds): against hangs.
BUILD_TIMEOUT_S = 300.0
STEP_TIMEOUT_S = 90.0
# The installed daemon's first start compiles every numba kernel afresh (the cache is keyed
# by the source's path, and the wheel's is new): minutes on a loaded machine, not a hang.
FIRST_START_BOUND_S = 600.0


def _ok(done: subprocess.CompletedProcess[str]) -> subprocess.CompletedProcess[str]:
    assert done.returncode == 0, f"{done.args} failed: {done.stderr}"
    return done


def _tracked_files() -> list[str]:
    out = subprocess.run(
        ["git", "ls-files", "-z"], cwd=REPO, capture_output=True, check=True, timeout=30
    )
    return [f for f in out.stdout.decode().split("\0") if f]


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A fresh venv with csfd installed from a wheel of the tracked files; yields its bin/."""
    root = tmp_path_factory.mktemp("deploy")
    src = root / "src"
    for name in _tracked_files():
        if (REPO / name).is_file():
            (src / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO / name, src / name)
    dist = root / "dist"
    _ok(processes.run(
        [sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--no-build-isolation",
         "--disable-pip-version-check", "-w", str(dist), str(src)],
        timeout_s=BUILD_TIMEOUT_S,
    ))  # fmt: skip
    (wheel,) = dist.glob("csfd-*.whl")
    venv = root / "venv"
    _ok(processes.run(
        [sys.executable, "-m", "venv", "--without-pip", str(venv)],
        timeout_s=STEP_TIMEOUT_S,
    ))  # fmt: skip
    python = venv / "bin" / "python"
    _ok(processes.run(
        [sys.executable, "-m", "pip", "--python", str(python), "install", "--quiet", "--no-deps",
         "--disable-pip-version-check", str(wheel)],
        timeout_s=BUILD_TIMEOUT_S,
    ))  # fmt: skip
    site = _ok(processes.run(
        [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        timeout_s=STEP_TIMEOUT_S,
    )).stdout.strip()  # fmt: skip
    # The suite's dependencies, after the venv's own site-packages (so csfd is the wheel's).
    Path(site, "suite-dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    return venv / "bin"


def _env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "CSFD_CONFIG_DIR"}
    env["PYTHONPATH"] = ""
    return env


def _run(bin_dir: Path, *args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return processes.run(
        [str(bin_dir / "csfd"), *args], timeout_s=STEP_TIMEOUT_S, cwd=cwd, env=_env()
    )


def test_csfd_runs_from_the_wheel_not_from_the_checkout(installed: Path, tmp_path: Path) -> None:
    out = _ok(processes.run(
        [str(installed / "python"), "-c",
         "import csfd, csfd.config as c; print(csfd.__file__); print(c.DEFAULT_CONFIG_DIR)"],
        timeout_s=STEP_TIMEOUT_S, cwd=tmp_path, env=_env(),
    )).stdout.split()  # fmt: skip
    package, config_dir = Path(out[0]), Path(out[1])
    assert installed.parent in package.parents
    assert REPO not in package.parents
    # No checkout and (on a test machine) no /etc/csfd: the wheel's own copy of etc/.
    if not Path("/etc/csfd/team.toml").exists():
        assert config_dir == installed.parent / "share" / "csfd" / "etc"


def test_the_wheel_carries_every_configuration_file_and_the_docs(installed: Path) -> None:
    share = installed.parent / "share" / "csfd"
    tracked = [f for f in _tracked_files() if f.startswith("etc/")]
    assert tracked
    missing = [f for f in tracked if not (share / f).is_file()]
    assert not missing, f"not in the wheel (list them in pyproject's data-files): {missing}"
    # The unit's Documentation= points at the installed deployment page.
    unit = (REPO / "etc/systemd/csfd@.service").read_text()
    assert "Documentation=file:///opt/csfd/venv/share/csfd/docs/deployment.md" in unit
    assert (share / "docs" / "deployment.md").is_file()


def test_config_init_lays_out_a_directory_and_never_overwrites_it(
    installed: Path, tmp_path: Path
) -> None:
    target = tmp_path / "etc-csfd"
    first = _run(installed, "config", "init", str(target), cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    assert (target / "team.toml").is_file()
    assert (target / "robots" / "alpha.toml").is_file()
    assert str(target) in first.stdout
    (target / "team.toml").write_text((target / "team.toml").read_text() + "\n# edited\n")
    second = _run(installed, "config", "init", str(target), cwd=tmp_path)
    assert second.returncode == 2
    assert second.stderr.count("\n") == 1
    assert "already" in second.stderr
    assert (target / "team.toml").read_text().endswith("# edited\n")


async def test_the_daemon_and_status_run_from_the_wheel_on_a_laid_out_directory(
    installed: Path, tmp_path: Path
) -> None:
    target = tmp_path / "etc-csfd"
    assert _run(installed, "config", "init", str(target), cwd=tmp_path).returncode == 0
    # The team's certificates (mutual TLS is the shipped default; keys are never bundled).
    certs = ("team", "certs", "--config-dir", str(target), "--out", str(target / "zenoh" / "pki"))
    assert _run(installed, *certs, cwd=tmp_path).returncode == 0
    # As the deployment page says: the status socket where the service can write it, and
    # (only because tests run side by side) a team mesh on ports of its own.
    with (target / "team.toml").open("a") as f:
        f.write(f'\n[status]\nsocket_dir = "{tmp_path / "run"}"\n')
    ports = free_tcp_ports(len(SHIPPED_TEAM_PORTS))
    for robot_file in (target / "robots").glob("*.toml"):
        text = robot_file.read_text()
        for old, new in zip(SHIPPED_TEAM_PORTS, ports, strict=True):
            text = text.replace(f"127.0.0.1:{old}", f"127.0.0.1:{new}")
        robot_file.write_text(text)
    args = ("run", "--sim", "--robot", "alpha", "--config-dir", str(target), "--duration", "900")
    async with processes.spawned(
        str(installed / "csfd"), *args, cwd=tmp_path, env=_env(),
        stdout=asyncio.subprocess.DEVNULL, stderr=asyncio.subprocess.PIPE,
    ):  # fmt: skip
        status = None
        async with asyncio.timeout(FIRST_START_BOUND_S):
            while status is None:
                done = await asyncio.to_thread(
                    _run, installed, "status", "--robot", "alpha", "--config-dir", str(target),
                    "--json", cwd=tmp_path,
                )  # fmt: skip
                if done.returncode == 0:
                    status = json.loads(done.stdout)
                else:
                    await asyncio.sleep(0.5)
        assert status["state"] in ("starting", "running")
        assert status["robot"] == "alpha"
