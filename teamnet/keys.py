"""The team's zenoh key space: `csf/<team>/<robot>/<topic>`.

| key | what | how |
|---|---|---|
| `csf/<team>/<robot>/obs` | the robot's observation (pose, ball, obstacles) | put, 10 Hz |
| `csf/<team>/<robot>/util` | role utilities, the role held and the role wanted | put, 10 Hz |
| `csf/<team>/<robot>/status` | the daemon's status snapshot | queryable, and put at 1 Hz |
| `csf/<team>/<robot>/alive` | presence | liveliness token |
| `csf/<team>/referee` | the referee's decisions for this team | put, on change and at 2 Hz |

A robot writes only below its own `csf/<team>/<robot>/`, and only the holder of the referee's
credential (`REFEREE_NAME`) on the team's referee key; with authentication on, zenoh's
access control enforces that on every receiving node (see teamnet.zconfig).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Final, Literal

from teamnet.errors import InvalidName

ROOT: Final = "csf"
Topic = Literal["obs", "util", "status"]
TOPICS: Final[tuple[Topic, ...]] = ("obs", "util", "status")
ALIVE: Final = "alive"
REFEREE: Final = "referee"
# The referee's identity: its certificate's CN and its messages' `src`.
REFEREE_NAME: Final = "referee"

# A name becomes one key chunk: no wildcards, separators, selectors or verbatim chunks.
NAME_PATTERN: Final = re.compile(r"^[a-z0-9][a-z0-9_-]{0,31}$")
_NAME = NAME_PATTERN


def check_name(name: str, what: str = "name") -> str:
    if not _NAME.fullmatch(name):
        raise InvalidName(f"{what} {name!r} is not 1-32 of [a-z0-9_-] starting with [a-z0-9]")
    return name


def topic_key(team: str, robot: str, topic: Topic) -> str:
    return f"{ROOT}/{check_name(team, 'team')}/{check_name(robot, 'robot')}/{topic}"


def alive_key(team: str, robot: str) -> str:
    return f"{ROOT}/{check_name(team, 'team')}/{check_name(robot, 'robot')}/{ALIVE}"


def team_data_pattern(team: str) -> str:
    """Every robot's published topics (obs, util, status) of one team."""
    return f"{ROOT}/{check_name(team, 'team')}/*/*"


def referee_key(team: str) -> str:
    """Where the referee puts its decisions for `team` (one key per team: each team hears
    the score and the kick-off from its own side)."""
    return f"{ROOT}/{check_name(team, 'team')}/{REFEREE}"


def team_alive_pattern(team: str) -> str:
    return f"{ROOT}/{check_name(team, 'team')}/*/{ALIVE}"


def robot_prefix(team: str, robot: str) -> str:
    """Everything one robot may write (used by the access-control rules)."""
    return f"{ROOT}/{check_name(team, 'team')}/{check_name(robot, 'robot')}/**"


@dataclass(frozen=True, slots=True)
class ParsedKey:
    team: str
    robot: str
    topic: str


def parse_key(key: str) -> ParsedKey | None:
    """The parts of a team key, or None if the key is not `csf/<team>/<robot>/<topic>`."""
    parts = key.split("/")
    if len(parts) != 4 or parts[0] != ROOT:
        return None
    _, team, robot, topic = parts
    if not (_NAME.fullmatch(team) and _NAME.fullmatch(robot)):
        return None
    if topic not in TOPICS and topic != ALIVE:
        return None
    return ParsedKey(team, robot, topic)
