"""The names of the registered planners: what `[planner] algorithm` may say.

planners.registry maps each name to its planner; planners.params declares them as the
choices of `algorithm`. A leaf module, so that loading the configuration imports no planner.
"""

from __future__ import annotations

POTENTIAL_FIELD = "potential_field"
VISIBILITY = "visibility"
PLANNER_NAMES = (POTENTIAL_FIELD, VISIBILITY)
