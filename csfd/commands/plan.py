"""`csfd plan`: run the path planner on a scenario and print (and draw) the plan.

    csfd plan --scenario etc/scenarios/planner/fig6b.json [--json] [--plot FILE.png]
    csfd plan --scenario many.jsonl --json        # one plan per input line
    csfd plan --scenario - --json < many.jsonl    # the same from stdin

The scenario format is csfd.scenarios.planner's. The output gives the plan, the planning time
and the motion model's driving time; with "both" the extended visibility graph's path and
driving time come next to it (figure 6b). A planner failure is reported as
{"error": {"type": ..., "message": ...}} (exit code 1); bad input as one error line (exit
code 2; in JSON-lines mode per line, the rest goes on).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from csfd.cliargs import add_config_dir, add_plot
from csfd.errors import UsageError

if TYPE_CHECKING:
    from csfd.scenarios.planner import Outcome


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--scenario", required=True, help="scenario file (JSON or JSON lines), - for stdin"
    )
    add_config_dir(p)
    p.add_argument("--json", action="store_true", help="print the plan as JSON")
    add_plot(p, "draw it (like figures 4-6)")
    p.set_defaults(handler=handle)


def _human(name: str, outcomes: list[Outcome]) -> str:
    from csfd.scenarios.planner import outcome_json

    lines = [f"{name}:"]
    for o in outcomes:
        if o.error is not None:
            lines.append(f"  {o.algorithm}: {type(o.error).__name__}: {o.error}")
            continue
        j = outcome_json(o)
        extra = ""
        if o.plan is not None:
            p = o.plan
            counters = p.search.counters()
            flags = [
                k
                for k, v in (
                    ("target not reachable", not p.reached_target),
                    ("target moved out of an obstacle", p.target_adjusted),
                    ("start in collision", p.start_in_collision),
                    ("lane", counters.get("lane_applied", False)),
                )
                if v
            ]
            if "local_minima" in counters:
                extra = f", {counters['local_minima']} local minima"
            extra += f" ({', '.join(flags)})" if flags else ""
        lines.append(
            f"  {o.algorithm}: {j['length_m']:.2f} m in {len(j['waypoints'])} waypoints, "
            f"planned in {o.time_ms:.3f} ms, drives in {j['drive_time_s']:.1f} s "
            f"(min clearance {j['drive_min_clearance_m']:.2f} m){extra}"
        )
    return "\n".join(lines)


def _read_scenarios(spec: str) -> list[tuple[str, Any]]:
    """(where, parsed JSON or the JSONDecodeError) for each scenario in the input."""
    try:
        text = sys.stdin.read() if spec == "-" else Path(spec).read_text(encoding="utf-8")
    except OSError as e:
        raise UsageError(f"{spec}: cannot read the scenario ({e.strerror})") from None
    label = "stdin" if spec == "-" else spec
    try:
        return [(label, json.loads(text))]
    except json.JSONDecodeError as e:
        if "Extra data" not in e.msg:
            lines = [ln for ln in text.splitlines() if ln.strip()]
            if len(lines) <= 1:
                raise UsageError(f"{label}: not valid JSON ({e})") from None
    out: list[tuple[str, Any]] = []
    for n, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        try:
            out.append((f"{label}:{n}", json.loads(line)))
        except json.JSONDecodeError as e:
            out.append((f"{label}:{n}", e))
    if not any(isinstance(raw, dict) for _, raw in out):
        # Not one scenario among the lines: the wrong file (a README), not many bad lines.
        raise UsageError(f"{label}: neither a JSON scenario nor JSON lines of scenarios")
    return out


def handle(args: argparse.Namespace) -> int:
    # The planners (numpy, numba) only once the work starts: --help stays light.
    from csfd.config import load_layers
    from csfd.scenarios.planner import outcome_json, parse_scenario, run_scenario

    merged, _ = load_layers(args.config_dir, None)
    defaults = {"field": merged.get("field", {}), "planner": merged.get("planner", {})}
    items = _read_scenarios(args.scenario)
    single = len(items) == 1
    status = 0
    from csfd.runinfo import run_info, run_line  # here: it costs a bad option's start-up

    if args.json and not single:  # a JSON-lines stream: the run metadata first
        print(run_line())
    for index, (where, raw) in enumerate(items):
        try:
            if isinstance(raw, json.JSONDecodeError):
                raise UsageError(f"{where}: not valid JSON ({raw})")
            sc = parse_scenario(raw, defaults, where)
        except UsageError as e:
            if single:
                raise
            print(json.dumps({"where": where, "error": {"type": "UsageError", "message": str(e)}}))
            status = max(status, 2)
            continue
        outcomes = run_scenario(sc)
        if any(o.error is not None for o in outcomes):
            status = max(status, 1)
        if args.json:
            body = [outcome_json(o) for o in outcomes]
            doc: dict[str, Any] = {"name": sc.name}
            if len(body) == 1:
                doc.update(body[0])
            else:
                doc["plans"] = body
            if single:
                doc["run"] = run_info().as_dict()
            print(json.dumps(doc))
        else:
            print(_human(sc.name, outcomes))
        if args.plot is not None:
            from csfd.plotting.planner import draw_scenario

            path = args.plot
            if not single:
                path = path.with_name(f"{path.stem}-{index:03d}{path.suffix}")
            draw_scenario(sc, outcomes, path)
    return status
