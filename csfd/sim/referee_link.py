"""The world host's referee box: the referee's decisions on each team's referee key.

The host opens one zenoh session with the referee's credential (certificate CN and user
`referee`, teamnet.keys.REFEREE_NAME) as a peer linked to every robot's listen endpoint
(and listening where the launcher says, for `csfd match --view`),
and puts each team's decision (csfd.sim.referee.referee_decision) with a RefereeSender:
at once on a change, every 0.5 s otherwise. A fast match does the same on its in-memory
bus: `RefereeBox(bus, {team name: Team}, kickoff).offer(state, now_s)`.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Collection, Mapping
from pathlib import Path

from csfd.config import Config
from csfd.errors import CsfdError
from csfd.sim.match_config import KickoffConfig, Team
from csfd.sim.referee import RefereeState, referee_decision
from csfd.sim.versus import mirrored_decision
from teamnet.bus import Bus, Clock
from teamnet.errors import TeamnetError
from teamnet.keys import REFEREE_NAME
from teamnet.referee import RefereeSender

_LOGGER = logging.getLogger(__name__)


class RefereeLinkError(CsfdError):
    """The referee's session cannot be configured (its credential files, the endpoints)."""


def _reachable(endpoint: str) -> str:
    """A listen endpoint as a node on this machine connects to it."""
    return endpoint.replace("/0.0.0.0:", "/127.0.0.1:").replace("/[::]:", "/[::1]:")


def robot_endpoints(configs: Mapping[str, Config]) -> tuple[str, ...]:
    """Every robot's listen endpoints, as a node on this machine connects to them."""
    return tuple(dict.fromkeys(_reachable(e) for c in configs.values() for e in c.teamnet.listen))


def referee_bus(
    configs: Mapping[str, Config], config_dir: Path, clock: Clock, listen: tuple[str, ...] = ()
) -> Bus:
    """The referee's zenoh bus: the team's `[teamnet]` as the robots have it, with the
    referee's identity, linked to every robot's listen endpoints, listening on `listen`
    (the view of `csfd match --view` links there: peers do not forward for each other)."""
    from teamnet.zbus import ZenohBus  # zenoh only where the referee is on zenoh
    from teamnet.zconfig import zenoh_config

    first = next(iter(configs.values()))
    cfg = dataclasses.replace(first.teamnet, listen=listen, connect=robot_endpoints(configs),
                              user="")  # fmt: skip
    try:
        zc = zenoh_config(cfg, team=first.team.name, user=REFEREE_NAME,
                          roster=first.team.members, base_dir=config_dir)  # fmt: skip
    except TeamnetError as e:
        raise RefereeLinkError(f"the referee's zenoh session: {e}") from None
    return ZenohBus(zc, clock, max_payload_bytes=cfg.max_message_bytes,
                    zenoh_threads=cfg.zenoh_threads)  # fmt: skip


class RefereeBox:
    """Each team's decision on its referee key, from the referee's state."""

    def __init__(
        self, bus: Bus, teams: Mapping[str, Team], kickoff: KickoffConfig, *,
        buses: Mapping[str, Bus] | None = None, mirrored: Collection[str] = (),
    ) -> None:  # fmt: skip
        """`teams`: team name (the key's) -> which side of the world it plays. `buses`: a
        team's own bus where it is not `bus` (csfd vs csfd: each team its own network);
        `mirrored`: the teams whose field frame is the world's turned by 180° (csfd.sim.versus),
        told their kick-off poses in it."""
        self.bus = bus
        self._kickoff = kickoff
        others = {} if buses is None else buses
        self._senders = {
            RefereeSender(others.get(name, bus), name): (side, name in mirrored)
            for name, side in teams.items()
        }

    def offer(self, state: RefereeState, now_s: float) -> None:
        """Put the decision for every team if it changed or is due again (bus open)."""
        for sender, (side, mirrored) in self._senders.items():
            decision = referee_decision(state, side, self._kickoff)
            sender.offer(mirrored_decision(decision) if mirrored else decision, now_s)

    def status(self) -> dict[str, int]:
        return {
            "sent": sum(s.sent for s in self._senders),
            "failures": sum(s.failures for s in self._senders),
        }
