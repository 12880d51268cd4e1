"""The paper's statistics from a role log (table 1, formation figures)."""

from __future__ import annotations

import math

from csfd.coordination.stats import RobotSample, Tick, team_stats
from csfd.model.geometry import Point
from csfd.model.roles import Role

A, S, U = Role.ACTIVE, Role.STRATEGIC, Role.SUPPORT


def log(rows: list[dict[str, Role]]) -> list[Tick]:
    targets = {A: Point(0.0, 0.0), S: Point(-3.0, 0.0), U: Point(0.0, 4.0)}
    ticks = []
    for k, row in enumerate(rows):
        samples = tuple(
            RobotSample(
                name, role, targets[role], Point(targets[role].x_m + 1.0, targets[role].y_m)
            )
            for name, role in sorted(row.items())
        )
        ticks.append(Tick(k * 0.1, samples))
    return ticks


def test_kept_not_unique_and_nobody() -> None:
    # 10 cycles: alpha and bravo swap active and support at cycle 4, with a double active
    # for two cycles (cycles 4 and 5, bravo switched before alpha did) and no support.
    rows = []
    for k in range(10):
        if k < 4:
            rows.append({"alpha": A, "bravo": U, "charlie": S})
        elif k < 6:
            rows.append({"alpha": A, "bravo": A, "charlie": S})
        else:
            rows.append({"alpha": U, "bravo": A, "charlie": S})
    st = team_stats(log(rows), 0.1, 3)
    active, support, strategic = st.role(A), st.role(U), st.role(S)
    # alpha active for 6 cycles, bravo active for 6: runs of 0.6 s.
    assert math.isclose(active.kept_mean_s, 0.6)
    assert active.runs == 2
    assert math.isclose(active.not_unique_share, 0.2)
    assert math.isclose(active.not_unique_mean_s, 0.2)
    assert active.not_unique_episodes == 1
    assert math.isclose(support.nobody_share, 0.2)
    assert support.not_unique_share == 0.0
    # charlie held strategic throughout: one run of the whole log.
    assert math.isclose(strategic.kept_mean_s, 1.0)
    assert strategic.not_unique_mean_s == 0.0
    # Everyone is 1 m from its target.
    assert math.isclose(active.distance_to_target_mean_m, 1.0)
    # Formation: targets 3, 4 and 5 m apart, measured only where every role is unique.
    assert math.isclose(st.target_spread_mean_m, 4.0)
    assert math.isclose(st.duration_s, 1.0)


def test_nobody_is_only_counted_with_all_field_players_up() -> None:
    rows = [{"alpha": A, "charlie": S}] * 5 + [{"alpha": A, "bravo": U, "charlie": S}] * 5
    st = team_stats(log(rows), 0.1, 3)
    assert st.role(U).nobody_share == 0.0
    assert math.isclose(st.full_team_share, 0.5)
