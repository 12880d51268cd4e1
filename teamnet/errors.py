"""The teamnet package's exception tree."""


class TeamnetError(Exception):
    """Root of every error teamnet raises on purpose."""
