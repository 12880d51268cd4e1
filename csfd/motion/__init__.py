"""The motion stage: a motion request in, the velocity command for the base out.

planning (the configured planner of planners.registry, made once at start) -> path
following (speed by clearance) -> the blind guard (no forward motion without a fresh laser
scan) -> MotionCommand. Sending it to the base is left to the caller (csfd.robot), at the
edge.
"""
