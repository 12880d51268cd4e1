"""The control cycle's operator events: each change is one log line, steady states none."""

from __future__ import annotations

import logging

from csfd.model.geometry import Pose2D
from csfd.robot import STARTING, WAITING_FOR_ODOMETRY, CycleOutcome, operator_events

TARGET = Pose2D(-1.5, 0.4, 0.0)


def outcome(note: str, role: str | None = "active") -> CycleOutcome:
    return CycleOutcome(Pose2D(0, 0, 0), role, TARGET, 0, (), None, 0.0, 0.0, note)


def messages(before: CycleOutcome, after: CycleOutcome) -> list[str]:
    return [m for _, m in operator_events(before, after)]


def test_a_steady_cycle_says_nothing() -> None:
    for note in ("driving", "at target", "laser blind (0.3 s): speed limited to 0%"):
        assert operator_events(outcome(note), outcome(note)) == []


def test_a_new_role_and_an_arrival_are_one_line_each() -> None:
    assert messages(outcome("driving", "strategic"), outcome("driving", "active")) == [
        "role strategic -> active"
    ]
    assert messages(outcome("driving"), outcome("at target")) == [
        "arrived at target (-1.50, +0.40)"
    ]
    # Holding there, facing the ball: nothing more.
    assert messages(outcome("at target"), outcome("at target")) == []


def test_losing_and_regaining_the_laser_and_odometry() -> None:
    blind = "laser blind (0.15 s): speed limited to 40%"
    lost = operator_events(outcome("driving"), outcome(blind))
    assert lost == [(logging.WARNING, "laser blind: forward speed limited")]
    assert messages(outcome(blind), outcome("driving")) == ["laser back: full speed allowed"]
    no_odo = operator_events(outcome("driving"), outcome(WAITING_FOR_ODOMETRY, None))
    assert no_odo == [(logging.WARNING, "no odometry: holding still")]
    assert messages(outcome(WAITING_FOR_ODOMETRY, None), outcome("driving")) == [
        "role none -> active", "odometry back",
    ]  # fmt: skip


def test_waiting_for_the_first_odometry_at_start_is_no_warning() -> None:
    start = CycleOutcome(None, None, None, 0, (), None, 0.0, 0.0, STARTING)
    events = operator_events(start, outcome(WAITING_FOR_ODOMETRY, None))
    assert [level for level, _ in events] == [logging.INFO]


def test_a_failed_plan_is_reported_once_with_its_reason() -> None:
    failed = "no plan: NoPathFound: the target is enclosed"
    assert messages(outcome("driving"), outcome(failed)) == [f"no path: {failed}"]
    assert messages(outcome(failed), outcome(failed)) == []
    assert messages(outcome(failed), outcome("driving")) == ["planning again"]


def test_listening_to_the_team_is_no_warning() -> None:
    from csfd.robot import LISTENING

    start = outcome(WAITING_FOR_ODOMETRY, None)
    events = operator_events(start, outcome(LISTENING, None))
    assert events == [
        (logging.INFO, "odometry back"),
        (logging.INFO, "listening to the team before taking a role"),
    ]
    assert messages(outcome(LISTENING, None), outcome("driving")) == [
        "role none -> active", "heard the team: taking a role",
    ]  # fmt: skip
