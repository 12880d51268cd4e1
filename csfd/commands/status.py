"""`csfd status`: the running daemon's status snapshot."""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

from csfd.cliargs import add_config_dir
from csfd.runinfo import with_run_info


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("--robot", required=True)
    add_config_dir(p)
    p.add_argument("--json", action="store_true", help="print the snapshot as JSON")
    p.set_defaults(handler=with_run_info(handle))  # --json carries the run metadata


def _ms(v: float | None) -> str:
    return "-" if v is None else f"{v * 1e3:.2f}"


def _xy(p: dict[str, float] | None) -> str:
    return "-" if p is None else f"({p['x_m']:+.2f}, {p['y_m']:+.2f})"


def _pose(p: dict[str, float] | None) -> str:
    if p is None:
        return "unknown"
    return f"({p['x_m']:+.2f}, {p['y_m']:+.2f}, {math.degrees(p['theta_rad']):+.0f} deg)"


def _age(v: float | None) -> str:
    return "never" if v is None else f"{v:.2f} s ago"


def _device_line(name: str, dev: dict[str, Any]) -> str:
    """One device's health in a few words: its state and what an operator checks first."""
    state = str(dev.get("state", "connected" if dev.get("connected") else "?"))
    words = [state]
    if "last_sip_age_s" in dev:  # the Pioneer
        words += [f"last SIP {_age(dev['last_sip_age_s'])}",
                  "motors on" if dev.get("motors_enabled") else "motors off"]  # fmt: skip
        if dev.get("battery_v") is not None:
            words.append(f"{dev['battery_v']:.1f} V")
        if dev.get("stalled"):
            words.append("STALLED")
    elif "scan_rate_hz" in dev:  # the laser
        words += [f"{dev['scan_rate_hz']:.1f} scans/s", f"last scan {_age(dev['last_scan_age_s'])}"]
    elif "frames" in dev and "rate_hz" in dev:  # a camera
        words += [f"{dev['frames']} frames at {dev['rate_hz']:.0f} Hz",
                  "ball seen" if dev.get("ball_seen") else "no ball"]  # fmt: skip
        if dev.get("errors"):
            words.append(f"{dev['errors']} errors")
    elif "teammates" in dev:  # teamnet
        mates = dev["teammates"]
        present = [m for m, s in mates.items() if s.get("present")]
        absent = [m for m in mates if m not in present]
        words.append(f"teammates present: {', '.join(present) or 'none'}")
        if absent:
            words.append(f"absent: {', '.join(absent)}")
        dropped = sum(dev.get("dropped", {}).values())
        if dropped:
            words.append(f"{dropped} messages dropped")
    return f"  {name:<13} " + ", ".join(words)


def _localization_line(loc: dict[str, Any]) -> str:
    """The localizer's state and the pose's 1-sigma uncertainty."""
    words = [f"localization: {loc.get('state', '?')}"]
    sxy, sth = loc.get("sigma_xy_m"), loc.get("sigma_theta_rad")
    if isinstance(sxy, float | int) and isinstance(sth, float | int):
        words.append(f"pose +-{100 * sxy:.1f} cm, +-{math.degrees(sth):.1f} deg (1 sigma)")
    words.append(f"{loc.get('matched_lines', 0)} walls matched")
    if loc.get("half_certain") is False:
        words.append("field half not certain")
    if loc.get("dropped_scans"):
        words.append(f"{loc['dropped_scans']} scans dropped")
    return ", ".join(words)


def _ball_text(b: dict[str, Any]) -> str:
    return (f"({b['x_m']:+.2f}, {b['y_m']:+.2f}) v ({b['vx_m_s']:+.2f}, {b['vy_m_s']:+.2f}) m/s "
            f"+-{100 * b['sigma_m']:.1f} cm, seen {b['age_s']:.2f} s ago")  # fmt: skip


