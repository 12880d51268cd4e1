"""The multi-robot simulation: a short match with a drop-out, on simulated time."""

from __future__ import annotations

from csfd.coordination.params import CoordinationConfig
from csfd.coordination.simulation import Dropout, SimParams, simulate
from csfd.coordination.stats import team_stats
from csfd.model.field import FieldGeometry
from csfd.model.roles import FIELD_ROLES, Role


def test_match_with_dropouts(cfg: CoordinationConfig, fg: FieldGeometry) -> None:
    drops = (
        Dropout("alpha", 10.0, 15.0),
        Dropout("bravo", 25.0, 30.0),
        Dropout("charlie", 40.0, 45.0),
    )
    res = simulate(SimParams(duration_s=60.0, seed=5, dropouts=drops, loss=0.1), cfg, fg)
    assert len(res.ticks) == 600
    st = team_stats(res.ticks, res.period_s, 3)
    assert st.role(Role.GOALKEEPER).kept_mean_s == 60.0
    for role in FIELD_ROLES:
        r = st.role(role)
        assert r.not_unique_share < 0.05
        assert r.nobody_share < 0.05
    needed = sorted(cfg.role_priority[:2])
    for d, taken in zip(drops, res.takeovers, strict=True):
        down = [t for t in res.ticks if d.start_s <= t.t_s < d.end_s]
        # Off the field while dropped, and back afterwards.
        assert all(d.robot not in {s.robot for s in t.robots} for t in down)
        # A second after the drop, the two left hold active and strategic (the priority list).
        for t in down[10:]:
            assert sorted(s.role for s in t.robots if s.role in FIELD_ROLES) == needed
        assert taken.robot == d.robot
        if taken.needed:
            assert taken.after_s is not None
            assert taken.after_s <= 1.0
    # The robots came back and the three roles are unique again.
    last = res.ticks[-1]
    assert sorted(s.role for s in last.robots if s.role in FIELD_ROLES) == sorted(FIELD_ROLES)
    assert any(t.needed for t in res.takeovers)


def test_same_seed_same_match(cfg: CoordinationConfig, fg: FieldGeometry) -> None:
    a = simulate(SimParams(duration_s=5.0, seed=2), cfg, fg)
    b = simulate(SimParams(duration_s=5.0, seed=2), cfg, fg)
    c = simulate(SimParams(duration_s=5.0, seed=3), cfg, fg)
    assert a == b
    assert a != c
