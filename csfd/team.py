"""The daemon's side of teamnet: the node as a supervised component, and the team link that
the control cycle reads teammates from and publishes to.

The node opens its zenoh session inside its own task (so the daemon is READY without
waiting for the WLAN), and until it is open every publish is skipped and counted. A
teammate's data older than `[teamnet] stale_after_s` is absent, never current.

A newcomer (a robot starting, or rejoining after a restart) claims no role before it has
heard the team for one report period (a control cycle: every teammate reports each cycle)
after the first teammate message, or for `report_timeout_s` with nobody heard (it is then
alone): until then its utility reports go out with no role held or wanted. Alone, its
coordination would make it the active player at once, and while the link comes up its
teammates would see two active players and flap (~0.8 s after a restart, issue 17.5); by
the end of the listening period its coordination has heard the team and holds a free role.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from csfd.clock import Clock
from csfd.config import Config
from csfd.coordination.assignment import Decision
from csfd.errors import ConfigError
from csfd.model.referee import HeardReferee
from csfd.model.reports import UtilityReport
from csfd.model.world import Observation, TeammateState
from csfd.modeling.fusion import Flight
from teamnet.bus import Subscription
from teamnet.errors import TeamnetError
from teamnet.node import Teammate, TeamNode
from teamnet.referee import RefereeReader

_LOGGER = logging.getLogger(__name__)

# A teammate "has the ball" when the ball it sees is this close to its front: its radius
# plus the ball's radius plus a margin for their estimates.
HAS_BALL_MARGIN_M = 0.15
# What of each device's status goes to the team (the rest stays in `csfd status`).
_DEVICE_SUMMARY = ("state", "connected", "last_error")


class TeamComponent:
    """teamnet's TeamNode under the daemon's TaskGroup, and the control cycle's TeamLink."""

    name = "teamnet"

    def __init__(
        self,
        config: Config,
        clock: Clock,
        config_dir: Path,
        status: Callable[[], Mapping[str, Any]],
        node: TeamNode | None = None,
    ) -> None:
        """`node`: the team node to use (one on a MemoryBus in a fast match); by default
        the zenoh node of `[teamnet]`."""
        self._config = config
        self._clock = clock
        try:
            self.node = node or TeamNode.from_config(
                config.teamnet, team=config.team.name, robot=config.robot.name,
                roster=config.team.members, base_dir=config_dir, clock=clock,
            )  # fmt: skip
        except TeamnetError as e:
            raise ConfigError(str(config_dir / "team.toml"), "teamnet", str(e)) from None
        self._full_status = status
        self.node.set_status_provider(self.status_for_teammates)
        self._open = False
        self.skipped_publishes = 0
        self.withheld_claims = 0  # utility reports sent without a role while listening
        self._created_s = clock.now_s()  # listening starts here while the node opens
        # The control cycle reads teammates and utilities in the same cycle: one snapshot.
        self._cycle_view: tuple[float, Mapping[str, Teammate]] = (-1.0, {})
        # The referee's decisions on `csf/<team>/referee` (docs/match.md, the referee).
        self.referee = RefereeReader(config.team.name, config.teamnet.max_message_bytes)
        self._referee_sub: Subscription | None = None

    def status_for_teammates(self) -> Mapping[str, Any]:
        """The daemon's status as the team hears it (the periodic status message): every
        part but the devices' details, of which only each device's state goes out. The whole
        snapshot is larger than the robots' message limit (4.7 kB against 4096 bytes with
        six devices), and every teammate dropped it as oversized; `csfd status` on the robot
        still shows it all."""
        snapshot = dict(self._full_status())
        devices = snapshot.get("devices")
        if isinstance(devices, Mapping):
            snapshot["devices"] = {
                name: {k: d[k] for k in _DEVICE_SUMMARY if k in d}
                for name, d in devices.items()
                if isinstance(d, Mapping)
            }
        return snapshot

    async def run(self) -> None:
        async with self.node:
            self._referee_sub = self.node.subscribe(self.referee.key)
            self._open = True
            try:
                await self.node.run()
            finally:
                self._open = False
                self._referee_sub = None

    def status(self) -> dict[str, Any]:
        counters = {"skipped_publishes": self.skipped_publishes,
                    "withheld_claims": self.withheld_claims}  # fmt: skip
        if not self._open:
            return {"state": "opening", **counters}
        referee = self.referee.status(self._clock.now_s())
        return {"state": "open", **counters, **self.node.status(), "referee": referee}

    def present(self) -> frozenset[str]:
        """Teammates whose presence token is alive (zenoh liveliness, within its lease)."""
        return self.node.present() if self._open else frozenset()

    def heard_referee(self, now_s: float) -> HeardReferee | None:
        """The referee's latest decision for our team and its age (None: never heard)."""
        if self._referee_sub is not None:
            for key, payload, rx_s in self._referee_sub.take():
                self.referee.receive(key, payload, rx_s)
        return self.referee.latest(now_s)

    def may_claim(self, now_s: float) -> bool:
        """Whether this robot has heard its team long enough to claim a role (see the
        module's docstring)."""
        heard = self.node.heard_team_since_s() if self._open else None
        if heard is not None:
            return now_s - heard >= self._config.loop.period_s
        # Nobody heard: alone after a report timeout (counted from the node's opening, or
        # from our start while it opens: a WLAN that never comes up must not bench us).
        opened = self.node.opened_s
        start = opened if self._open and opened is not None else self._created_s
        return now_s - start >= self._config.coordination.report_timeout_s

    # -- TeamLink ----------------------------------------------------------------------------

    def _mates(self, now_s: float) -> Mapping[str, Teammate]:
        stamp, mates = self._cycle_view
        if stamp != now_s:
            mates = self.node.teammates()
            self._cycle_view = (now_s, mates)
        return mates

    def teammates(self, now_s: float) -> Sequence[tuple[TeammateState, Observation]]:
        if not self._open:
            return ()
        field = self._config.field
        reach = field.robot_radius_m + field.ball_radius_m + HAS_BALL_MARGIN_M
        out = []
        for mate in self._mates(now_s).values():
            obs = mate.observation
            if obs is None:
                continue
            role = mate.util.role_held if mate.util is not None else None
            ball = obs.ball
            has_ball = ball is not None and obs.pose.pose.point.distance_to(ball.position) < reach
            out.append((TeammateState(mate.name, obs.pose, role, has_ball, obs.stamp_s), obs))
        return out

    def flights(self, now_s: float) -> Mapping[str, Flight]:
        if not self._open:
            return {}
        return {
            m.name: Flight(m.link.latency.data_delay_s, m.link.latency.sigma_s)
            for m in self._mates(now_s).values()
            if m.link.latency is not None
        }

    def utility_reports(self, now_s: float) -> Mapping[str, UtilityReport]:
        if not self._open:
            return {}
        # A received report is stamped on our clock at its arrival.
        return {m.name: m.util for m in self._mates(now_s).values() if m.util is not None}

    def publish(self, observation: Observation, decision: Decision | None) -> None:
        if not self._open:
            self.skipped_publishes += 1
            return
        self.node.publish_observation(observation)
        if decision is not None:
            report = decision.report
            if not self.may_claim(observation.stamp_s):
                self.withheld_claims += 1
                report = dataclasses.replace(report, role_held=None, role_wanted=None)
            self.node.publish_utilities(report)
