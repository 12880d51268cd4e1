"""The team's ball: this robot's own estimate fused with what its teammates saw themselves.

Every robot publishes only its own sighting (csfd.modeling.ball.BallTrack.own_sighting), so
what arrives here are independent estimates, each stamped with its capture time. Each
robot fuses the same way (no central process, no single point of failure):

1. **Time.** A teammate's stamp is on our clock as "received minus its age" (teamnet); the
   message's flight is not in that age, so the stamp is moved back by that teammate's
   measured one-way latency (teamnet's round-trip estimate, `Flight`), and the flight's
   spread is added to the uncertainty below; until a teammate has an estimate, by the
   stated latency (`latency_s`, an unsynchronised WLAN's). Robots' clocks are never
   compared.
2. **Prediction.** Every estimate is predicted to now along its velocity (rolling, as the
   own filter does), its covariance grown by the unknown velocity's error over its age.
3. **Consistency.** Two estimates agree when their difference passes a chi-square gate on
   the sum of their covariances. The largest group that agrees with one member wins (ties:
   the one with our own sighting if it is fresh, 0.2 s, else the most certain); the rest
   are rejected. So one robot's wrong ball is outvoted as soon as two others agree, and of
   two that disagree our fresh sighting is kept. Our own estimate unseen for longer than
   `max_age_s` is a prediction, and in a match an unseen ball has mostly been touched or
   kicked: it gives way to any teammate's fresh sighting and counts only when nobody
   sees the ball.
4. **Combination.** The winners are combined by their inverse covariances (information
   weighting; their errors are independent sensors' and poses'); the velocity with the
   same weights.

A robot that does not see the ball still knows it from its teammates; a robot that sees it
close by hardly moves from its own estimate (its covariance is small).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from csfd.model.geometry import Point
from csfd.model.world import BallEstimate
from csfd.modeling.ball import roll

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class FusionParams:
    latency_s: float = 0.03  # the bus's stated one-way latency (a WLAN, no clock sync)
    latency_sigma_s: float = 0.03  # its spread
    velocity_sigma_m_s: float = 0.3  # a reported velocity's error, grown into position by age
    rolling_decel_m_s2: float = 0.4
    gate_d2: float = 9.21  # chi-square, 2 degrees of freedom, 99 %
    max_age_s: float = 0.5  # a teammate's ball older than this (after latency) is left out
    own_fresh_s: float = 0.2  # our own sighting this young wins a tie (soccer.md 3.3)


DEFAULT_FUSION = FusionParams()


@dataclass(frozen=True, slots=True)
class Flight:
    """A teammate's message latency: its stamps are this much older than they arrive."""

    latency_s: float
    sigma_s: float


@dataclass(frozen=True, slots=True)
class Vote:
    """One robot's ball, predicted to the fusion's instant."""

    source: str
    mean: tuple[float, float]
    velocity: tuple[float, float]
    cov: tuple[float, float, float, float]  # row-major 2 x 2, m^2
    seen_s: float  # when it was sighted (our clock)


@dataclass(frozen=True, slots=True)
class FusedBall:
    """The team's ball and who it came from."""

    ball: BallEstimate
    used: tuple[str, ...]  # the sources combined (our own name first when it is one)
    rejected: tuple[str, ...]  # the sources outvoted


def vote(
    source: str,
    b: BallEstimate,
    now_s: float,
    *,
    ours: bool = False,
    params: FusionParams = DEFAULT_FUSION,
    flight: Flight | None = None,
) -> Vote:
    """`b` as a vote at `now_s`. Ours is at `now_s` already (its stamp is its last
    sighting's, csfd.modeling.ball.BallTrack.estimate); a teammate's is a sighting at its
    stamp less the message's flight (`flight`, else the stated latency), predicted to
    `now_s`."""
    if ours:
        seen, age, flight_sigma = b.stamp_s, 0.0, 0.0
    else:
        f = flight or Flight(params.latency_s, params.latency_sigma_s)
        seen = b.stamp_s - f.latency_s
        age, flight_sigma = max(0.0, now_s - seen), f.sigma_s
    x, y, vx, vy = roll(b.position.x_m, b.position.y_m, b.vx_m_s, b.vy_m_s, age,
                        params.rolling_decel_m_s2)  # fmt: skip
    # The position's error grows with the velocity's over the age, and with the flight's
    # spread times the speed.
    speed = math.hypot(b.vx_m_s, b.vy_m_s)
    grow = (params.velocity_sigma_m_s * age) ** 2 + (flight_sigma * speed) ** 2
    cxx, cxy, cyx, cyy = b.covariance_2x2
    return Vote(source, (x, y), (vx, vy), (cxx + grow, cxy, cyx, cyy + grow), seen)