def _ball_line(bm: dict[str, Any]) -> str:
    """Our own camera's ball and the team's, with velocity and 1-sigma, and who it came
    from (docs/worldmodel.md)."""
    own, fused = bm.get("own"), bm.get("fused")
    words = [f"ball: own {_ball_text(own) if own else 'none'}"]
    if fused:
        words.append(f"team {_ball_text(fused)} from {', '.join(bm.get('used', []))}")
        if bm.get("rejected"):
            words.append(f"outvoted: {', '.join(bm['rejected'])}")
    else:
        words.append("team: none")
    words.append(f"{bm.get('opponents_tracked', 0)} opponents tracked")
    return "; ".join(words)


def _skill_line(skill: dict[str, Any], kicks: Any) -> str:
    """The behaviour stage: the skill, its activation and executability, haveBall."""
    held = "ball held" if skill.get("have_ball") else "no ball"
    if skill.get("name") is None:
        return f"behaviour: {skill.get('mode')}; {held}; kicks {kicks}"
    return (
        f"behaviour: {skill.get('mode')}: {skill['name']} (activation "
        f"{skill.get('activation', 0.0):.2f}, executability {skill.get('executability', 0.0):.2f}"
        f", {skill.get('status')}); {held}; kicks {kicks}"
    )


def format_status(snap: dict[str, Any]) -> str:
    """The snapshot as a short summary for a person (`--json` gives every figure)."""
    loop = snap["loop"]
    lines = [
        f"{snap['robot']}: {snap['state']}, pid {snap['pid']}, up {snap['uptime_s']:.1f} s",
        f"loop: {loop['cycles']} cycles, {loop['overruns']} overruns, "
        f"{loop['skipped_ticks']} skipped ticks; lateness p50/p99/max "
        f"{_ms(loop['lateness_p50_s'])}/{_ms(loop['lateness_p99_s'])}/"
        f"{_ms(loop['lateness_max_s'])} ms, compute p50/p99 "
        f"{_ms(loop['compute_p50_s'])}/{_ms(loop['compute_p99_s'])} ms",
    ]
    control = snap.get("control")
    if isinstance(control, dict):
        role = control.get("role") or "no role"
        ball = control.get("ball")
        command = control.get("command") or {}
        lines.append(
            f"control: {role}, {control.get('note', '')}; pose {_pose(control.get('pose'))}, "
            f"target {_xy(control.get('target'))}; ball {_xy(ball) if ball else 'not seen'}; "
            f"{len(control.get('obstacles', []))} obstacles; command "
            f"{command.get('v_m_s', 0.0):.2f} m/s, "
            f"{math.degrees(command.get('omega_rad_s', 0.0)):.0f} deg/s"
        )
        bm = control.get("ball_model")
        if isinstance(bm, dict):
            lines.append(_ball_line(bm))
        loc = control.get("localization")
        if isinstance(loc, dict):
            lines.append(_localization_line(loc))
        skill = control.get("skill")
        if isinstance(skill, dict):
            lines.append(_skill_line(skill, control.get("kicks")))
        ref = control.get("referee")
        if isinstance(ref, dict):
            heard = ref.get("phase") or "none heard (playing on its own)"
            lines.append(f"referee: {heard}; {ref.get('order')}: {ref.get('note', '')}")
    if snap["devices"]:
        lines.append("devices:")
        lines += [_device_line(name, dev) for name, dev in snap["devices"].items()]
    else:
        lines.append("devices: none")
    not_running = {k: v for k, v in snap["tasks"].items() if v != "running"}
    lines.append(
        f"tasks: all {len(snap['tasks'])} running"
        if not not_running
        else "tasks: " + ", ".join(f"{k} {v}" for k, v in not_running.items())
    )
    if snap.get("faults"):
        lines.append("faults: " + ", ".join(f"{k}={v}" for k, v in snap["faults"].items()))
    lines.append("(csfd status --json for every figure)")
    return "\n".join(lines)


def handle(args: argparse.Namespace) -> int:
    import asyncio

    from csfd.config import load_config

    config = load_config(args.config_dir, args.robot)
    from csfd.status import request_status, socket_path  # after the config: it is not light

    path = socket_path(config.status.socket_dir, args.robot)
    snap = asyncio.run(request_status(path, config.status.request_timeout_s))
    print(json.dumps(snap, indent=2) if args.json else format_status(snap))
    return 0
