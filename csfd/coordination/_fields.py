"""The role fields' costs (csfd.coordination.positions) in one compiled pass each (numba).

Every field player evaluates the three potential fields on the ~3,700-cell grid every control
cycle; in numpy each term is a pass over the grid per player (about 60 small-array passes a
cycle, 1.3 ms). Here each role's own terms are one pass (`*_terms`), and the terms every
field has, the repulsion from players and the persistence bonus, are added by
`add_repulsion` (one exp per player and cell, shared by the active and support fields:
`decays`) and `add_persistence` (one exp per row and column). The numpy
functions in positions.py (`active_cost`, `strategic_cost`, `support_cost`) are the reference
the tests hold the kernels to (tests/coordination/test_fields_kernel.py); the formulas are
the same, only rearranged where noted (equal up to rounding).

Points are passed as (n, 2) arrays of x, y in metres.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numba import njit

FloatArray = npt.NDArray[np.float64]

# As positions._MAX_EXPONENT: the repulsion inside a player stays large but finite.
_MAX_EXPONENT = 30.0


@njit(cache=True, nogil=True)
def _scaled_distances(
    xs: FloatArray, ys: FloatArray, players: FloatArray, length_m: float
) -> FloatArray:  # pragma: no cover (compiled)
    out = np.empty((players.shape[0], ys.shape[0], xs.shape[0]))
    for k in range(players.shape[0]):
        for i in range(ys.shape[0]):
            for j in range(xs.shape[0]):
                dx, dy = xs[j] - players[k, 0], ys[i] - players[k, 1]
                # sqrt, not hypot: hypot's care for overflow costs twice as much here.
                out[k, i, j] = -math.sqrt(dx * dx + dy * dy) / length_m
    return out


def decays(xs: FloatArray, ys: FloatArray, players: FloatArray, length_m: float) -> FloatArray:
    """exp(-d / length) for every player (first axis) and cell: the repulsion of every field
    from that player, up to the field's own factor exp(clearance / length). The active and
    the support field repel from nearly the same players: one exp per player and cell, in
    numpy's vectorised exp (several times faster than a compiled loop's exp)."""
    out = _scaled_distances(xs, ys, players, length_m)
    np.exp(out, out=out)
    return out


@njit(cache=True, nogil=True)
def add_repulsion(
    cost: FloatArray,
    xs: FloatArray,
    ys: FloatArray,
    players: FloatArray,
    decay: FloatArray,
    use: npt.NDArray[np.bool_],
    clearance_m: float,
    gain: float,
    length_m: float,
) -> None:  # pragma: no cover (compiled)
    """cost += gain * exp(min((clearance - d) / length, _MAX_EXPONENT)) for the players in
    `use`: the exponent is split as exp(clearance / length) * decay."""
    factor = gain * math.exp(clearance_m / length_m)
    capped = gain * math.exp(_MAX_EXPONENT)
    # Nearer than this the exponent is capped: never, unless the clearance is more than
    # _MAX_EXPONENT lengths.
    cap_within_m = clearance_m - _MAX_EXPONENT * length_m
    for k in range(players.shape[0]):
        if not use[k]:
            continue
        for i in range(ys.shape[0]):
            for j in range(xs.shape[0]):
                if cap_within_m > 0.0:
                    d = math.hypot(xs[j] - players[k, 0], ys[i] - players[k, 1])
                    if d < cap_within_m:
                        cost[i, j] += capped
                        continue
                cost[i, j] += factor * decay[k, i, j]


@njit(cache=True, nogil=True)
def add_persistence(
    cost: FloatArray,
    xs: FloatArray,
    ys: FloatArray,
    points: FloatArray,
    gain: float,
    radius_m: float,
) -> None:  # pragma: no cover (compiled)
    """cost -= gain * exp(-d^2 / (2 radius^2)) for each point, the Gaussian split into its x
    and y factors (one exp per row and column, not per cell)."""
    if gain == 0.0:
        return
    two_r2 = 2.0 * radius_m**2
    fx = np.empty(xs.shape[0])
    fy = np.empty(ys.shape[0])
    for k in range(points.shape[0]):
        for j in range(xs.shape[0]):
            fx[j] = math.exp(-((xs[j] - points[k, 0]) ** 2) / two_r2)
        for i in range(ys.shape[0]):
            fy[i] = gain * math.exp(-((ys[i] - points[k, 1]) ** 2) / two_r2)
        for i in range(ys.shape[0]):
            for j in range(xs.shape[0]):
                cost[i, j] -= fy[i] * fx[j]


@njit(cache=True, nogil=True)
def active_terms(
    xs: FloatArray,
    ys: FloatArray,
    ball_x: float,
    ball_y: float,
    want_rad: float,
    distance_gain: float,
    ball_distance_m: float,
    angle_gain: float,
) -> FloatArray:  # pragma: no cover (compiled; the tests hold it to positions.active_cost)
    cost = np.empty((ys.shape[0], xs.shape[0]))
    cw, sw = math.cos(want_rad), math.sin(want_rad)
    for i in range(ys.shape[0]):
        y = ys[i]
        for j in range(xs.shape[0]):
            x = xs[j]
            dx, dy = x - ball_x, y - ball_y
            r = math.sqrt(dx * dx + dy * dy)
            # cos(phi - want) with phi the cell's bearing from the ball (0 at the ball, as
            # atan2(0, 0)), without the atan2 and cos per cell.
            cos_off = (dx * cw + dy * sw) / r if r > 0.0 else cw
            c = distance_gain * (r - ball_distance_m) ** 2 + angle_gain * (1.0 - cos_off)
            cost[i, j] = c
    return cost


@njit(cache=True, nogil=True)
def strategic_terms(
    xs: FloatArray,
    ys: FloatArray,
    x_pref_m: float,
    x_gain: float,
    y_gain: float,
) -> FloatArray:  # pragma: no cover (compiled; the tests hold it to positions.strategic_cost)
    cost = np.empty((ys.shape[0], xs.shape[0]))
    for i in range(ys.shape[0]):
        y = ys[i]
        for j in range(xs.shape[0]):
            x = xs[j]
            c = x_gain * (x - x_pref_m) ** 2 + y_gain * y**2
            cost[i, j] = c
    return cost


@njit(cache=True, nogil=True)
def support_terms(
    xs: FloatArray,
    ys: FloatArray,
    offence_weight: float,
    defence_x: float,
    defence_y: float,
    offence_x: float,
    offence_y: float,
    formation_gain: float,
    ball_x: float,
    ball_y: float,
    distance_gain: float,
    ball_distance_m: float,
) -> FloatArray:  # pragma: no cover (compiled; the tests hold it to positions.support_cost)
    cost = np.empty((ys.shape[0], xs.shape[0]))
    w = offence_weight
    for i in range(ys.shape[0]):
        y = ys[i]
        for j in range(xs.shape[0]):
            x = xs[j]
            d_def = (x - defence_x) ** 2 + (y - defence_y) ** 2
            d_off = (x - offence_x) ** 2 + (y - offence_y) ** 2
            c = formation_gain * ((1.0 - w) * d_def + w * d_off)
            r = math.sqrt((x - ball_x) ** 2 + (y - ball_y) ** 2)
            c += distance_gain * (r - ball_distance_m) ** 2
            cost[i, j] = c
    return cost


def warm_up() -> None:
    """Load (or on a cold cache, compile) the kernels now, not in the first cycle that
    coordinates: a daemon in real time must not stall a cycle for seconds."""
    axis = np.linspace(-1.0, 1.0, 3)
    one = np.zeros((1, 2))
    cost = active_terms(axis, axis, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0)
    strategic_terms(axis, axis, 0.0, 1.0, 1.0)
    support_terms(axis, axis, 0.5, 0.0, 0.0, 1.0, 1.0, 1.0, 0.0, 0.0, 1.0, 1.0)
    add_repulsion(cost, axis, axis, one, decays(axis, axis, one, 0.3), np.ones(1, np.bool_),
                  0.5, 1.0, 0.3)  # fmt: skip
    add_persistence(cost, axis, axis, one, 1.0, 0.5)
