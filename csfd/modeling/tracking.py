"""The other players: multi-object tracking over the laser's obstacles, ours and the team's.

One constant-velocity Kalman filter per track. Each batch of detections (one robot's one
scan: our own this cycle, or a teammate's newest report) is associated with the tracks by
global nearest neighbour on the Mahalanobis distance (the Hungarian algorithm,
`scipy.optimize.linear_sum_assignment`), pairs beyond the chi-square gate left apart. A
detection that no track takes starts a tentative track; a tentative track is confirmed by
its second hit within `birth_window_s` (about 3 cycles) and dropped otherwise; any track
dies after `death_s` without a hit. A speed above `max_speed_m_s` is a glitch (clipped).

Identity: a track within the gate (or `teammate_match_m`) of a team member's own reported
pose is that member (our own pose included: a teammate's laser sees us); the rest are
opponents. docs/reference/soccer.md 2.3 has the values' sources.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.optimize import linear_sum_assignment

from csfd.model.geometry import Point
from csfd.model.world import ObstacleEstimate, PoseEstimate
from csfd.modeling._tracking_kernels import cv_predict, position_update
from csfd.modeling.ball import constant_velocity

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class TrackingParams:
    accel_sigma_m_s2: float = 1.5
    gate_d2: float = 9.21  # chi-square, 2 degrees of freedom, 99 %
    birth_hits: int = 2
    birth_window_s: float = 0.3  # 3 cycles
    death_s: float = 1.0
    max_speed_m_s: float = 5.0
    initial_speed_sigma_m_s: float = 1.0
    teammate_match_m: float = 0.5
    # Two tracks closer than this are one player (robots are 0.5 m across).
    same_player_m: float = 0.35
    # A detection's sigma is at least this (the laser sees a body's near face).
    min_sigma_m: float = 0.05
    # A report's age grows its sigma by this speed times the age (a player moves meanwhile).
    report_speed_m_s: float = 1.0


DEFAULT_TRACKING = TrackingParams()


@dataclass(frozen=True, slots=True, eq=False)
class Track:
    """One tracked player: (x, y, vx, vy) and covariance at `stamp_s`."""

    ident: int
    mean: FloatArray
    cov: FloatArray
    stamp_s: float
    radius_m: float
    hits: int
    born_s: float
    last_hit_s: float
    sources: frozenset[str] = frozenset()  # the robots whose detections it took

    @property
    def position(self) -> Point:
        return Point(float(self.mean[0]), float(self.mean[1]))


@dataclass(frozen=True, slots=True)
class Tracks:
    """The tracker's memory between cycles."""

    tracks: tuple[Track, ...] = ()
    next_ident: int = 1
    # (source, stamp of its newest batch taken): a report is taken once, however often read.
    taken: tuple[tuple[str, float], ...] = ()


def cv_predict_reference(
    mean: FloatArray, cov: FloatArray, dt_s: float, accel_sigma_m_s2: float
) -> tuple[FloatArray, FloatArray]:
    """The constant-velocity prediction in numpy: the readable version of the compiled
    `_tracking_kernels.cv_predict` the tracker runs (the tests hold that one to this)."""
    fm, q = constant_velocity(dt_s, accel_sigma_m_s2)
    return fm @ mean, fm @ cov @ fm.T + q


def _predict(t: Track, now_s: float, params: TrackingParams) -> Track:
    dt = now_s - t.stamp_s
    if dt <= 0.0:
        return t
    mean, cov = cv_predict(t.mean, t.cov, dt, params.accel_sigma_m_s2)
    return Track(t.ident, mean, cov, now_s, t.radius_m, t.hits, t.born_s, t.last_hit_s,
                 t.sources)  # fmt: skip


def _r(d: ObstacleEstimate, params: TrackingParams) -> FloatArray:
    return np.eye(2) * max(d.sigma_m, params.min_sigma_m) ** 2


def mahalanobis(
    tracks: Sequence[Track], detections: Sequence[ObstacleEstimate], params: TrackingParams
) -> FloatArray:
    """The squared Mahalanobis distance of every detection from every track's position
    (tracks x detections), on the sum of the track's and the detection's covariance; the
    2 x 2 inverse written out, in one pass over the arrays."""
    p = np.array([t.cov[:2, :2] for t in tracks])
    m = np.array([t.mean[:2] for t in tracks])
    z = np.array([[d.position.x_m, d.position.y_m] for d in detections])
    r = np.array([max(d.sigma_m, params.min_sigma_m) ** 2 for d in detections])
    a = p[:, 0, 0][:, None] + r[None, :]
    b = p[:, 0, 1][:, None]
    c = p[:, 1, 1][:, None] + r[None, :]
    dx = z[None, :, 0] - m[:, None, 0]
    dy = z[None, :, 1] - m[:, None, 1]
    d2: FloatArray = (c * dx * dx - 2.0 * b * dx * dy + a * dy * dy) / (a * c - b * b)
    return d2