def _cov(v: Vote) -> FloatArray:
    return np.array(v.cov, dtype=float).reshape(2, 2)


def agree(a: Vote, b: Vote, gate_d2: float) -> bool:
    """Whether two votes are the same ball (chi-square on the sum of their covariances;
    the 2 x 2 solve written out: every pair of votes is checked every cycle)."""
    dx, dy = a.mean[0] - b.mean[0], a.mean[1] - b.mean[1]
    s00, s01 = a.cov[0] + b.cov[0], a.cov[1] + b.cov[1]
    s10, s11 = a.cov[2] + b.cov[2], a.cov[3] + b.cov[3]
    det = s00 * s11 - s01 * s10
    d2 = (dx * (s11 * dx - s01 * dy) + dy * (s00 * dy - s10 * dx)) / det
    return d2 <= gate_d2


def combine(votes: Sequence[Vote]) -> BallEstimate:
    """The votes combined by their inverse covariances (position and velocity); stamped
    with the newest sighting among them."""
    infos = [np.linalg.inv(_cov(v)) for v in votes]
    info = sum(infos[1:], infos[0])
    cov = np.linalg.inv(info)
    mean = cov @ sum((i @ np.array(v.mean) for i, v in zip(infos, votes, strict=True)), np.zeros(2))
    vel = cov @ sum(
        (i @ np.array(v.velocity) for i, v in zip(infos, votes, strict=True)), np.zeros(2)
    )
    sigma = math.sqrt(max(float(np.linalg.eigvalsh(cov)[-1]), 0.0))
    c = (float(cov[0, 0]), float(cov[0, 1]), float(cov[1, 0]), float(cov[1, 1]))
    return BallEstimate(
        Point(float(mean[0]), float(mean[1])),
        float(vel[0]),
        float(vel[1]),
        sigma,
        max(v.seen_s for v in votes),
        c,
    )


def fuse(
    votes: Sequence[Vote], own: str | None, params: FusionParams = DEFAULT_FUSION
) -> FusedBall | None:
    """The largest group of votes that agree with one of them, combined (module docstring).
    `own`: our own vote's source name when it is a fresh sighting (it wins ties; else the
    most certain does)."""
    if not votes:
        return None

    agreeing = [[agree(v, w, params.gate_d2) for w in votes] for v in votes]

    def rank(i: int) -> tuple[int, int, float]:
        c = votes[i].cov
        return (sum(agreeing[i]), votes[i].source == own, -(c[0] + c[3]))

    best = max(range(len(votes)), key=rank)
    chosen = [w for w, same in zip(votes, agreeing[best], strict=True) if same]
    used = tuple(sorted((w.source for w in chosen), key=lambda s: (s != own, s)))
    rejected = tuple(sorted(w.source for w in votes if w not in chosen))
    return FusedBall(combine(chosen), used, rejected)


def step(
    me: str,
    own: BallEstimate | None,
    teammates_balls: Sequence[tuple[str, BallEstimate]],
    now_s: float,
    params: FusionParams = DEFAULT_FUSION,
    flights: Mapping[str, Flight] | None = None,
) -> FusedBall | None:
    """The team's ball at `now_s` from our own estimate (None: we do not know it) and the
    teammates' own sightings (stamped on our clock as received minus age), each moved back
    by its teammate's measured flight (`flights`, by name; the stated latency without)."""
    flights = flights or {}
    votes = (
        vote(name, b, now_s, params=params, flight=flights.get(name)) for name, b in teammates_balls
    )
    theirs = [v for v in votes if now_s - v.seen_s <= params.max_age_s]
    if own is None:
        return fuse(theirs, None, params)
    # Our own, unseen for longer than a teammate's may be old, is a guess: it gives way to
    # what teammates see now, and counts only when nobody sees the ball.
    age = now_s - own.stamp_s
    if age > params.max_age_s and theirs:
        return fuse(theirs, None, params)
    ours = vote(me, own, now_s, ours=True, params=params)
    return fuse([ours, *theirs], me if age <= params.own_fresh_s else None, params)
