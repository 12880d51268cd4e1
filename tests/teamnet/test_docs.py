"""docs/teamnet.md shows the message tables as declared (it quotes schema_markdown())."""

from __future__ import annotations

from pathlib import Path

from teamnet.messages import schema_markdown

DOCS = Path(__file__).resolve().parents[2] / "docs" / "teamnet.md"


def test_the_docs_show_the_declared_tables() -> None:
    assert schema_markdown() in DOCS.read_text(encoding="utf-8")
