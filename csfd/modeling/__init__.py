"""The modeling stage: device readings in, what the robot believes about the field out.

odometry (dead reckoning) -> own pose; laser scan -> obstacles; camera -> ball; all of it
with the teammates' reports -> the world model. Every step is pure: a step with memory takes
its state in and returns the new one.
"""
