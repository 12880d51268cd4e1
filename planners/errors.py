"""The planners package's exception tree."""


class PlannerError(Exception):
    """Root of every error a planner raises on purpose."""
