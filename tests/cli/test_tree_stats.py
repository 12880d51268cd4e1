"""csfd.tools.tree_stats: the figures the before/after notes quote, on a small made-up tree."""

from __future__ import annotations

from pathlib import Path

from csfd.tools.tree_stats import PACKAGES, measure, strongly_connected


def test_strongly_connected_groups() -> None:
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": {"e"}}
    groups = sorted(strongly_connected(graph))
    assert groups == [["a", "b", "c"], ["d"], ["e"]]


def _tree(root: Path) -> None:
    for pkg in PACKAGES:
        (root / pkg).mkdir()
        (root / pkg / "__init__.py").write_text("")
    csfd = root / "csfd"
    (csfd / "one.py").write_text("from csfd import two\n")
    (csfd / "two.py").write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from csfd import one\n"
    )
    body = "\n".join(f"    x{i} = {i}" for i in range(70))
    (csfd / "long.py").write_text(f"def long_function():\n{body}\n" + "# filler\n" * 400)


def test_measure_finds_long_files_long_functions_and_cycles(tmp_path: Path) -> None:
    _tree(tmp_path)
    stats = measure(tmp_path)
    assert stats.files_over == (("csfd/long.py", 471),)
    assert [(f.name, f.lines) for f in stats.functions_over] == [("long_function", 71)]
    assert stats.cycles == (("csfd.one", "csfd.two"),)
    # The ring closes only through the TYPE_CHECKING import.
    assert measure(tmp_path, runtime_only=True).cycles == ()
