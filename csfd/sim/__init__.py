"""Simulation: the shared ground-truth world and the composition of device simulators."""
