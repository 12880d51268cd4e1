"""Team coordination (paper section 5): role positions from potential fields, utilities,
role assignment with hysteresis. Pure: a world-model snapshot and the teammates' utility
reports in, a decision out; no asyncio, no I/O.

The daemon's entry point is `csfd.coordination.assignment.decide`; `simulation` runs a whole
team over simulated time for the paper's statistics (`stats`).
"""
