"""The view's exceptions: one tree, under CsfdError (the CLI prints one line, exit 2)."""

from __future__ import annotations

from csfd.errors import CsfdError


class ViewError(CsfdError):
    """The view cannot start or cannot read its input (the message says which and why)."""
