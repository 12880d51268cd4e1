"""The CS Freiburg 2001 path planner: potential fields combined with cell decomposition.

The paper's section 4 (after A. Topor's method), made concrete where the paper gives no
shapes or gains (docs/planner.md says how and why):

- `grid`: the field cut into square cells (10 cm); positions stay floating point.
- `fields`: the potential's object-fixed part (repulsion from walls and players, the virtual
  lane ahead of a ball-owning teammate, the hysteresis shift) pasted from precomputed
  per-object tables, and the collision grid.
- `search`: steepest descent from the target down to the robot, best-first escapes from
  local minima, and the cases around the paper (a blocked target, an enclosed target, a
  robot inside an obstacle, smoothing).
- `kernels`: the search, the pasting and the smoothing compiled with numba.
- `planner`: `PotentialFieldPlanner`, one cycle from the snapshot to a `planners.base.Plan`.
"""
