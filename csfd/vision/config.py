"""The [vision] configuration section (defaults in etc/defaults.toml). Plain dataclasses only,
so that loading the configuration imports neither OpenCV nor scipy."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

GoalColour = Literal["yellow", "blue"]
MappingMethod = Literal["tsai", "delaunay"]


@dataclass(frozen=True, slots=True)
class ColourClass:
    """One colour class: an inclusive YUV box, a display colour and a minimum region area."""

    y_min: int = field(metadata={"min": 0, "max": 255})
    y_max: int = field(metadata={"min": 0, "max": 255})
    u_min: int = field(metadata={"min": 0, "max": 255})
    u_max: int = field(metadata={"min": 0, "max": 255})
    v_min: int = field(metadata={"min": 0, "max": 255})
    v_max: int = field(metadata={"min": 0, "max": 255})
    display_rgb: tuple[int, ...] = field(metadata={"min": 0, "max": 255})
    min_area_px: int = field(metadata={"min": 1, "max": 1_000_000})

    def __post_init__(self) -> None:
        for lo, hi, name in (
            (self.y_min, self.y_max, "y"),
            (self.u_min, self.u_max, "u"),
            (self.v_min, self.v_max, "v"),
        ):
            if lo > hi:
                raise ValueError(f"{name}_min must not exceed {name}_max")
        if len(self.display_rgb) != 3:
            raise ValueError("display_rgb must have three values")


@dataclass(frozen=True, slots=True)
class CameraMount:
    """Where a camera sits on the robot and what its lens is like (robot frame, SI)."""

    x_m: float = field(metadata={"min": -1.0, "max": 1.0})
    y_m: float = field(metadata={"min": -1.0, "max": 1.0})
    height_m: float = field(metadata={"min": 0.05, "max": 2.0})
    pan_rad: float = field(metadata={"min": -3.2, "max": 3.2})
    tilt_rad: float = field(metadata={"min": -1.5, "max": 1.5})  # down is positive
    width_px: int = field(metadata={"min": 16, "max": 4096})
    height_px: int = field(metadata={"min": 16, "max": 4096})
    hfov_rad: float = field(metadata={"min": 0.1, "max": 2.5})
    kappa1_per_mm2: float = field(metadata={"min": -0.1, "max": 0.1})
    pixel_mm: float = field(metadata={"min": 0.001, "max": 0.1})
    robot_height_m: float = field(metadata={"min": 0.1, "max": 2.0})


@dataclass(frozen=True, slots=True)
class SyntheticConfig:
    """The synthetic camera of `csfd run --sim`."""

    # A compiled frame renders in about 3 ms (csfd bench render): it runs at a camera's rate.
    rate_hz: float = field(metadata={"min": 0.1, "max": 120.0})
    supersample: int = field(metadata={"min": 1, "max": 8})
    noise_y: float = field(metadata={"min": 0.0, "max": 50.0})
    noise_uv: float = field(metadata={"min": 0.0, "max": 50.0})
    seed: int = field(metadata={"min": 0, "max": 2**31 - 1})


@dataclass(frozen=True, slots=True)
class CameraConfig:
    """One camera of the robot (CS Freiburg ran one or two at 30 Hz each)."""

    # "synthetic", "opencv:<index or device path>" or "replay:<file, directory or video>"
    source: str
    # Camera calibration file, relative to the config directory; "" = the mount's ideal model.
    calibration: str
    mount: CameraMount


# The team marker colours (colour classes of the same names).
MARKER_COLOURS = ("cyan", "magenta")


@dataclass(frozen=True, slots=True)
class VisionConfig:
    enabled: bool
    capture_backend: str = field(metadata={"choices": ("any", "v4l2", "firewire")})
    rate_hz: float = field(metadata={"min": 0.1, "max": 120.0})
    # A camera read that takes longer than this is a failure (see csfd.vision.task).
    frame_timeout_s: float = field(metadata={"min": 0.01, "max": 10.0})
    # Percepts older than this are stale: consumers treat them as missing.
    stale_after_s: float = field(metadata={"min": 0.01, "max": 10.0})
    opponent_goal: GoalColour
    # Our robots' marker colour (a colour class); the opponents wear the other marker.
    team_marker: str = field(metadata={"choices": MARKER_COLOURS})
    synthetic: SyntheticConfig
    # The cameras by name (etc/robots/<name>.toml may add a second one).
    cameras: dict[str, CameraConfig]
    # Colour classes in bit order (CMVision: class k is bit k).
    colours: dict[str, ColourClass]
