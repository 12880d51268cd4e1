"""The extended visibility graph for circular obstacles: CS Freiburg's 1998 planner, which the
2001 paper compares against (section 4, figure 6b).

Every player is grown to a disc of radius (its radius + own robot radius + a minimum
clearance). The shortest collision-free path among discs consists of straight tangent
segments and arcs along the disc boundaries, so the graph's nodes are tangent points:
- start/target -> disc tangents (two per disc), disc -> disc bitangents (two outer, two inner),
  and the direct start -> target segment, each kept only if it cuts no disc and stays in the
  field (the free area of the robot centre is a convex rectangle, so the endpoints decide);
- arcs between angularly neighbouring tangent points of the same disc, kept only if no other
  disc covers them and they stay in the field, with cost radius * angle.
A* with the straight-line heuristic finds the shortest path. A graph path that reverses
along an arc is never shorter than the direct one, so the shortest path needs no explicit
turn-direction states.

Pure: snapshot in, `planners.base.Plan` out (`VisibilityGraphPlanner` is the registry's
planner; `plan_visibility` the same as a function).
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from csfd.model.field import FieldGeometry
from csfd.model.geometry import Point
from planners.base import Plan, require_field, require_finite_target
from planners.errors import (
    NoPathFound,
    StartOccupied,
    StartOutsideField,
    TargetOccupied,
    TargetOutsideField,
)
from planners.geometry import (
    obstacles_to_avoid,
    polyline_clearance,
    segment_disc_clearance,
)
from planners.params import VisibilityGraphParams
from planners.snapshot import PlanningSnapshot

FloatArray = npt.NDArray[np.float64]

# Tangent segments touch their own discs: a clearance this far below zero is rounding.
_TOUCH_TOLERANCE_M = 1e-7
# Samples per radian when testing whether an arc is covered by another disc.
_ARC_TEST_PER_RAD = 24


@dataclass(frozen=True, slots=True)
class VisibilitySearch:
    """How the visibility graph found its plan (`Plan.search`): the size of the graph."""

    nodes: int
    edges: int

    def counters(self) -> Mapping[str, int | float | bool]:
        return {"graph_nodes": self.nodes, "graph_edges": self.edges}


class VisibilityGraphPlanner:
    """The extended visibility graph for one field (nothing to precompute)."""

    def __init__(self, field: FieldGeometry, params: VisibilityGraphParams) -> None:
        self.field = field
        self.params = params

    def plan(self, snapshot: PlanningSnapshot, target: Point) -> Plan:
        """The shortest path keeping `params.clearance_m`, or a typed PlannerError."""
        require_field(snapshot, self.field)
        return plan_visibility(snapshot, target, self.params)

    def warm_up(self) -> None:
        """Nothing to do: the graph is built from scratch in every cycle."""


@dataclass(slots=True)
class _Graph:
    xy: list[tuple[float, float]]
    disc_of: list[int]  # -1 for start and target
    angle: list[float]
    adj: list[list[tuple[int, float, int]]]  # (neighbour, cost, disc of the arc or -1)

    def add_node(self, x: float, y: float, disc: int, angle: float) -> int:
        self.xy.append((x, y))
        self.disc_of.append(disc)
        self.angle.append(angle)
        self.adj.append([])
        return len(self.xy) - 1


def _tangent_candidates(
    points: list[tuple[float, float]], discs: FloatArray
) -> list[tuple[float, float, int, float, float, float, int, float]]:
    """Candidate segments: (x0, y0, disc0, angle0, x1, y1, disc1, angle1); disc -1 = a point."""
    out = []
    m = discs.shape[0]
    for pi, (px, py) in enumerate(points):
        for k in range(m):
            cx, cy, r = discs[k]
            dx, dy = px - cx, py - cy
            d = math.hypot(dx, dy)
            if d <= r:
                continue
            base = math.atan2(dy, dx)
            half = math.acos(r / d)
            for a in (base + half, base - half):
                out.append((px, py, -1 - pi, 0.0, cx + r * math.cos(a), cy + r * math.sin(a), k, a))
    for i in range(m):
        c1x, c1y, r1 = discs[i]
        for j in range(i + 1, m):
            c2x, c2y, r2 = discs[j]
            dx, dy = c2x - c1x, c2y - c1y
            dist = math.hypot(dx, dy)
            if dist < 1e-12:
                continue
            beta = math.atan2(dy, dx)
            if dist > abs(r1 - r2):
                h = math.acos((r1 - r2) / dist)
                for t in (beta + h, beta - h):
                    ct, st = math.cos(t), math.sin(t)
                    out.append(
                        (c1x + r1 * ct, c1y + r1 * st, i, t, c2x + r2 * ct, c2y + r2 * st, j, t)
                    )
            if dist > r1 + r2:
                h = math.acos((r1 + r2) / dist)
                for t in (beta + h, beta - h):
                    ct, st = math.cos(t), math.sin(t)
                    out.append(
                        (
                            c1x + r1 * ct,
                            c1y + r1 * st,
                            i,
                            t,
                            c2x - r2 * ct,
                            c2y - r2 * st,
                            j,
                            t + math.pi,
                        )
                    )
    return out


def _in_field(x: FloatArray, y: FloatArray, hx: float, hy: float) -> npt.NDArray[np.bool_]:
    """Which points lie in the rectangle the robot's centre may use."""
    tol = _TOUCH_TOLERANCE_M
    result: npt.NDArray[np.bool_] = (np.abs(x) <= hx + tol) & (np.abs(y) <= hy + tol)
    return result


