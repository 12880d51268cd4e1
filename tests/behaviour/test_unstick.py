"""Unstick's stall watch and escape (csfd.behaviour.unstick), and its place in the action
selection: any role, before the role's own choice."""

from __future__ import annotations

import math

import pytest

from csfd.behaviour import selection, unstick
from csfd.behaviour.selection import SelectionState
from csfd.behaviour.unstick import StallReading, StuckWatch
from csfd.model.geometry import Point, Pose2D
from csfd.model.roles import Role
from csfd.model.skill import MotionKind, SkillName, SkillStatus
from tests.behaviour.world_models import CONFIG, CTX, FIELD, NOW_S, world

P = CONFIG.unstick
PERIOD_S = 0.1
AT_WALL = Pose2D(1.0, FIELD.half_width_m - 0.26, math.pi / 2)  # facing the +y wall


def run(readings: list[StallReading | None], pose: Pose2D = AT_WALL) -> list[StuckWatch]:
    wm = world(pose)
    watch, out = StuckWatch(), []
    for i, r in enumerate(readings):
        watch = unstick.observe(watch, r, wm, True, NOW_S + i * PERIOD_S, P)
        out.append(watch)
    return out


def cycles(seconds: float) -> int:
    return round(seconds / PERIOD_S)


def test_a_stall_over_the_whole_window_starts_an_escape_backwards() -> None:
    watches = run([StallReading(True, 0.8)] * (cycles(P.window_s) + 1))
    starts = [i for i, w in enumerate(watches) if w.escape_since_s > -math.inf]
    assert starts  # stuck
    assert starts[0] >= cycles(P.window_s) * unstick.FULL_WINDOW_SHARE  # not at the first stall
    w = watches[-1]
    assert w.back_sign == -1.0  # it pushed forwards: off backwards
    assert unstick.escaping(w, P, NOW_S + len(watches) * PERIOD_S)


def test_pushing_backwards_into_something_escapes_forwards() -> None:
    w = run([StallReading(True, -0.3)] * (cycles(P.window_s) + 1))[-1]
    assert w.back_sign == 1.0


def test_pinned_while_turning_on_the_spot_escapes_backwards() -> None:
    """With the ball against an opponent the robot cannot turn either (a fast match: bravo's
    TurnAwayBall stalled 10 s at 1.3 rad/s until the referee dropped the ball)."""
    w = run([StallReading(True, 0.0, 1.3)] * (cycles(P.window_s) + 1))[-1]
    assert w.escape_since_s > -math.inf
    assert w.back_sign == -1.0


@pytest.mark.parametrize(
    "readings",
    [
        [None] * 30,  # no stall flags known
        [StallReading(False, 0.8)] * 30,  # driving freely
        [StallReading(True, 0.0)] * 30,  # flagged, but not commanded to move
        # Stalled now and then (a bump), below the share.
        [StallReading(i % 3 == 0, 0.8) for i in range(30)],
    ],
)
def test_no_escape_without_a_sustained_stall_under_a_command(
    readings: list[StallReading | None],
) -> None:
    assert all(w.escape_since_s == -math.inf for w in run(readings))


def test_after_an_escape_a_cool_down_passes_before_a_new_stall_counts() -> None:
    n = cycles(P.window_s) + 1
    escape_and_cool = cycles(P.back_s + P.turn_s + P.cool_down_s)
    watches = run([StallReading(True, 0.8)] * (n + escape_and_cool + n + 2))
    starts = sorted({w.escape_since_s for w in watches if w.escape_since_s > -math.inf})
    assert len(starts) == 2
    assert starts[1] - starts[0] >= P.back_s + P.turn_s + P.cool_down_s + P.window_s * 0.9
    assert watches[-1].attempts == 2


def test_the_escape_backs_off_then_turns_towards_the_field_centre_then_ends() -> None:
    wm = world(AT_WALL)
    w = StuckWatch((), NOW_S, -1.0, unstick.turn_sign(wm, 1, trusted=True), 1)
    back = unstick.step(wm, w, P, NOW_S + 0.1)
    assert back.skill is SkillName.UNSTICK
    assert back.command.kind is MotionKind.DIRECT
    assert back.command.v_m_s == pytest.approx(-P.back_m_s)
    turn = unstick.step(wm, w, P, NOW_S + P.back_s + 0.1)
    assert turn.command.v_m_s == 0.0
    # Facing +y at x = 1: the centre lies to its left (counter-clockwise).
    assert turn.command.omega_rad_s == pytest.approx(P.turn_rad_s)
    done = unstick.step(wm, w, P, NOW_S + P.back_s + P.turn_s)
    assert done.status is SkillStatus.SUCCEEDED


def test_a_robot_not_localized_turns_left_and_right_by_turns() -> None:
    wm = world(AT_WALL)
    assert unstick.turn_sign(wm, 1, trusted=False) == -unstick.turn_sign(wm, 2, trusted=False)


def test_an_old_or_missing_sip_gives_no_reading() -> None:
    assert unstick.reading(None, NOW_S, NOW_S, 0.5) is None
    assert unstick.reading(True, NOW_S - unstick.STALL_MAX_AGE_S - 0.01, NOW_S, 0.5) is None
    assert unstick.reading(True, math.nan, NOW_S, 0.5) is None
    assert unstick.reading(True, NOW_S - 0.05, NOW_S, 0.5, 0.1) == StallReading(True, 0.5, 0.1)


@pytest.mark.parametrize("role", [Role.GOALKEEPER, Role.ACTIVE, Role.STRATEGIC, Role.SUPPORT])
def test_every_role_runs_unstick_first_when_stuck_and_its_own_choice_after(role: Role) -> None:
    wm = world(AT_WALL, Point(0.0, 0.0))
    state = SelectionState()
    chosen = []
    stuck_for = cycles(P.window_s) + 1
    total = stuck_for + cycles(P.back_s + P.turn_s) + 2
    for i in range(total):
        reading = StallReading(i < stuck_for, 0.8)
        choice, state = selection.step(
            wm, role, AT_WALL, CTX, CONFIG, state, NOW_S + i * PERIOD_S, reading
        )
        chosen.append(choice.skill)
    assert SkillName.UNSTICK not in chosen[: stuck_for - 2]
    assert SkillName.UNSTICK in chosen
    assert chosen[-1] is not SkillName.UNSTICK  # the escape ended: the role plays again
