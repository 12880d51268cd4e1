"""csfd: the CS Freiburg robot daemon. Kept import-light: planners and teamnet import csfd.model."""

__version__ = "0.1.0"
