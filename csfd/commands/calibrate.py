"""`csfd calibrate tsai|delaunay`: calibrate a camera's image -> robot-frame mapping into the
configuration directory's calibration/ folder (or `--out FILE`; `--dry-run` writes nothing),
saying where before it writes; `csfd calibrate colours`: a colour class's YUV box, printed.
Example inputs: etc/calibration/examples/ (docs/vision.md)."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from csfd.cliargs import add_config_dir, add_plot, positive_int, writable_file
from csfd.errors import UsageError
from csfd.runinfo import with_run_info

if TYPE_CHECKING:
    from csfd.vision import tsai
    from csfd.vision.config import CameraMount


def configure(p: argparse.ArgumentParser) -> None:
    methods = p.add_subparsers(dest="method", required=True, metavar="METHOD")
    t = methods.add_parser("tsai", help="Tsai calibration from world <-> pixel points")
    t.add_argument("--points", type=Path, required=True, help="xw yw zw Xf Yf per line, or CSV")
    t.add_argument("--full", action="store_true", help="full optimization (image centre too)")
    t.add_argument(
        "--intrinsics", type=Path, help="known intrinsics (calibration TOML): extrinsics only"
    )
    t.add_argument(
        "--constants",
        choices=("mount", "photometrics"),
        default="mount",
        help="sensor constants: the configured mount's, or Willson's Photometrics Star I",
    )
    t.add_argument("--cx", type=float, help="starting image centre x (default: image centre)")
    t.add_argument("--cy", type=float, help="starting image centre y")
    d = methods.add_parser("delaunay", help="interpolation from pixel <-> field samples")
    d.add_argument("--samples", type=Path, required=True, help="u_px v_px x_m y_m per line, CSV")
    c = methods.add_parser(
        "colours", help="a colour class's YUV box from example images with marked regions"
    )
    c.add_argument("--colour", required=True, help="class name, e.g. orange")
    c.add_argument(
        "--example",
        nargs=2,
        action="append",
        metavar=("IMAGE", "MASK"),
        required=True,
        help="an image (PNG/JPEG, or .npy YUV) and a mask image whose non-zero pixels mark "
        "the colour; repeat for more examples",
    )
    c.add_argument("--display-rgb", default="255,128,0", help="display colour R,G,B")
    c.add_argument("--min-area-px", type=positive_int, default=20)
    c.add_argument("--coverage", type=float, default=0.99, help="share of marked pixels kept")
    c.add_argument("--json", action="store_true")
    c.set_defaults(handler=with_run_info(_colours))  # --json: with the run metadata
    for q in (t, d):
        add_config_dir(q)
        q.add_argument("--robot", default="alpha", help="robot whose camera this is")
        q.add_argument("--camera", default="front", help="camera name in [vision.cameras]")
        q.add_argument(
            "--out",
            type=writable_file,
            help="output file (default: CONFIG_DIR/calibration/ROBOT-CAMERA.toml)",
        )
        q.add_argument("--dry-run", action="store_true", help="do not write a file")
        q.add_argument("--json", action="store_true", help="print the result as JSON")
        add_plot(q, "draw the calibration")
    t.set_defaults(handler=with_run_info(_tsai))
    d.set_defaults(handler=with_run_info(_delaunay))


def _out(args: argparse.Namespace) -> Path:
    out: Path = args.out or args.config_dir / "calibration" / f"{args.robot}-{args.camera}.toml"
    return out


def _tell_destination(args: argparse.Namespace, out: Path) -> None:
    """One line on stderr, before anything is written (stdout stays the result)."""
    if args.dry_run:
        sys.stderr.write("dry run: nothing is written\n")
    elif args.out is None:
        sys.stderr.write(
            f"writing {out} (the configuration's calibration; --out FILE or --dry-run to change)\n"
        )
    else:
        sys.stderr.write(f"writing {out}\n")
    sys.stderr.flush()


def _tsai(args: argparse.Namespace) -> int:
    # The calibration's numerics (numpy, scipy) only once the work starts.
    from csfd.config import load_config
    from csfd.vision import tsai
    from csfd.vision.calibration import write_tsai

    cfg = load_config(args.config_dir, args.robot)
    if args.camera not in cfg.vision.cameras:
        raise UsageError(f"no camera {args.camera!r}; configured: {', '.join(cfg.vision.cameras)}")
    try:
        data = tsai.read_points(args.points)
        cam, kind = _tsai_camera(args, data, cfg.vision.cameras[args.camera].mount)
    except tsai.CalibrationError as e:
        raise UsageError(str(e)) from None
    errs = tsai.calibration_errors(cam, data)
    out = _out(args)
    _tell_destination(args, out)
    if not args.dry_run:
        write_tsai(out, cam, note=f"{kind}, {data.n} points from {args.points}", errors=errs)
    if args.plot:
        from csfd.plotting.vision import tsai_fit

        tsai_fit(args.plot, cam, data)
    result = {
        "method": "tsai",
        "kind": kind,
        "points": data.n,
        "f_mm": cam.f_mm,
        "kappa1_per_mm2": cam.kappa1_per_mm2,
        "cx_px": cam.cx_px,
        "cy_px": cam.cy_px,
        "sx": cam.sx,
        "t": [cam.tx, cam.ty, cam.tz],
        "r_deg": [math.degrees(a) for a in (cam.rx_rad, cam.ry_rad, cam.rz_rad)],
        "distorted_error_mean_px": errs.distorted_image_px.mean,
        "distorted_error_max_px": errs.distorted_image_px.max,
        "normalized_calibration_error": errs.normalized,
        "written": None if args.dry_run else str(out),
    }
    _report(args, result)
    return 0


def _tsai_camera(
    args: argparse.Namespace, data: tsai.CalibrationData, m: CameraMount
) -> tuple[tsai.TsaiCamera, str]:
    """The calibrated camera and what kind of calibration gave it: extrinsic only on
    --intrinsics, else coplanar or not as the points are, basic or --full."""
    from csfd.vision import tsai, tsai_calibration
    from csfd.vision.mount import mount_camera

    if args.intrinsics is not None:
        from csfd.vision.calibration import TsaiMapper, load_mapper

        known = load_mapper(args.intrinsics)
        if not isinstance(known, TsaiMapper):
            raise UsageError(f"{args.intrinsics}: not a Tsai calibration")
        return tsai_calibration.calibrate_extrinsic(data, known.camera), "extrinsic only"
    if args.constants == "photometrics":
        k, cx, cy = tsai.PHOTOMETRICS_STAR_I, 258.0, 204.0
    else:
        k = mount_camera(m).constants
        cx, cy = (m.width_px - 1) / 2, (m.height_px - 1) / 2
    cx = cx if args.cx is None else args.cx
    cy = cy if args.cy is None else args.cy
    fn = (
        tsai_calibration.calibrate_coplanar
        if data.coplanar
        else tsai_calibration.calibrate_noncoplanar
    )
    kind = ("coplanar" if data.coplanar else "non-coplanar") + (
        " full optimization" if args.full else " basic"
    )
    return fn(data, k, cx_px=cx, cy_px=cy, full=args.full), kind


def _delaunay(args: argparse.Namespace) -> int:
    from csfd.vision.calibration import write_delaunay
    from csfd.vision.delaunay import SampleError, read_samples

    try:
        m = read_samples(args.samples)
    except SampleError as e:
        raise UsageError(str(e)) from None
    out = _out(args)
    _tell_destination(args, out)
    if not args.dry_run:
        write_delaunay(out, m, note=f"{len(m.image_px)} samples from {args.samples}")
    if args.plot:
        from csfd.plotting.vision import delaunay_map

        delaunay_map(args.plot, m)
    _report(
        args,
        {
            "method": "delaunay",
            "samples": len(m.image_px),
            "triangles": len(m.triangles),
            "written": None if args.dry_run else str(out),
        },
    )
    return 0


def _report(args: argparse.Namespace, result: dict[str, Any]) -> None:
    if args.json:
        print(json.dumps(result))
    else:
        for k, v in result.items():
            print(f"{k}: {v}")
    sys.stdout.flush()


def _colours(args: argparse.Namespace) -> int:
    import cv2
    import numpy as np

    from csfd.vision.segmentation import learn_class
    from drivers.camera.replay import load_image
    from drivers.camera.source import CameraError

    try:
        rgb = tuple(int(v) for v in args.display_rgb.split(","))
    except ValueError:
        rgb = ()
    if len(rgb) != 3 or not all(0 <= v <= 255 for v in rgb):
        raise UsageError(f"--display-rgb must be R,G,B in 0..255, got {args.display_rgb!r}")
    if not 0.5 <= args.coverage <= 1.0:
        raise UsageError("--coverage must be between 0.5 and 1")
    images, masks = [], []
    for image_path, mask_path in args.example:
        try:
            images.append(load_image(Path(image_path)))
        except CameraError as e:
            raise UsageError(str(e)) from None
        mask = cv2.imread(mask_path, cv2.IMREAD_GRAYSCALE)
        if mask is None:
            raise UsageError(f"{mask_path}: cannot read this mask image")
        masks.append(np.asarray(mask) > 0)
    try:
        cls = learn_class(
            images,
            masks,
            display_rgb=(rgb[0], rgb[1], rgb[2]),
            min_area_px=args.min_area_px,
            coverage=args.coverage,
        )
    except ValueError as e:
        raise UsageError(str(e)) from None
    if args.json:
        print(json.dumps({"colour": args.colour, **{k: getattr(cls, k) for k in cls.__slots__}}))
    else:
        print(f"[vision.colours.{args.colour}]")
        for k in cls.__slots__:
            v = getattr(cls, k)
            print(f"{k} = {list(v) if isinstance(v, tuple) else v}")
    return 0