def _check_ends(
    start: tuple[float, float],
    goal: tuple[float, float],
    field: FieldGeometry,
    discs: FloatArray,
    hx: float,
    hy: float,
) -> None:
    """Typed errors for a start or target off the field, too near a wall or in a disc."""
    if abs(start[0]) > field.half_length_m or abs(start[1]) > field.half_width_m:
        raise StartOutsideField(f"robot at ({start[0]:.3f}, {start[1]:.3f}) m is off the field")
    if abs(goal[0]) > field.half_length_m or abs(goal[1]) > field.half_width_m:
        raise TargetOutsideField(f"target ({goal[0]:.3f}, {goal[1]:.3f}) m is off the field")
    for (x, y), err, what in ((start, StartOccupied, "robot"), (goal, TargetOccupied, "target")):
        if abs(x) > hx or abs(y) > hy:
            raise err(f"the {what} at ({x:.3f}, {y:.3f}) m is closer to a wall than allowed")
        if discs.shape[0]:
            inside = np.hypot(discs[:, 0] - x, discs[:, 1] - y) < discs[:, 2]
            if inside.any():
                k = int(np.flatnonzero(inside)[0])
                raise err(
                    f"the {what} at ({x:.3f}, {y:.3f}) m lies inside the grown disc of the "
                    f"obstacle at ({discs[k, 0]:.3f}, {discs[k, 1]:.3f}) m"
                )


def _add_segments(
    g: _Graph,
    start: tuple[float, float],
    goal: tuple[float, float],
    discs: FloatArray,
    hx: float,
    hy: float,
) -> tuple[dict[int, list[int]], int]:
    """The straight edges (node 0 is the start, node 1 the target): the tangent and bitangent
    segments and the direct one that cut no disc and stay in the field. Returns the tangent
    nodes of each disc and the number of edges."""
    cands = _tangent_candidates([start, goal], discs)
    cands.append((start[0], start[1], -1, 0.0, goal[0], goal[1], -2, 0.0))
    arr = np.array([(c[0], c[1], c[4], c[5]) for c in cands], dtype=np.float64)
    a, b = arr[:, :2], arr[:, 2:]
    ok = _in_field(a[:, 0], a[:, 1], hx, hy) & _in_field(b[:, 0], b[:, 1], hx, hy)
    if discs.shape[0]:
        ok &= segment_disc_clearance(a, b, discs).min(axis=1) >= -_TOUCH_TOLERANCE_M
    on_disc: dict[int, list[int]] = {}
    edges = 0

    def endpoint(x: float, y: float, disc: int, angle: float) -> int:
        if disc < 0:
            return -1 - disc  # -1: the start (node 0), -2: the target (node 1)
        n = g.add_node(x, y, disc, angle)
        on_disc.setdefault(disc, []).append(n)
        return n

    for c, good in zip(cands, ok.tolist(), strict=True):
        if not good:
            continue
        u = endpoint(c[0], c[1], c[2], c[3])
        v = endpoint(c[4], c[5], c[6], c[7])
        cost = math.hypot(c[4] - c[0], c[5] - c[1])
        g.adj[u].append((v, cost, -1))
        g.adj[v].append((u, cost, -1))
        edges += 1
    return on_disc, edges


def _add_arcs(
    g: _Graph, on_disc: dict[int, list[int]], discs: FloatArray, hx: float, hy: float
) -> int:
    """Arcs between angular neighbours on each disc, unless another disc covers them or they
    leave the field. Returns the number of arcs."""
    edges = 0
    for k, nodes in on_disc.items():
        if len(nodes) < 2:
            continue
        cx, cy, r = discs[k]
        nodes.sort(key=lambda n: g.angle[n] % (2.0 * math.pi))
        angles = [g.angle[n] % (2.0 * math.pi) for n in nodes]
        others = np.delete(discs, k, axis=0)
        for idx in range(len(nodes)):
            n0, n1 = nodes[idx], nodes[(idx + 1) % len(nodes)]
            a0 = angles[idx]
            span = (angles[(idx + 1) % len(nodes)] - a0) % (2.0 * math.pi)
            samples = max(2, math.ceil(span * _ARC_TEST_PER_RAD) + 1)
            th = a0 + np.linspace(0.0, span, samples)
            xs = cx + r * np.cos(th)
            ys = cy + r * np.sin(th)
            good_arc = bool(_in_field(xs, ys, hx, hy).all())
            if good_arc and others.shape[0]:
                d = np.hypot(xs[:, None] - others[None, :, 0], ys[:, None] - others[None, :, 1])
                good_arc = bool((d >= others[None, :, 2] - _TOUCH_TOLERANCE_M).all())
            if not good_arc:
                continue
            cost = r * span
            g.adj[n0].append((n1, cost, k))
            g.adj[n1].append((n0, cost, k))
            edges += 1
    return edges


