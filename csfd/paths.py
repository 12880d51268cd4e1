"""Where csfd finds its configuration when `--config-dir` does not say.

In this order, the first that holds a `team.toml` (the variable is taken as it is):

1. `$CSFD_CONFIG_DIR`, when set (taken as it is: a typo is an error, not a fallback);
2. the source checkout's `etc/`, when csfd runs from a checkout (`make run`, an editable
   install): the tree a developer edits;
3. `/etc/csfd`, a robot's own configuration (laid out by `csfd config init /etc/csfd`);
4. the defaults that travel with the wheel, `<prefix>/share/csfd/etc` (read-only; enough to
   try `csfd run --sim`).

No imports beyond the standard library: the CLI resolves this before parsing anything else.
"""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

CONFIG_DIR_ENV = "CSFD_CONFIG_DIR"
SYSTEM_CONFIG_DIR = Path("/etc/csfd")
_PACKAGE_PARENT = Path(__file__).resolve().parent.parent
# What only a checkout has next to the package (a wheel installs none of it there).
CHECKOUT_MARKER = "pyproject.toml"


class ConfigDirNotFound(Exception):
    """No configuration directory where one was expected."""


def packaged_share_dir() -> Path:
    """`<prefix>/share/csfd`: the configuration and docs installed with the wheel."""
    return Path(sys.prefix) / "share" / "csfd"


def checkout_config_dir() -> Path | None:
    """The checkout's `etc/`, or None when csfd is installed from a wheel."""
    etc = _PACKAGE_PARENT / "etc"
    if (_PACKAGE_PARENT / CHECKOUT_MARKER).is_file() and (etc / "team.toml").is_file():
        return etc
    return None


def default_config_dir() -> Path:
    """The configuration directory to use when none is given (see the module's order).

    Never raises: with nothing found it names the wheel's copy, and loading the configuration
    then says which file is missing."""
    from_env = os.environ.get(CONFIG_DIR_ENV)
    if from_env:
        return Path(from_env)
    for candidate in (checkout_config_dir(), SYSTEM_CONFIG_DIR):
        if candidate is not None and (candidate / "team.toml").is_file():
            return candidate
    return packaged_share_dir() / "etc"


def bundled_config_dir() -> Path:
    """The configuration shipped with csfd: the checkout's etc/ or the wheel's copy."""
    for candidate in (checkout_config_dir(), packaged_share_dir() / "etc"):
        if candidate is not None and (candidate / "team.toml").is_file():
            return candidate
    raise ConfigDirNotFound(f"csfd's own configuration is missing ({packaged_share_dir()})")


# Keys and certificates are per installation: never copied from the bundle.
_NOT_COPIED = shutil.ignore_patterns("pki", "__pycache__")


def init_config_dir(target: Path) -> list[Path]:
    """Lay out a robot's configuration directory at `target` from the bundled one.

    Refuses (FileExistsError) if `target` already holds a team.toml, so a robot's edited
    configuration is never overwritten. Returns the files written."""
    source = bundled_config_dir()
    if (target / "team.toml").exists():
        raise FileExistsError(f"{target} already holds a configuration (team.toml)")
    shutil.copytree(source, target, ignore=_NOT_COPIED, dirs_exist_ok=True)
    return sorted(p for p in target.rglob("*") if p.is_file())
