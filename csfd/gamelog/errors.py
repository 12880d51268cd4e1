"""The game log's exception tree."""

from csfd.errors import CsfdError


class GamelogError(CsfdError):
    """A game log cannot be read or reported on (no logs, an unreadable file)."""
