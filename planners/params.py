"""Planner parameters: frozen dataclasses whose fields carry their allowed ranges.

The values live once, in etc/defaults.toml `[planner.*]` (csfd.config reads the bounds from
the field metadata; this module does not import it). The paper publishes none of them: the
defaults are tested proposals, explained in docs/planner.md.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from planners.names import PLANNER_NAMES


@dataclass(frozen=True, slots=True)
class PotentialFieldParams:
    """The CS Freiburg potential-field planner with cell decomposition (paper section 4)."""

    # Grid cell edge (the paper: 10 x 10 cm cells; positions stay floating point).
    cell_m: float = field(metadata={"min": 0.02, "max": 0.5})
    # Conic attraction U = k_att * |p - robot| (unit slope, so a fixed step works everywhere).
    k_att: float = field(metadata={"min": 0.01, "max": 100.0})
    # Obstacle repulsion k_rep * exp(-s / decay) for clearance 0 <= s <= range, steep inside.
    k_rep: float = field(metadata={"min": 0.0, "max": 100.0})
    rep_decay_m: float = field(metadata={"min": 0.01, "max": 2.0})
    rep_range_m: float = field(metadata={"min": 0.05, "max": 5.0})
    # Field-boundary repulsion k_wall * exp(-s_wall / decay) per wall.
    k_wall: float = field(metadata={"min": 0.0, "max": 100.0})
    wall_decay_m: float = field(metadata={"min": 0.01, "max": 2.0})
    # Heading field k_h * (1 - cos phi) * exp(-d / decay): the path leaves the robot forwards.
    k_heading: float = field(metadata={"min": 0.0, "max": 100.0})
    heading_decay_m: float = field(metadata={"min": 0.01, "max": 5.0})
    # Virtual lane ahead of a ball-owning teammate: k_lane * exp(-((u-L/2)^2/su^2 + v^2/sv^2)).
    k_lane: float = field(metadata={"min": 0.0, "max": 100.0})
    lane_length_m: float = field(metadata={"min": 0.1, "max": 10.0})
    lane_sigma_u_m: float = field(metadata={"min": 0.05, "max": 5.0})
    lane_sigma_v_m: float = field(metadata={"min": 0.05, "max": 5.0})
    # No lane when the target itself lies in it (a pass receiver must be able to get there).
    lane_off_if_target_inside: bool
    # Hysteresis shift of each obstacle's potential centre away from last cycle's path.
    hysteresis_shift_m: float = field(metadata={"min": 0.0, "max": 0.5})
    # A smoothing shortcut keeps at least min(this, the raw path's clearance there).
    smoothing_clearance_m: float = field(metadata={"min": 0.0, "max": 1.0})
    smoothing: bool
    # A robot inside an obstacle (after a collision) may move within this radius through
    # cells no deeper inside than its own before the normal collision test applies.
    escape_radius_m: float = field(metadata={"min": 0.0, "max": 2.0})
    # Neighbours the best-first wave-front expands: 4 as in the paper, or 8 (diagonals too,
    # which also passes diagonal gaps between players).
    wavefront_neighbours: int = field(metadata={"min": 4, "max": 8})
    # Same-cell gradient steps tolerated before the cell counts as a local minimum.
    same_cell_steps: int = field(metadata={"min": 1, "max": 20})
    # Bug guard: a correct search stops after at most ~ (same_cell_steps + 2) * cells.
    max_iterations: int = field(metadata={"min": 100, "max": 10_000_000})

    def __post_init__(self) -> None:
        if self.wavefront_neighbours not in (4, 8):
            raise ValueError("wavefront_neighbours must be 4 or 8")


@dataclass(frozen=True, slots=True)
class VisibilityGraphParams:
    """The extended visibility graph (tangents and arcs around grown discs), the comparison."""

    # Minimum clearance kept from every obstacle's contact disc (the paper's trade-off knob).
    clearance_m: float = field(metadata={"min": 0.0, "max": 2.0})
    # Minimum clearance kept from the walls.
    wall_clearance_m: float = field(metadata={"min": 0.0, "max": 2.0})
    # Points per radian when an arc is drawn as a polyline (for plotting and the motion model).
    arc_points_per_rad: float = field(metadata={"min": 1.0, "max": 200.0})


@dataclass(frozen=True, slots=True)
class MotionModelParams:
    """The path follower of the comparison: speed depends on the clearance ahead."""

    v_max_m_s: float = field(metadata={"min": 0.05, "max": 5.0})
    v_min_m_s: float = field(metadata={"min": 0.01, "max": 5.0})
    # Clearance at which the speed starts to rise above v_min, and reaches v_max.
    clearance_slow_m: float = field(metadata={"min": 0.0, "max": 5.0})
    clearance_fast_m: float = field(metadata={"min": 0.01, "max": 10.0})
    # The clearance that sets the speed is the minimum over this much path ahead.
    lookahead_m: float = field(metadata={"min": 0.0, "max": 5.0})
    accel_m_s2: float = field(metadata={"min": 0.05, "max": 20.0})
    decel_m_s2: float = field(metadata={"min": 0.05, "max": 20.0})
    omega_max_rad_s: float = field(metadata={"min": 0.1, "max": 20.0})
    # Corners sharper than this are driven by stopping and turning on the spot.
    turn_in_place_rad: float = field(metadata={"min": 0.0, "max": 3.2})
    # Walls count for the speed too (CS Freiburg: only obstacles; the wall path was fast).
    walls_slow_down: bool
    # Arc-length step of the speed profile.
    step_m: float = field(metadata={"min": 0.001, "max": 0.5})

    def __post_init__(self) -> None:
        if self.v_min_m_s > self.v_max_m_s:
            raise ValueError("v_min_m_s must not exceed v_max_m_s")
        if self.clearance_fast_m <= self.clearance_slow_m:
            raise ValueError("clearance_fast_m must exceed clearance_slow_m")


@dataclass(frozen=True, slots=True)
class PlannerConfig:
    """The `[planner]` configuration section."""

    # The planner the daemon uses: a name of planners.registry (planners.names).
    algorithm: str = field(metadata={"choices": PLANNER_NAMES})
    potential: PotentialFieldParams
    visibility: VisibilityGraphParams
    motion: MotionModelParams