def position_update_reference(
    mean: FloatArray, cov: FloatArray, z_x: float, z_y: float, r2: float, max_speed_m_s: float
) -> tuple[FloatArray, FloatArray]:
    """One position measurement (Joseph form; the 2 x 2 inverse written out) in numpy: the
    readable version of the compiled `_tracking_kernels.position_update` the tracker runs."""
    a, b, c = cov[0, 0] + r2, cov[0, 1], cov[1, 1] + r2
    det = a * c - b * b
    s_inv = np.array([[c, -b], [-b, a]]) / det
    k = cov[:, :2] @ s_inv  # P H^T S^-1
    nu = np.array([z_x - mean[0], z_y - mean[1]])
    new_mean = mean + k @ nu
    a_m = np.eye(4)
    a_m[:, :2] -= k
    new_cov = a_m @ cov @ a_m.T + r2 * (k @ k.T)
    speed = math.hypot(new_mean[2], new_mean[3])
    if speed > max_speed_m_s:
        new_mean[2:] *= max_speed_m_s / speed
    return new_mean, new_cov


def _update(
    t: Track, d: ObstacleEstimate, now_s: float, params: TrackingParams, source: str
) -> Track:
    """The track after one detection."""
    r2 = max(d.sigma_m, params.min_sigma_m) ** 2
    mean, cov = position_update(
        t.mean, t.cov, d.position.x_m, d.position.y_m, r2, params.max_speed_m_s
    )
    return Track(t.ident, mean, cov, t.stamp_s, d.radius_m, t.hits + 1, t.born_s, now_s,
                 t.sources | {source})  # fmt: skip


def _birth(
    ident: int, d: ObstacleEstimate, now_s: float, params: TrackingParams, source: str
) -> Track:
    cov = np.zeros((4, 4))
    cov[:2, :2] = _r(d, params)
    cov[2, 2] = cov[3, 3] = params.initial_speed_sigma_m_s**2
    mean = np.array([d.position.x_m, d.position.y_m, 0.0, 0.0])
    return Track(ident, mean, cov, now_s, d.radius_m, 1, now_s, now_s, frozenset({source}))


def associate(
    tracks: Sequence[Track], detections: Sequence[ObstacleEstimate], params: TrackingParams
) -> list[tuple[int, int]]:
    """(track index, detection index) pairs: the assignment of least total Mahalanobis
    distance, pairs beyond the gate left out."""
    if not tracks or not detections:
        return []
    cost = mahalanobis(tracks, detections, params)
    # Pairs beyond the gate must never be chosen over leaving both apart.
    big = params.gate_d2 * 1e3
    rows, cols = linear_sum_assignment(np.where(cost <= params.gate_d2, cost, big))
    return [
        (int(i), int(j)) for i, j in zip(rows, cols, strict=True) if cost[i, j] <= params.gate_d2
    ]


def update(
    state: Tracks,
    detections: Sequence[ObstacleEstimate],
    now_s: float,
    params: TrackingParams = DEFAULT_TRACKING,
    source: str = "",
) -> Tracks:
    """The tracks after one robot's (`source`'s) batch of detections at `now_s`."""
    tracks = [_predict(t, now_s, params) for t in state.tracks]
    pairs = associate(tracks, detections, params)
    taken = {j for _, j in pairs}
    for i, j in pairs:
        tracks[i] = _update(tracks[i], detections[j], now_s, params, source)
    ident = state.next_ident
    for j, d in enumerate(detections):
        if j not in taken:
            tracks.append(_birth(ident, d, now_s, params, source))
            ident += 1
    return Tracks(tuple(tracks), ident, state.taken)


def prune(state: Tracks, now_s: float, params: TrackingParams = DEFAULT_TRACKING) -> Tracks:
    """Drop tentative tracks not confirmed in their window, tracks without a hit for
    `death_s`, and the younger of two tracks closer than `same_player_m` (two robots'
    reports of one player that the gate kept apart: players cannot overlap)."""
    alive = [
        t
        for t in state.tracks
        if now_s - t.last_hit_s <= params.death_s
        and (t.hits >= params.birth_hits or now_s - t.born_s <= params.birth_window_s)
    ]
    alive.sort(key=lambda t: (-t.hits, t.ident))  # the surest first
    kept: list[Track] = []
    at: list[tuple[float, float]] = []  # the kept tracks' positions (a dozen: plain floats)
    for t in alive:
        x, y = float(t.mean[0]), float(t.mean[1])
        if any(math.hypot(kx - x, ky - y) < params.same_player_m for kx, ky in at):
            continue
        at.append((x, y))
        kept.append(t)
    kept.sort(key=lambda t: t.ident)
    return Tracks(tuple(kept), state.next_ident, state.taken)