def _a_star(
    g: _Graph, s_node: int, t_node: int
) -> tuple[dict[int, float], dict[int, tuple[int, int]]] | None:
    """A* with the straight-line distance to the target: the cost of each settled node and
    its (predecessor, arc disc or -1); None when the target cannot be reached."""
    goal = g.xy[t_node]
    best = {s_node: 0.0}
    prev: dict[int, tuple[int, int]] = {}
    heap = [(math.dist(g.xy[s_node], goal), 0.0, s_node)]
    done: set[int] = set()
    while heap:
        _, cost, u = heapq.heappop(heap)
        if u in done:
            continue
        done.add(u)
        if u == t_node:
            return best, prev
        for v, w, arc in g.adj[u]:
            nc = cost + w
            if nc < best.get(v, math.inf) - 1e-12:
                best[v] = nc
                prev[v] = (u, arc)
                heapq.heappush(heap, (nc + math.dist(g.xy[v], goal), nc, v))
    return None


def _draw(
    g: _Graph,
    s_node: int,
    t_node: int,
    best: dict[int, float],
    prev: dict[int, tuple[int, int]],
    discs: FloatArray,
    points_per_rad: float,
) -> list[tuple[float, float]]:
    """The shortest path as a polyline, start -> target, arcs drawn as chords."""
    chain = [t_node]
    arcs = []
    while chain[-1] != s_node:
        u, arc = prev[chain[-1]]
        arcs.append(arc)
        chain.append(u)
    chain.reverse()
    arcs.reverse()
    pts: list[tuple[float, float]] = [g.xy[chain[0]]]
    for (u, v), arc in zip(zip(chain, chain[1:], strict=False), arcs, strict=True):
        if arc >= 0:
            cx, cy, r = discs[arc]
            a0 = math.atan2(g.xy[u][1] - cy, g.xy[u][0] - cx)
            a1 = math.atan2(g.xy[v][1] - cy, g.xy[v][0] - cx)
            # The arc edge is the angular-neighbour span: counter-clockwise from the node
            # stored first; pick the direction whose length matches the edge.
            ccw = (a1 - a0) % (2.0 * math.pi)
            cw = (a0 - a1) % (2.0 * math.pi)
            w = best[v] - best[u]
            sweep = ccw if abs(r * ccw - w) <= abs(r * cw - w) else -cw
            k = max(1, math.ceil(abs(sweep) * points_per_rad))
            for s in range(1, k):
                t = a0 + sweep * s / k
                pts.append((cx + r * math.cos(t), cy + r * math.sin(t)))
        pts.append(g.xy[v])
    return pts


def plan_visibility(
    snapshot: PlanningSnapshot, target: Point, params: VisibilityGraphParams
) -> Plan:
    """The shortest path from the robot to `target` keeping `params.clearance_m`; arcs are
    drawn as polylines in the waypoints, `length_m` is exact (arcs as arcs)."""
    require_finite_target(target)
    f = snapshot.field
    r_own = f.robot_radius_m
    hx = f.half_length_m - r_own - params.wall_clearance_m
    hy = f.half_width_m - r_own - params.wall_clearance_m
    start = (snapshot.robot.x_m, snapshot.robot.y_m)
    goal = (target.x_m, target.y_m)
    obstacles = obstacles_to_avoid(snapshot)
    grown = [(o.x_m, o.y_m, o.radius_m + r_own + params.clearance_m) for o in obstacles]
    discs = np.array(grown, dtype=np.float64).reshape(-1, 3)
    _check_ends(start, goal, f, discs, hx, hy)
    g = _Graph([], [], [], [])
    s_node = g.add_node(start[0], start[1], -1, 0.0)
    t_node = g.add_node(goal[0], goal[1], -1, 0.0)
    on_disc, segments = _add_segments(g, start, goal, discs, hx, hy)
    arcs = _add_arcs(g, on_disc, discs, hx, hy)
    found = _a_star(g, s_node, t_node)
    if found is None:
        raise NoPathFound(
            f"no path keeps {params.clearance_m} m from every obstacle (the visibility graph's "
            "minimum clearance closes every gap)"
        )
    best, prev = found
    pts = _draw(g, s_node, t_node, best, prev, discs, params.arc_points_per_rad)
    # The clearance from the contact discs (the grown discs less the clearance kept).
    contact = discs.copy()
    contact[:, 2] -= params.clearance_m
    seg = polyline_clearance(np.array(pts, dtype=np.float64), contact, f)
    return Plan(
        waypoints=tuple(Point(x, y) for x, y in pts),
        requested_target=target,
        target=target,
        reached_target=True,
        target_adjusted=False,
        start_in_collision=False,
        length_m=best[t_node],
        min_clearance_m=float(seg.min()) if seg.size else math.inf,
        search=VisibilitySearch(nodes=len(g.xy), edges=segments + arcs),
    )
