"""A whole match in-process: determinism, statistics from ground truth, the config, the bench."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import sys
from pathlib import Path

import pytest

from csfd.errors import ConfigError
from csfd.model.geometry import Point, Pose2D
from csfd.sim.match import bench_world_step, placeholder_policy, run_match
from csfd.sim.match_config import Team, load_match_config
from csfd.sim.opponents import Command
from csfd.sim.physics import BallTouch, Kick
from csfd.sim.referee import EventKind, Phase, RefereeEvent, RefereeState, start_match
from csfd.sim.stats import MatchStats, stats_step
from csfd.sim.world import Body, WorldSnapshot
from tests import processes
from tests.conftest import ETC, REPO
from tests.sim.common import BR, FIELD, MATCH, R

ZONAL = placeholder_policy(MATCH, FIELD, "zonal")
CENTRE = Point(0.0, 0.0)


def test_the_same_seed_plays_the_same_match() -> None:
    a = run_match(MATCH, FIELD, ZONAL, 60.0, seed=5, opponents="zonal", trace_every=5)
    b = run_match(MATCH, FIELD, ZONAL, 60.0, seed=5, opponents="zonal", trace_every=5)
    assert a.finished
    assert a.trace == b.trace
    assert a.referee.events == b.referee.events
    assert {k: v for k, v in a.summary().items() if k not in ("wall_s", "speedup")} == {
        k: v for k, v in b.summary().items() if k not in ("wall_s", "speedup")
    }
    # The ball travelled: this was a match, not robots standing still.
    xs = [s.ball.x_m for s in a.trace]
    assert max(xs) - min(xs) > 2.0
    other = run_match(MATCH, FIELD, ZONAL, 60.0, seed=6, opponents="zonal", trace_every=5)
    assert other.trace != a.trace  # the seed matters (coin toss, reaction delays, noise)


def test_a_match_reports_the_issue_summary() -> None:
    result = run_match(MATCH, FIELD, ZONAL, 40.0, seed=2, opponents="swarm")
    s = json.loads(json.dumps(result.summary()))  # plain JSON data
    assert s["duration_s"] == pytest.approx(40.0, abs=0.11)
    assert result.world_s > 40.0  # pauses: kick-offs, half time, goals
    assert 0.0 <= s["possession_share"] <= 1.0
    assert s["score"] == {"us": result.referee.score.us, "them": result.referee.score.them}
    assert set(s["shots"]) == set(s["shots_on_target"]) == {"us", "them"}
    assert all(s["shots_on_target"][t] <= s["shots"][t] for t in ("us", "them"))
    assert len(s["goals"]) == result.referee.score.us + result.referee.score.them
    assert s["seed"] == 2


# -- statistics, from scripted snapshots -------------------------------------------------------


def snapshot(t: float, ball: Point, v: Point, touching: tuple[str, ...] = ()) -> WorldSnapshot:
    robots = (
        Body("us-2", Pose2D(-1.0, 0.0, 0.0), R, "us"),
        Body("them-2", Pose2D(2, 1, 0), R, "them"),
    )
    return WorldSnapshot(robots, ball, BR, t, v, touching)


def playing(played_s: float) -> RefereeState:
    """A referee state in play, `played_s` into the match."""
    s = start_match(Team.US)
    return dataclasses.replace(s, phase=Phase.PLAYING, played_s=played_s, new_events=())


def step(
    st: MatchStats,
    t: float,
    v: Point,
    touch: BallTouch | Kick | None = None,
    *,
    ball: Point = CENTRE,
    played_s: float | None = None,
) -> MatchStats:
    """One control cycle at `t`: the ball at `ball` moving at `v`, touched by `touch` (and
    still in contact with it) or free."""
    touching = () if touch is None else (touch.robot,)
    events = [] if touch is None else [touch]
    referee = playing(t if played_s is None else played_s)
    return stats_step(st, snapshot(t, ball, v, touching), events, referee, FIELD, MATCH.stats)


def shot(st: MatchStats, t: float, v: Point, robot: str = "us-2") -> MatchStats:
    """A touch by `robot`, after which the ball leaves it at `v`."""
    st = step(st, t, v, BallTouch(t, robot, robot.split("-")[0]))
    return step(st, t + 0.1, v)


def test_a_kick_at_the_goal_is_a_shot_on_target_and_a_wide_one_is_not() -> None:
    st = step(MatchStats(), 1.0, Point(4.0, 0.0), Kick(1.0, "us-2", "us", hit=True))
    assert st.shots == ()  # still on the robot: judged when it leaves
    st = step(st, 1.1, Point(3.9, 0.3), ball=Point(-0.2, 0.0))
    assert [(s.team, s.robot, s.on_target) for s in st.shots] == [(Team.US, "us-2", True)]
    st = shot(st, 2.0, Point(3.0, 0.9))  # wide of the post, but toward the mouth
    assert [s.on_target for s in st.shots] == [True, False]
    # Slow, back toward our own goal, or far wide of theirs: no shot of ours.
    for v in (Point(0.9, 0.0), Point(-3.0, 0.0), Point(1.0, 3.0)):
        assert shot(st, 3.0, v).shots == st.shots, v
    assert st.shot_count(Team.US) == 2
    assert st.shot_count(Team.US, on_target=True) == 1
    assert st.shot_count(Team.THEM) == 0
    # Their kick toward our goal (they attack -x) is their shot.
    assert shot(st, 4.0, Point(-3.0, 0.0), "them-2").shot_count(Team.THEM, on_target=True) == 1


def test_possession_is_playing_time_since_the_last_touch() -> None:
    st = step(MatchStats(), 1.0, Point(0.0, 0.0))
    st = step(st, 2.0, Point(0.0, 0.0), BallTouch(1.5, "us-2", "us"), played_s=4.0)
    st = step(st, 3.0, Point(0.0, 0.0), BallTouch(2.5, "them-2", "them"), played_s=5.0)
    assert st.possession_s.us == pytest.approx(3.0)
    assert st.possession_s.them == pytest.approx(1.0)
    assert st.possession_share(Team.US) == pytest.approx(3.0 / 5.0)  # the first second: nobody's


def test_goals_name_the_last_toucher_and_own_goals() -> None:
    pushing = run_match(
        MATCH,
        FIELD,
        lambda s, r: {"us-2": Command(0.8, 0.0)},
        20.0,
        seed=1,
        opponents="none",
        first_kickoff=Team.US,
    )
    goal = pushing.stats.goals[0]
    assert (goal.team, goal.scorer, goal.own_goal) == (Team.US, "us-2", False)
    assert pushing.stats.shot_count(Team.US) == 0  # pushed in at 0.8 m/s: a goal, but no shot


def referee_says(t: float, kind: EventKind, team: Team | None = None) -> RefereeState:
    event = RefereeEvent(t, kind, team, Point(0.0, 0.0))
    return dataclasses.replace(playing(t), phase=Phase.GOAL, new_events=(event,))


def goal_after(*touches: BallTouch | EventKind) -> tuple[str | None, bool]:
    """Scorer and own-goal flag of a goal for us after these touches (and restarts)."""
    st = MatchStats()
    for i, touch in enumerate(touches):
        if isinstance(touch, EventKind):
            referee = referee_says(float(i), touch, Team.US)
            st = stats_step(st, snapshot(i, CENTRE, CENTRE), [], referee, FIELD, MATCH.stats)
        else:
            st = step(st, float(i), Point(2.0, 0.0), touch)
    scored = referee_says(len(touches), EventKind.GOAL, Team.US)
    st = stats_step(st, snapshot(9, Point(4.7, 0), CENTRE), [], scored, FIELD, MATCH.stats)
    return st.goals[0].scorer, st.goals[0].own_goal


def test_a_parried_shot_is_the_shooters_goal_and_a_defenders_touch_alone_an_own_goal() -> None:
    us3, them1, them2 = (BallTouch(0, n, n.split("-")[0]) for n in ("us-3", "them-1", "them-2"))
    assert goal_after(us3, them1) == ("us-3", False)  # the keeper parried it in
    assert goal_after(them2) == ("them-2", True)
    assert goal_after(us3, EventKind.DROPPED_BALL, them2) == ("them-2", True)  # a fresh start


# -- config ------------------------------------------------------------------------------------


def test_the_match_config_names_the_file_and_key_of_a_bad_value(tmp_path: Path) -> None:
    text = (ETC / "match.toml").read_text()
    (tmp_path / "match.toml").write_text(
        text.replace("rolling_decel_m_s2 = 0.4", "rolling_decel_m_s2 = -1.0")
    )
    with pytest.raises(ConfigError) as e:
        load_match_config(tmp_path)
    assert e.value.key == "physics.ball.rolling_decel_m_s2"
    assert e.value.file.endswith("match.toml")
    with pytest.raises(ConfigError, match="match.toml: no such file"):
        load_match_config(tmp_path / "nowhere")
    with pytest.raises(ConfigError, match="opponents.nobody"):
        MATCH.preset("nobody")


# -- the benchmark function ----------------------------------------------------------------------


def test_the_world_step_bench_measures_eight_robots_against_an_empty_world() -> None:
    bench = bench_world_step(MATCH, FIELD, steps=20)
    assert bench.robots == 8
    assert bench.substeps_per_step == 10
    assert bench.median_us > 0.0
    assert bench.baseline_median_us > 0.0
    assert math.isfinite(bench.ratio)


# -- determinism across processes ----------------------------------------------------------------

# A bound against a hung child (the match itself takes a few seconds).
MATCH_PROCESS_BOUND_S = 300.0
_PLAY_ONE = """
import hashlib, json
from tests.sim.common import FIELD, MATCH
from csfd.sim.match import placeholder_policy, run_match
r = run_match(MATCH, FIELD, placeholder_policy(MATCH, FIELD, "zonal"), 30.0, seed=5,
              opponents="reactive", trace_every=1)
s = r.summary()
del s["wall_s"], s["speedup"]
s["trace"] = hashlib.sha256(repr(r.trace).encode()).hexdigest()
s["events"] = hashlib.sha256(repr(r.referee.events).encode()).hexdigest()
print(json.dumps(s, sort_keys=True))
"""


def test_two_processes_play_the_same_match_for_one_seed() -> None:
    outs = []
    for hash_seed in ("1", "2"):  # Python's own hashing differs between the two
        env = {**os.environ, "PYTHONHASHSEED": hash_seed}
        done = processes.run(
            [sys.executable, "-c", _PLAY_ONE], timeout_s=MATCH_PROCESS_BOUND_S, cwd=REPO, env=env
        )
        assert done.returncode == 0, done.stderr
        outs.append(json.loads(done.stdout.strip().splitlines()[-1]))
    assert outs[0] == outs[1]
    assert outs[0]["duration_s"] == pytest.approx(30.0, abs=0.11)
