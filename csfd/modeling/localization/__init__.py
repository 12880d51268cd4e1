"""Laser self-localization against the walled field (CS Freiburg's line matching).

lines: wall segments from one scan; field_model: the field's lines from FieldGeometry;
matching: segments against model lines (near a prediction, or globally); filter: the EKF
with odometry, late scans, loss, relocalization and the mirror symmetry. See
docs/localization.md.
"""

from csfd.modeling.localization.filter import (
    FilterParams,
    LocalizationSetup,
    Localizer,
    apply_goal_cue,
    step,
)

__all__ = ["FilterParams", "LocalizationSetup", "Localizer", "apply_goal_cue", "step"]
