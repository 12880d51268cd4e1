"""A match as the role tools set it up (`csfd bench roles`, `csfd roles`): the team's
coordination from its config, the drop-outs and the team link from the command line, and the
issue's targets on the paper's table 1.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from csfd.cliargs import non_negative_float
from csfd.config import load_team
from csfd.coordination.params import CoordinationConfig
from csfd.coordination.stats import PAPER_NOT_UNIQUE_SHARE
from csfd.errors import ConfigError, UsageError
from csfd.model.field import FieldGeometry
from csfd.model.roles import FIELD_ROLES, Role

if TYPE_CHECKING:
    from csfd.sim.launcher import RobotChange

# The targets for table 1: a role not unique at most the paper's share of the time,
# its non-unique episodes at most this long on average, and kept at least this long.
TARGET_NOT_UNIQUE_MEAN_S = 0.25
TARGET_KEPT_S = 5.0
# The team link of `csfd bench roles` (a loaded field WLAN of 2001: csfd.sim.fast's).
DEFAULT_LATENCY_S = 0.005
DEFAULT_JITTER_S = 0.002
DEFAULT_LOSS = 0.01


def add_match_arguments(p: argparse.ArgumentParser) -> None:
    """The team link's and the drop-outs' options, and the seed."""
    p.add_argument(
        "--latency-s", type=non_negative_float, default=DEFAULT_LATENCY_S,
        help="mean message latency of the team link (default: %(default)s)",
    )  # fmt: skip
    p.add_argument(
        "--jitter-s", type=non_negative_float, default=DEFAULT_JITTER_S,
        help="latency is uniform +- this (default: %(default)s)",
    )  # fmt: skip
    p.add_argument(
        "--loss", type=non_negative_float, default=DEFAULT_LOSS,
        help="message loss probability (default: %(default)s)",
    )  # fmt: skip
    p.add_argument("--seed", type=int, default=1, help="seed of the first match")
    p.add_argument(
        "--drop", action="append", default=[], metavar="ROBOT:START:END",
        help="take ROBOT off the field at START seconds of play, put it back at END "
        "(repeatable)",
    )  # fmt: skip


def team_coordination(config_dir: Path) -> tuple[CoordinationConfig, FieldGeometry, list[str], str]:
    """The team's coordination config, its field, its robots' names and its goalkeeper's."""
    team = load_team(config_dir)
    if not team:
        raise ConfigError(str(config_dir / "team.toml"), "team.members", "at least one robot")
    any_config = next(iter(team.values()))
    keepers = [n for n, c in team.items() if c.robot.roles == (Role.GOALKEEPER,)]
    return any_config.coordination, any_config.field, list(team), keepers[0] if keepers else ""


def link_of(args: argparse.Namespace) -> tuple[float, float, float]:
    """(latency, jitter, loss) of the command line, checked."""
    if not 0.0 <= args.loss < 1.0:
        raise UsageError("--loss must be in [0, 1)")
    if not 0.0 <= args.jitter_s <= args.latency_s <= 5.0:
        raise UsageError("need 0 <= --jitter-s <= --latency-s <= 5")
    return args.latency_s, args.jitter_s, args.loss


def drop_changes(specs: Sequence[str], names: Sequence[str], seconds: float) -> list[RobotChange]:
    """`--drop ROBOT:START:END` as a take-off at START and a put-back at END, in time order;
    UsageError naming what is wrong."""
    from csfd.sim.launcher import RobotChange, check_changes  # the match's, not the CLI's

    changes = []
    for spec in specs:
        parts = spec.split(":")
        try:
            robot, start, end = parts[0], float(parts[1]), float(parts[2])
        except (IndexError, ValueError):
            raise UsageError(f"--drop {spec!r}: expected ROBOT:START:END (seconds)") from None
        if len(parts) != 3 or not (math.isfinite(end) and 0.0 <= start < end):
            raise UsageError(f"--drop {spec!r}: expected ROBOT:START:END with 0 <= START < END")
        if start >= seconds:
            raise UsageError(f"--drop {spec!r}: START is after the match ({seconds:g} s)")
        if robot not in names:
            raise UsageError(f"--drop: no robot {robot!r} in the team {list(names)}")
        changes += [RobotChange(robot, start, False), RobotChange(robot, end, True)]
    return check_changes(changes, names)


def targets_met(table1: Mapping[str, Mapping[str, Any]]) -> dict[str, bool]:
    """The issue's targets, field role by field role, on a `csfd report` table 1."""
    out = {}
    for role in FIELD_ROLES:
        row = table1[role.value]
        kept, share, mean = row["kept_mean_s"], row["not_unique_share"], row["not_unique_mean_s"]
        out[role.value] = (
            kept is not None
            and kept >= TARGET_KEPT_S
            and share is not None
            and share <= PAPER_NOT_UNIQUE_SHARE[role]
            and mean is not None
            and mean <= TARGET_NOT_UNIQUE_MEAN_S
        )
    return out
