"""The behaviour stage: the world model in, where to go and how to get there out.

coordination (the role and its target pose, or a commanded `--goto` destination) -> Goal;
positioning (drive there, or hold the place and face the ball) -> MotionRequest.
"""