def _sigma(cov: FloatArray) -> float:
    """The larger axis of a 2 x 2 covariance's 1-sigma ellipse (closed form)."""
    a, b, c = float(cov[0, 0]), float(cov[0, 1]), float(cov[1, 1])
    return math.sqrt(max(0.5 * (a + c) + math.hypot(0.5 * (a - c), b), 0.0))


def labelled(
    state: Tracks,
    members: Sequence[tuple[str, PoseEstimate]],
    now_s: float,
    params: TrackingParams = DEFAULT_TRACKING,
    min_sources: int = 1,
) -> tuple[ObstacleEstimate, ...]:
    """The confirmed tracks at `now_s` (seen by at least `min_sources` robots), each near a
    team member's own pose (within the gate or `teammate_match_m`) tagged with that
    member's name (the nearest), the rest opponents (`teammate` None)."""
    return tuple(
        o for o, n in labelled_with_sources(state, members, now_s, params) if n >= min_sources
    )


def labelled_with_sources(
    state: Tracks,
    members: Sequence[tuple[str, PoseEstimate]],
    now_s: float,
    params: TrackingParams = DEFAULT_TRACKING,
) -> tuple[tuple[ObstacleEstimate, int], ...]:
    """Every confirmed track labelled as `labelled` does, with the number of robots that saw
    it: a track's label depends on it and the members alone, so one call serves every
    `min_sources` (the world model asks for 1 and 2 each cycle)."""
    tracks = [_predict(t, now_s, params) for t in state.tracks if t.hits >= params.birth_hits]
    if not tracks:
        return ()
    names = [m for m, _ in members]
    near = np.zeros((len(tracks), 0), dtype=bool)
    dist = np.zeros((len(tracks), 0))
    if members:
        poses = [ObstacleEstimate(p.pose.point, 0.0, p.sigma_xy_m, now_s) for _, p in members]
        d2 = mahalanobis(tracks, poses, params)
        at = np.array([[t.mean[0], t.mean[1]] for t in tracks])
        xy = np.array([[p.position.x_m, p.position.y_m] for p in poses])
        dist = np.hypot(at[:, None, 0] - xy[None, :, 0], at[:, None, 1] - xy[None, :, 1])
        near = (dist < params.teammate_match_m) | (d2 <= params.gate_d2)
    out = []
    for i, t in enumerate(tracks):
        name = None
        if near.shape[1] and near[i].any():
            name = names[int(np.argmin(np.where(near[i], dist[i], np.inf)))]
        seen = ObstacleEstimate(t.position, t.radius_m, _sigma(t.cov), now_s, name)
        out.append((seen, len(t.sources)))
    return tuple(out)


def aged(
    d: ObstacleEstimate, now_s: float, params: TrackingParams = DEFAULT_TRACKING
) -> ObstacleEstimate:
    """A detection taken at `now_s` although made at its stamp: its sigma grown by what a
    player can move meanwhile."""
    age = max(0.0, now_s - d.stamp_s)
    sigma = math.hypot(d.sigma_m, params.report_speed_m_s * age)
    return ObstacleEstimate(d.position, d.radius_m, sigma, d.stamp_s, d.teammate)


def track(
    state: Tracks,
    batches: Sequence[tuple[str, Sequence[ObstacleEstimate]]],
    now_s: float,
    params: TrackingParams = DEFAULT_TRACKING,
) -> Tracks:
    """The tracks after one cycle: each source's batch (our scan's detections, each
    teammate's report; a batch already taken is skipped) in turn, then pruning."""
    taken = dict(state.taken)
    for source, batch in batches:
        newest = max((d.stamp_s for d in batch), default=None)
        if newest is None or newest <= taken.get(source, -math.inf):
            continue
        taken[source] = newest
        state = update(state, [aged(d, now_s, params) for d in batch], now_s, params, source)
    state = Tracks(state.tracks, state.next_ident, tuple(sorted(taken.items())))
    return prune(state, now_s, params)


def step(
    state: Tracks,
    batches: Sequence[tuple[str, Sequence[ObstacleEstimate]]],
    members: Sequence[tuple[str, PoseEstimate]],
    now_s: float,
    params: TrackingParams = DEFAULT_TRACKING,
) -> tuple[Tracks, tuple[ObstacleEstimate, ...]]:
    """One cycle (`track`); returns the new tracks and the labelled players at `now_s`."""
    state = track(state, batches, now_s, params)
    return state, labelled(state, members, now_s, params)
