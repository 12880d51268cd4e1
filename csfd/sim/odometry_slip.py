"""The simulated base's odometry error (`[robot.sim_odometry]`): how far the wheels' counts
are off the body's true motion. A plain config value: csfd.config reads it without loading
the simulator; csfd.sim.pioneer's bodies apply it."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True, slots=True)
class OdometrySlip:
    """How far the odometry is off the body's true motion: it reads (1 + `scale_error`)
    times the distance driven and (1 + `turn_scale_error`) times the angle turned, plus
    `heading_drift_rad_per_m` of turn per metre (counter-clockwise) that the body never
    made. All zero: exact odometry."""

    scale_error: float = field(metadata={"min": -0.5, "max": 0.5})
    turn_scale_error: float = field(metadata={"min": -0.5, "max": 0.5})
    heading_drift_rad_per_m: float = field(metadata={"min": -1.0, "max": 1.0})

    def true_motion(self, distance_m: float, turn_rad: float) -> tuple[float, float]:
        """The body's motion when the wheels count `distance_m` and `turn_rad`."""
        true_distance = distance_m / (1.0 + self.scale_error)
        drift = self.heading_drift_rad_per_m * abs(true_distance)
        return true_distance, (turn_rad - drift) / (1.0 + self.turn_scale_error)


NO_SLIP = OdometrySlip(0.0, 0.0, 0.0)
