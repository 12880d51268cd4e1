"""Unstick (soccer reference 4.2): a robot whose wheels turn but which does not move (pinned
against a wall, a goal post or another robot) backs off and turns free.

Detection: the P2OS stall flags (each SIP says whether a drive wheel stalls: commanded, but
the body does not follow). Stalled in at least `stuck_share` of the cycles of the last
`window_s`, with the base commanded to move (forwards, backwards or turning: a robot pinned
with the ball against an opponent cannot turn either), the robot is stuck. The flags are the wheels'
own word and need no pose, so a robot whose localization has gone wrong (the case that
pinned one at the end wall for a whole match) is freed as well.

Escape, in the robot's own frame (no pose needed): back off against the direction it was
pushing for `back_s` at `back_m_s`, then turn on the spot for `turn_s` (towards the field's
centre when the pose is trusted, else alternating per attempt), then a `cool_down_s` in which
no new stall counts, so that the play gets the robot going again. Both moves are DIRECT
commands: the motion stage limits the speed by the clearance on the way (behind, for the
back-off) and by the laser's age (csfd.motion.blind): nothing drives blind.

    watch = observe(watch, reading, world, trusted, now_s, params)
    if escaping(watch, params, now_s): output = step(world, watch, params, now_s)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from csfd.behaviour.params import UnstickParams
from csfd.model.geometry import Point, wrap_angle
from csfd.model.skill import MotionKind, SkillCommand, SkillName, SkillOutput, SkillStatus
from csfd.model.world import WorldModel

# Slower than this a command does not count as pushing (the simulated and the real Pioneer
# flag no stall below ~0.1 m/s either); a turn slower than this does not count as moving.
PUSHING_M_S = 0.05
TURNING_RAD_S = 0.2
# Stuck only once the samples span this share of the window (not on the first stall).
FULL_WINDOW_SHARE = 0.9
# A SIP older than this says nothing of the wheels now (P2OS sends one every 100 ms).
STALL_MAX_AGE_S = 0.3


@dataclass(frozen=True, slots=True)
class StallReading:
    """One cycle's word of the base: the stall flags and the velocities last commanded."""

    stalled: bool
    commanded_v_m_s: float
    commanded_omega_rad_s: float = 0.0

    @property
    def commanded(self) -> bool:
        return (
            abs(self.commanded_v_m_s) >= PUSHING_M_S
            or abs(self.commanded_omega_rad_s) >= TURNING_RAD_S
        )


@dataclass(frozen=True, slots=True)
class StuckWatch:
    """The recent stall samples (time, stalled under a command, commanded forward speed),
    and the escape under way: since when, which way it backs off (+1 forwards, -1
    backwards) and turns."""

    samples: tuple[tuple[float, bool, float], ...] = ()
    escape_since_s: float = -math.inf
    back_sign: float = -1.0
    turn_sign: float = 1.0
    attempts: int = 0


def _escape_s(params: UnstickParams) -> float:
    return params.back_s + params.turn_s


def escaping(watch: StuckWatch, params: UnstickParams, now_s: float) -> bool:
    """Whether an escape runs at `now_s`."""
    return 0.0 <= now_s - watch.escape_since_s < _escape_s(params)


def observe(
    watch: StuckWatch,
    reading: StallReading | None,
    world: WorldModel,
    trusted: bool,
    now_s: float,
    params: UnstickParams,
) -> StuckWatch:
    """The watch after this cycle's reading; a new escape starts when the robot is stuck
    (`trusted`: the pose is good enough to turn towards the field's centre). No reading (no
    base, or a simulator without stall flags): nothing is detected."""
    if reading is None or now_s - watch.escape_since_s < _escape_s(params) + params.cool_down_s:
        return replace(watch, samples=())
    kept = tuple(s for s in watch.samples if now_s - s[0] <= params.window_s)
    stalled_now = reading.stalled and reading.commanded
    samples = (*kept, (now_s, stalled_now, reading.commanded_v_m_s))
    stalled = [v for _, flag, v in samples if flag]
    full = now_s - samples[0][0] >= FULL_WINDOW_SHARE * params.window_s
    stuck = full and len(stalled) >= params.stuck_share * len(samples)
    if not stuck:
        return replace(watch, samples=samples)
    # Off against the push; pinned while turning (no push either way): backwards.
    pushing_m_s = sum(stalled) / len(stalled)
    back = 1.0 if pushing_m_s <= -PUSHING_M_S else -1.0
    turn = turn_sign(world, watch.attempts, trusted)
    return StuckWatch((), now_s, back, turn, watch.attempts + 1)


def turn_sign(world: WorldModel, attempts: int, trusted: bool) -> float:
    """Which way to turn free: towards the field's centre when the pose is trusted, else
    left and right by turns."""
    if trusted:
        pose = world.pose.pose
        err = wrap_angle(pose.point.bearing_to(Point(0.0, 0.0)) - pose.theta_rad)
        if abs(err) > 1e-3:
            return math.copysign(1.0, err)
    return 1.0 if attempts % 2 else -1.0


def step(world: WorldModel, watch: StuckWatch, params: UnstickParams, now_s: float) -> SkillOutput:
    """The escape's command at `now_s` (RUNNING while it lasts, SUCCEEDED at its end)."""
    pose = world.pose.pose
    t = now_s - watch.escape_since_s
    if t >= _escape_s(params):
        stay = SkillCommand(MotionKind.FACE, pose, 0.0)
        return SkillOutput(SkillName.UNSTICK, stay, SkillStatus.SUCCEEDED, "free")
    if t < params.back_s:
        v = watch.back_sign * params.back_m_s
        cmd = SkillCommand(MotionKind.DIRECT, pose, params.back_m_s, v_m_s=v)
        way = "back" if watch.back_sign < 0.0 else "forward"
        return SkillOutput(SkillName.UNSTICK, cmd, SkillStatus.RUNNING, f"stuck: off {way}")
    omega = watch.turn_sign * params.turn_rad_s
    cmd = SkillCommand(MotionKind.DIRECT, pose, 0.0, omega_rad_s=omega)
    return SkillOutput(SkillName.UNSTICK, cmd, SkillStatus.RUNNING, "stuck: turning free")


def reading(
    stalled: bool | None,
    stamp_s: float,
    now_s: float,
    commanded_v_m_s: float,
    commanded_omega_rad_s: float = 0.0,
) -> StallReading | None:
    """The base's word for `observe` from its newest SIP's stall flags (None: no SIP) and
    their time; None when there is none or it is older than STALL_MAX_AGE_S."""
    if stalled is None or not now_s - stamp_s <= STALL_MAX_AGE_S:
        return None
    return StallReading(stalled, commanded_v_m_s, commanded_omega_rad_s)
