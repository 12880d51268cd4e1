"""Figures of the source tree's shape, for before/after notes of a restructuring.

Prints the Python files over `--max-file-lines` lines, the functions over `--max-function-lines`
lines (from the AST: a function's own span, decorators included), and the import cycles
between modules of our packages (strongly connected groups of grimp's import graph, lazy and
TYPE_CHECKING imports counted: each is an edge a reader has to follow; `--runtime-only`
leaves the TYPE_CHECKING ones out).

    python -m csfd.tools.tree_stats [--root DIR] [--json]

`--root` is the checkout to measure (default: this one); it is put first on sys.path so that
grimp reads that tree's packages. Run it on an older commit with a git worktree:

    git worktree add /tmp/before REV && python -m csfd.tools.tree_stats --root /tmp/before
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import json
import subprocess
import sys
from collections.abc import Iterable, Mapping
from pathlib import Path

PACKAGES = ("csfd", "drivers", "planners", "teamnet")
MAX_FILE_LINES = 400
MAX_FUNCTION_LINES = 60


@dataclasses.dataclass(frozen=True, slots=True)
class LongFunction:
    file: str
    name: str  # qualified: Class.method, outer.inner
    lines: int


@dataclasses.dataclass(frozen=True, slots=True)
class TreeStats:
    files_over: tuple[tuple[str, int], ...]  # (path, lines), longest first
    functions_over: tuple[LongFunction, ...]  # longest first
    cycles: tuple[tuple[str, ...], ...]  # each a sorted group of modules importing in a ring
    python_files: int
    python_lines: int


def _sources(root: Path) -> list[Path]:
    return sorted(p for pkg in PACKAGES for p in (root / pkg).rglob("*.py"))


def _functions(tree: ast.AST) -> Iterable[tuple[str, int]]:
    """(qualified name, lines) of every function in the module, nested ones too."""

    def walk(node: ast.AST, prefix: str) -> Iterable[tuple[str, int]]:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                name = f"{prefix}{child.name}"
                if not isinstance(child, ast.ClassDef):
                    first = min([child.lineno, *(d.lineno for d in child.decorator_list)])
                    assert child.end_lineno is not None
                    yield name, child.end_lineno - first + 1
                yield from walk(child, f"{name}.")
            else:
                yield from walk(child, prefix)

    return walk(tree, "")


def strongly_connected(graph: Mapping[str, Iterable[str]]) -> list[list[str]]:
    """Tarjan's strongly connected components of a directed graph, iteratively (deep import
    chains must not hit the recursion limit)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    out: list[list[str]] = []
    for start in sorted(graph):
        if start in index:
            continue
        work = [(start, iter(sorted(graph.get(start, ()))))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on_stack.add(start)
        while work:
            node, successors = work[-1]
            for nxt in successors:
                if nxt not in index:
                    index[nxt] = low[nxt] = len(index)
                    stack.append(nxt)
                    on_stack.add(nxt)
                    work.append((nxt, iter(sorted(graph.get(nxt, ())))))
                    break
                if nxt in on_stack:
                    low[node] = min(low[node], index[nxt])
            else:
                work.pop()
                if work:
                    parent = work[-1][0]
                    low[parent] = min(low[parent], low[node])
                if low[node] == index[node]:
                    group = []
                    while True:
                        member = stack.pop()
                        on_stack.discard(member)
                        group.append(member)
                        if member == node:
                            break
                    out.append(sorted(group))
    return out


# grimp parses a whole tree in well under a minute on the shared 2-core machine.
GRAPH_TIMEOUT_S = 300.0

# Run in a child interpreter: this process has imported csfd from its own checkout, and grimp
# must find the packages of `root` instead.
_EDGES_SCRIPT = """
import json, sys
sys.path.insert(0, sys.argv[1])
import grimp
runtime_only = sys.argv[2] == "runtime"
graph = grimp.build_graph(
    *sys.argv[3:], cache_dir=None, exclude_type_checking_imports=runtime_only
)
print(json.dumps({m: sorted(graph.find_modules_directly_imported_by(m)) for m in graph.modules}))
"""


def import_edges(root: Path, runtime_only: bool = False) -> dict[str, set[str]]:
    """module -> the modules of our packages it imports (grimp's graph of `root`);
    `runtime_only` leaves out the imports under `if TYPE_CHECKING:`."""
    kind = "runtime" if runtime_only else "all"
    done = subprocess.run(
        [sys.executable, "-c", _EDGES_SCRIPT, str(root), kind, *PACKAGES],
        cwd=root,
        capture_output=True,
        text=True,
        timeout=GRAPH_TIMEOUT_S,
        check=False,
    )
    if done.returncode != 0:
        raise RuntimeError(f"grimp failed on {root}: {done.stderr.strip()}")
    return {m: set(targets) for m, targets in json.loads(done.stdout).items()}


def import_cycles(root: Path, runtime_only: bool = False) -> list[tuple[str, ...]]:
    edges = import_edges(root, runtime_only)
    # A package's __init__ importing its own submodule is how packages work, not a cycle.
    for m, targets in edges.items():
        edges[m] = {t for t in targets if not t.startswith(f"{m}.")}
    return sorted(tuple(g) for g in strongly_connected(edges) if len(g) > 1)


def measure(
    root: Path,
    max_file_lines: int = MAX_FILE_LINES,
    max_function_lines: int = MAX_FUNCTION_LINES,
    runtime_only: bool = False,
) -> TreeStats:
    files = []
    functions = []
    total = 0
    sources = _sources(root)
    for path in sources:
        text = path.read_text(encoding="utf-8")
        rel = path.relative_to(root).as_posix()
        n = len(text.splitlines())
        total += n
        if n > max_file_lines:
            files.append((rel, n))
        for name, lines in _functions(ast.parse(text, filename=rel)):
            if lines > max_function_lines:
                functions.append(LongFunction(rel, name, lines))
    return TreeStats(
        files_over=tuple(sorted(files, key=lambda f: (-f[1], f[0]))),
        functions_over=tuple(sorted(functions, key=lambda f: (-f.lines, f.file, f.name))),
        cycles=tuple(import_cycles(root, runtime_only)),
        python_files=len(sources),
        python_lines=total,
    )


def format_stats(stats: TreeStats, max_file_lines: int, max_function_lines: int) -> str:
    lines = [f"{stats.python_files} Python files, {stats.python_lines} lines in {PACKAGES}"]
    lines.append(f"files over {max_file_lines} lines: {len(stats.files_over)}")
    lines += [f"  {n:5d}  {f}" for f, n in stats.files_over]
    lines.append(f"functions over {max_function_lines} lines: {len(stats.functions_over)}")
    lines += [f"  {f.lines:5d}  {f.file}: {f.name}" for f in stats.functions_over]
    lines.append(f"import cycles between modules: {len(stats.cycles)}")
    lines += [f"  {' <-> '.join(group)}" for group in stats.cycles]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m csfd.tools.tree_stats", description=__doc__)
    p.add_argument("--root", type=Path, default=Path(__file__).resolve().parents[2])
    p.add_argument("--max-file-lines", type=int, default=MAX_FILE_LINES)
    p.add_argument("--max-function-lines", type=int, default=MAX_FUNCTION_LINES)
    p.add_argument(
        "--runtime-only",
        action="store_true",
        help="cycles without the imports under `if TYPE_CHECKING:` (default: every import)",
    )
    p.add_argument("--json", action="store_true", help="the figures as one JSON object")
    args = p.parse_args(argv)
    root: Path = args.root.resolve()
    if not all((root / pkg).is_dir() for pkg in PACKAGES):
        p.error(f"{root} is not a csfd checkout (needs {', '.join(PACKAGES)})")
    stats = measure(root, args.max_file_lines, args.max_function_lines, args.runtime_only)
    if args.json:
        print(json.dumps(dataclasses.asdict(stats)))
    else:
        print(format_stats(stats, args.max_file_lines, args.max_function_lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
