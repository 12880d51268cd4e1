"""Progress of long work, for the person at the terminal: a bar (`track`, `steps`) or a status
line with the seconds waited (`waiting`), drawn on stderr with rich, and only when stderr is a
terminal. Piped or redirected, nothing is drawn, so logs, `--json` and tests see clean lines.
The bar is transient: when the work ends it is erased and the command's own output follows.

rich is imported only when something is drawn (the CLI's vocabulary stays light)."""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Callable, Iterable, Iterator, Sized
from typing import TYPE_CHECKING, TypeVar

if TYPE_CHECKING:
    from rich.progress import Progress, ProgressColumn

T = TypeVar("T")

# Redraws per second: often enough to look alive, rarely enough to cost nothing.
REFRESH_PER_S = 8.0


def drawing() -> bool:
    """Whether progress is drawn: stderr is a terminal."""
    return sys.stderr.isatty()


def _on_stderr(*columns: ProgressColumn | str) -> Progress:
    """A transient rich display of `columns` on stderr."""
    from rich.console import Console
    from rich.progress import Progress

    return Progress(
        *columns,
        console=Console(stderr=True),
        transient=True,
        refresh_per_second=REFRESH_PER_S,
    )


def _bar() -> Progress:
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    return _on_stderr(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TextColumn("left"),
        TimeRemainingColumn(),
    )


@contextlib.contextmanager
def steps(description: str, total: int) -> Iterator[Callable[[int], None]]:
    """A bar of `total` steps; the context gives `advance(n)` to call as work gets done."""
    if not drawing():
        yield lambda n: None
        return
    with _bar() as bar:
        task = bar.add_task(description, total=total)
        yield lambda n: bar.advance(task, n)


def track(items: Iterable[T], description: str, total: int | None = None) -> Iterator[T]:
    """`items`, drawing a bar as they are consumed (`total` for an iterable without len)."""
    if total is None and isinstance(items, Sized):
        total = len(items)
    with steps(description, total or 0) as advance:
        for item in items:
            yield item
            advance(1)


@contextlib.contextmanager
def waiting(what: str) -> Iterator[None]:
    """A status line while the context waits: "waiting for WHAT ... 12 s"."""
    if not drawing():
        yield
        return
    from rich.progress import ProgressColumn, SpinnerColumn, Task, TextColumn
    from rich.text import Text

    class Seconds(ProgressColumn):
        def render(self, task: Task) -> Text:
            return Text(f"{task.elapsed or 0.0:.0f} s")

    with _on_stderr(
        SpinnerColumn(), TextColumn("waiting for {task.description} ..."), Seconds()
    ) as line:
        line.add_task(what, total=None)
        yield
