"""The compiled role fields (csfd.coordination._fields) against the numpy reference in
csfd.coordination.positions: the same costs up to rounding, the same targets."""

from __future__ import annotations

import dataclasses

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from csfd.coordination.params import CoordinationConfig
from csfd.coordination.positions import (
    RoleField,
    Situation,
    role_fields,
    strategic_cost,
    support_cost,
)
from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point, Pose2D
from csfd.model.roles import FIELD_ROLES, Role

_X = st.floats(-4.5, 4.5)
_Y = st.floats(-2.5, 2.5)
_POINT = st.builds(Point, _X, _Y)


@st.composite
def situations(draw: st.DrawFn) -> Situation:
    teammates = tuple(draw(st.lists(_POINT, max_size=4)))
    opponents = tuple(draw(st.lists(_POINT, max_size=4)))
    me = Pose2D(draw(_X), draw(_Y), draw(st.floats(-3.14, 3.14)))
    # A holder is often a teammate (then left out of that role's repulsion), or me.
    candidates = [*teammates, me.point]
    holders = {
        role: draw(st.sampled_from(candidates)) for role in FIELD_ROLES if draw(st.booleans())
    }
    previous = {role: draw(_POINT) for role in FIELD_ROLES if draw(st.booleans())}
    return Situation(me, draw(_POINT), teammates, opponents, holders, previous)


def _near(got: np.ndarray, want: np.ndarray) -> bool:
    return bool(np.max(np.abs(got - want) / np.maximum(1.0, np.abs(want))) < 1e-9)


def _as_good(target: Point, f: RoleField) -> bool:
    """`target` is the reference field's least cell, or (on a tie up to rounding) as good."""
    i = int(np.argmin(np.abs(f.ys - target.y_m)))
    j = int(np.argmin(np.abs(f.xs - target.x_m)))
    least = float(np.min(f.cost))
    return bool(f.cost[i, j] - least <= 1e-9 * max(1.0, abs(least)))


def assert_same(s: Situation, cfg: CoordinationConfig, fg: FieldGeometry) -> None:
    got = role_fields(s, cfg, fg)
    want = role_fields(s, cfg, fg, reference=True)
    active = got[Role.ACTIVE]
    assert _near(active.cost, want[Role.ACTIVE].cost)
    assert _as_good(active.target, want[Role.ACTIVE])
    # The other two fields depend on the active target: held to the reference computed
    # from the kernel's (a tie in the active field may pick another cell of equal cost).
    gx, gy = np.meshgrid(active.xs, active.ys)
    for role, cost in (
        (Role.STRATEGIC, strategic_cost(gx, gy, s, active.target, cfg)),
        (Role.SUPPORT, support_cost(gx, gy, s, active.target, cfg, fg)),
    ):
        assert _near(got[role].cost, cost), role
        assert _as_good(
            got[role].target, RoleField(role, active.xs, active.ys, cost, got[role].target)
        )


@settings(max_examples=60, deadline=None)
@given(s=situations())
def test_kernels_match_the_numpy_fields(
    s: Situation, cfg: CoordinationConfig, fg: FieldGeometry
) -> None:
    assert_same(s, cfg, fg)


def test_the_capped_repulsion_and_no_persistence_match_too(
    cfg: CoordinationConfig, fg: FieldGeometry
) -> None:
    # A clearance of more than 30 lengths: inside it the repulsion's exponent is capped.
    capped = dataclasses.replace(
        cfg,
        repulsion_length_m=0.02,
        active_clearance_m=1.0,
        support_clearance_m=1.0,
        strategic_clearance_m=1.0,
        persistence_gain=0.0,
    )
    s = Situation(
        Pose2D(0.5, -1.0, 0.0),
        Point(1.0, 0.3),
        (Point(-1.0, 1.0), Point(2.0, -1.0)),
        (Point(3.0, 0.0), Point(1.0, 1.5)),
        {Role.ACTIVE: Point(0.5, -1.0)},
    )
    assert_same(s, capped, fg)
