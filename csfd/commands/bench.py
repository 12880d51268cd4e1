"""`csfd bench NAME`: benchmarks (not tests).

A benchmark is a module with `add_arguments(parser)` and `run(args) -> int`, listed in BENCHES.
"""

from __future__ import annotations

import argparse
import importlib
from typing import Any

# bench name -> module implementing it
BENCHES: dict[str, str] = {
    "loop": "csfd.bench.loop",
    "roles": "csfd.bench.roles",
    "planner": "csfd.bench.planner",
    "vision": "csfd.vision.bench",
    "lms200": "csfd.bench.lms200",
    "p2os": "csfd.bench.p2os",
    "teamnet": "csfd.bench.teamnet",
}


def register(sub: argparse._SubParsersAction[Any]) -> None:
    p = sub.add_parser("bench", help="run a benchmark (medians, ratio against a baseline)")
    benches = p.add_subparsers(dest="bench", required=True, parser_class=type(p))
    for name, module_name in BENCHES.items():
        module = importlib.import_module(module_name)
        doc = (module.__doc__ or name).strip().splitlines()[0]
        bp = benches.add_parser(name, help=doc, description=module.__doc__)
        module.add_arguments(bp)
        bp.add_argument("--json", action="store_true", help="print the figures as JSON")
        bp.set_defaults(handler=module.run)
