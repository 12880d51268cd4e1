"""The `[coordination]` config section: utility weights, hysteresis, persistence, distances.

The defaults live in etc/defaults.toml. Where the paper gives no number (it gives none for
weights, gains or timeouts) the value is a proposal of docs/reference/planning_team.md 5.4
or our own, and says so in etc/defaults.toml.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from csfd.model.roles import FIELD_ROLES, Role


@dataclass(frozen=True, slots=True)
class UtilityWeights:
    """Weights of the paper's five criteria for one role. The utility is a negated time
    estimate, so every criterion is first turned into seconds (distance / nominal speed,
    angle / nominal turn rate, one `blocking_s` per object in the way) and then weighted."""

    distance: float = field(metadata={"min": 0.0, "max": 100.0})
    turn_to_target: float = field(metadata={"min": 0.0, "max": 100.0})
    turn_at_target: float = field(metadata={"min": 0.0, "max": 100.0})
    ball_angle: float = field(metadata={"min": 0.0, "max": 100.0})
    blocking: float = field(metadata={"min": 0.0, "max": 100.0})


@dataclass(frozen=True, slots=True)
class CoordinationConfig:
    """Team coordination (paper section 5). Lengths in m, angles in rad, times in s."""

    # --- utilities (paper 5.2) ---
    nominal_speed_m_s: float = field(metadata={"min": 0.05, "max": 5.0})
    nominal_turn_rate_rad_s: float = field(metadata={"min": 0.05, "max": 20.0})
    blocking_s: float = field(metadata={"min": 0.0, "max": 30.0})
    # A player this close to the straight line to the target is "in between".
    block_radius_m: float = field(metadata={"min": 0.0, "max": 3.0})
    active: UtilityWeights
    strategic: UtilityWeights
    support: UtilityWeights

    # --- assignment (paper 5.2) ---
    # The current role's time cost is multiplied by the factor and reduced by the bonus.
    hysteresis_factor: float = field(metadata={"min": 0.1, "max": 1.0})
    hysteresis_bonus_s: float = field(metadata={"min": 0.0, "max": 10.0})
    # A teammate's utility report older than this is ignored: the teammate counts as lost
    # and its role as free.
    report_timeout_s: float = field(metadata={"min": 0.1, "max": 10.0})
    # The paper's rule: take a role only if nobody pursues it or its pursuer wants to change.
    # false: take the wanted role at once, as ART does (the benchmark's baseline).
    claim_rule: bool
    # A swap with a teammate happens this long after the later of the two wishes (both
    # compute the same moment from the report stamps): more than one message latency.
    swap_delay_s: float = field(metadata={"min": 0.0, "max": 5.0})
    # After a change a robot keeps its new role at least this long (unless it is a double
    # role), until its teammates' reports show the change: about two message latencies.
    min_role_time_s: float = field(metadata={"min": 0.0, "max": 10.0})
    # With fewer than three field players up, the first roles of this list are filled.
    role_priority: tuple[Role, ...]

    # --- potential fields (paper 5.1) ---
    grid_cell_m: float = field(metadata={"min": 0.02, "max": 1.0})
    # Targets stay this far inside the walls.
    wall_margin_m: float = field(metadata={"min": 0.0, "max": 2.0})
    repulsion_gain: float = field(metadata={"min": 0.0, "max": 100.0})
    repulsion_length_m: float = field(metadata={"min": 0.01, "max": 5.0})
    # Ball x where play turns from defensive to offensive (linear in between).
    defence_ball_x_m: float = field(metadata={"min": -15.0, "max": 15.0})
    offence_ball_x_m: float = field(metadata={"min": -15.0, "max": 15.0})
    # Active: at least this far from other players, at the optimum distance to the ball.
    active_clearance_m: float = field(metadata={"min": 0.0, "max": 5.0})
    active_ball_distance_m: float = field(metadata={"min": 0.0, "max": 5.0})
    active_distance_gain: float = field(metadata={"min": 0.0, "max": 100.0})
    active_angle_gain: float = field(metadata={"min": 0.0, "max": 100.0})
    # Strategic: this far behind the ball and the active position, within the x band,
    # near the horizontal centre line; repelled only by the active player.
    strategic_behind_m: float = field(metadata={"min": 0.0, "max": 10.0})
    strategic_min_x_m: float = field(metadata={"min": -15.0, "max": 15.0})
    strategic_max_x_m: float = field(metadata={"min": -15.0, "max": 15.0})
    strategic_x_gain: float = field(metadata={"min": 0.0, "max": 100.0})
    strategic_y_gain: float = field(metadata={"min": 0.0, "max": 100.0})
    strategic_clearance_m: float = field(metadata={"min": 0.0, "max": 5.0})
    # Support: away from all players, at a distance to the ball; in defence behind and aside
    # the active player, in offence near the opponent goal on the far side of the ball.
    support_clearance_m: float = field(metadata={"min": 0.0, "max": 5.0})
    support_ball_distance_m: float = field(metadata={"min": 0.0, "max": 10.0})
    support_distance_gain: float = field(metadata={"min": 0.0, "max": 100.0})
    support_behind_m: float = field(metadata={"min": -5.0, "max": 5.0})
    support_aside_m: float = field(metadata={"min": 0.0, "max": 5.0})
    support_offence_goal_distance_m: float = field(metadata={"min": 0.0, "max": 10.0})
    support_offence_y_m: float = field(metadata={"min": 0.0, "max": 10.0})
    support_formation_gain: float = field(metadata={"min": 0.0, "max": 100.0})
    # Persistence: a bonus of this depth and width at the role holder's current position.
    persistence_gain: float = field(metadata={"min": 0.0, "max": 100.0})
    persistence_radius_m: float = field(metadata={"min": 0.01, "max": 5.0})
    # Tolerance for reaching a (defending) position: tolerance_min_m when the robot heads
    # straight at it, growing linearly to tolerance_max_m when it faces away.
    tolerance_min_m: float = field(metadata={"min": 0.0, "max": 5.0})
    tolerance_max_m: float = field(metadata={"min": 0.0, "max": 5.0})
    # Goalkeeper: this far in front of its goal line, facing the ball.
    goalkeeper_line_offset_m: float = field(metadata={"min": 0.0, "max": 3.0})

    def __post_init__(self) -> None:
        if sorted(self.role_priority) != sorted(FIELD_ROLES):
            raise ValueError("role_priority must list active, strategic and support once each")
        if self.offence_ball_x_m <= self.defence_ball_x_m:
            raise ValueError("offence_ball_x_m must be larger than defence_ball_x_m")
        if self.strategic_max_x_m < self.strategic_min_x_m:
            raise ValueError("strategic_max_x_m must not be smaller than strategic_min_x_m")
        if self.tolerance_max_m < self.tolerance_min_m:
            raise ValueError("tolerance_max_m must not be smaller than tolerance_min_m")

    def weights(self, role: Role) -> UtilityWeights:
        if role is Role.ACTIVE:
            return self.active
        if role is Role.STRATEGIC:
            return self.strategic
        if role is Role.SUPPORT:
            return self.support
        raise ValueError(f"{role} has no utility (it is fixed)")
