"""The potential-field search in plain Python: the readable specification of
planners.potential_field.kernels.search, which the planner runs.

`reference_search` has the signature of planners.potential_field.search.Search, so
`PotentialFieldPlanner(field, params, search=reference_search)` plans with it; the tests
check that it gives the same plans as the compiled search.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence
from typing import cast

import numpy as np
import numpy.typing as npt

from csfd.model.geometry import Point, Pose2D
from planners.errors import PlanIterationLimit
from planners.params import PotentialFieldParams
from planners.potential_field.fields import EPS, Fields
from planners.potential_field.search import SearchTrace, heading_cutoff_m

_OFFSETS_4 = ((0, 1), (0, -1), (1, 0), (-1, 0))
_OFFSETS_8 = _OFFSETS_4 + ((1, 1), (1, -1), (-1, 1), (-1, -1))


def reference_search(
    fields: Fields,
    lethal: npt.NDArray[np.uint8],
    robot: Pose2D,
    target: Point,
    target_cell: int,
    goal_cell: int,
    params: PotentialFieldParams,
) -> SearchTrace | None:
    """Steepest descent from the target to the robot, with best-first escapes.

    Returns None when the target's region does not contain the robot.
    """
    p = params
    g = fields.grid
    nx, ny, c, x0, y0 = g.nx, g.ny, g.cell_m, g.x0_m, g.y0_m
    # Memoryviews index faster than numpy arrays and give plain Python floats.
    su = cast("Sequence[float]", fields.static[0].ravel().data)
    sgx = cast("Sequence[float]", fields.static[1].ravel().data)
    sgy = cast("Sequence[float]", fields.static[2].ravel().data)
    leth = cast("Sequence[int]", lethal.data)
    rx, ry = robot.x_m, robot.y_m
    hx, hy = math.cos(robot.theta_rad), math.sin(robot.theta_rad)
    katt = p.k_att
    kh = p.k_heading
    lam = p.heading_decay_m
    hcut = heading_cutoff_m(p)
    exp = math.exp
    sqrt = math.sqrt
    push = heapq.heappush
    pop = heapq.heappop
    same_limit = p.same_cell_steps
    max_it = p.max_iterations
    offsets = _OFFSETS_8 if p.wavefront_neighbours == 8 else _OFFSETS_4

    def field_at(px: float, py: float, k: int) -> tuple[float, float, float]:
        """Potential and gradient at (px, py) in cell k: the cell's object-fixed part plus
        the robot-centred attraction and heading terms in closed form."""
        dx, dy = px - rx, py - ry
        d = sqrt(dx * dx + dy * dy)
        u, gx, gy = su[k], sgx[k], sgy[k]
        if d > EPS:
            ux, uy = dx / d, dy / d
            u += katt * d
            gx += katt * ux
            gy += katt * uy
            if d < hcut:
                e = exp(-d / lam)
                cphi = ux * hx + uy * hy
                u += kh * (1.0 - cphi) * e
                w = (1.0 - cphi) * e / lam
                gx -= kh * ((hx - cphi * ux) / d * e + w * ux)
                gy -= kh * ((hy - cphi * uy) / d * e + w * uy)
        return u, gx, gy

    parent: dict[int, int] = {target_cell: -1}
    pos: dict[int, tuple[float, float]] = {target_cell: (target.x_m, target.y_m)}
    heap: list[tuple[float, int]] = []
    gcells: list[int] = [target_cell]
    wcells: list[int] = []
    cur = target_cell
    px, py = target.x_m, target.y_m
    gradient_mode = True
    pending = True  # the current cell still has to enter the queue
    same = 0
    minima = 0
    steps = 0
    expansions = 0
    it = 0
    found = cur == goal_cell
    while not found:
        it += 1
        if it > max_it:
            raise PlanIterationLimit(f"the search exceeded {max_it} iterations")
        if gradient_mode:
            u, gx, gy = field_at(px, py, cur)
            if pending:
                push(heap, (u, cur))
                pending = False
            norm = sqrt(gx * gx + gy * gy)
            if norm < EPS:
                gradient_mode = False
                minima += 1
                continue
            qx = px - c * gx / norm
            qy = py - c * gy / norm
            fj = (qx - x0) / c
            fi = (qy - y0) / c
            if fj < 0.0 or fi < 0.0 or fj >= nx or fi >= ny:
                gradient_mode = False
                minima += 1
                continue
            k = int(fi) * nx + int(fj)
            steps += 1
            if k == cur:
                same += 1
                if same > same_limit:
                    gradient_mode = False
                    minima += 1
                else:
                    px, py = qx, qy
                continue
            if k in parent or leth[k]:
                gradient_mode = False
                minima += 1
                continue
            parent[k] = cur
            pos[k] = (qx, qy)
            gcells.append(k)
            cur, px, py, same, pending = k, qx, qy, 0, True
            found = k == goal_cell
        else:
            if not heap:
                return None
            _, m = pop(heap)
            expansions += 1
            mi, mj = divmod(m, nx)
            resume = -1
            for di, dj in offsets:
                ni, nj = mi + di, mj + dj
                if ni < 0 or nj < 0 or ni >= ny or nj >= nx:
                    continue
                n = ni * nx + nj
                if n in parent or leth[n]:
                    continue
                parent[n] = m
                cx = x0 + (nj + 0.5) * c
                cy = y0 + (ni + 0.5) * c
                pos[n] = (cx, cy)
                u, gx, gy = field_at(cx, cy, n)
                push(heap, (u, n))
                wcells.append(n)
                if n == goal_cell:
                    found = True
                    break
                if resume < 0:
                    norm = sqrt(gx * gx + gy * gy)
                    if norm > EPS:
                        fj = (cx - c * gx / norm - x0) / c
                        fi = (cy - c * gy / norm - y0) / c
                        if 0.0 <= fj < nx and 0.0 <= fi < ny:
                            k = int(fi) * nx + int(fj)
                            if k != n and k not in parent and not leth[k]:
                                resume = n
            if not found and resume >= 0:
                gradient_mode = True
                cur = resume
                px, py = pos[resume]
                same = 0
                pending = False  # it is in the queue already
    # Parent pointers run from the robot's cell back to the target: robot -> target order.
    out = [(rx, ry)]
    k = parent[goal_cell] if goal_cell != target_cell else -1
    while k >= 0:
        out.append(pos[k])
        k = parent[k]
    if goal_cell == target_cell or out[-1] != (target.x_m, target.y_m):
        out.append((target.x_m, target.y_m))
    return SearchTrace(tuple(out), minima, steps, expansions, tuple(gcells), tuple(wcells))
