"""Willson's published Tsai results (v3.0b3 sample data, 28-Oct-1995) reproduced.

The data are not ours to redistribute: they are read from ../shared/tsai_data relative to the
repository root, and the tolerances are the ones its README gives."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from csfd.vision import tsai, tsai_calibration
from tests.conftest import REPO

TSAI_DATA = REPO.parent / "shared" / "tsai_data"


@pytest.fixture(scope="module")
def data_dir() -> Path:
    if not TSAI_DATA.is_dir():
        pytest.skip(f"Willson's sample data folder {TSAI_DATA} is absent on this machine")
    return TSAI_DATA


@pytest.fixture(scope="module")
def expected(data_dir: Path) -> dict[str, Any]:
    result: dict[str, Any] = json.loads((data_dir / "expected.json").read_text())
    return result


def _rel(a: float, b: float) -> float:
    return abs(a - b) / abs(b)


def _deg(rad: float) -> float:
    return math.degrees(rad)


def _check_all(cam: tsai.TsaiCamera, e: dict[str, Any], rel: float) -> None:
    pairs = {
        "f": cam.f_mm,
        "kappa1": cam.kappa1_per_mm2,
        "Tx": cam.tx,
        "Ty": cam.ty,
        "Tz": cam.tz,
        "Rx_deg": _deg(cam.rx_rad),
        "Ry_deg": _deg(cam.ry_rad),
        "Rz_deg": _deg(cam.rz_rad),
        "sx": cam.sx,
        "Cx": cam.cx_px,
        "Cy": cam.cy_px,
    }
    for key, value in pairs.items():
        if key in e:
            # the logs print 6 decimals: allow half a unit of the last printed digit too
            tol = max(rel * abs(e[key]), 5e-7 if key != "kappa1" else 5e-11)
            assert abs(value - e[key]) <= tol, (key, value, e[key])


def _check_stats(errs: tsai.CalibrationErrors, e: dict[str, Any], tol_px: float) -> None:
    for name, got in (
        ("distorted_image_plane_px", errs.distorted_image_px),
        ("undistorted_image_plane_px", errs.undistorted_image_px),
    ):
        exp = e[name]
        assert got.mean == pytest.approx(exp["mean"], abs=tol_px), name
        assert got.stddev == pytest.approx(exp["stddev"], abs=tol_px), name
        assert got.max == pytest.approx(exp["max"], abs=tol_px), name
        assert got.sse == pytest.approx(exp["sse_px2"], abs=10 * tol_px), name
    obj = e["object_space_mm"]
    assert errs.object_space.mean == pytest.approx(obj["mean"], abs=tol_px)
    assert errs.object_space.max == pytest.approx(obj["max"], abs=tol_px)
    assert errs.normalized == pytest.approx(e["normalized_calibration_error"], abs=tol_px)


def test_coplanar_basic_matches_ccal(data_dir: Path, expected: dict[str, Any]) -> None:
    data = tsai.read_points(data_dir / "cc_cd.dat")
    cam = tsai_calibration.calibrate_coplanar(
        data, tsai.PHOTOMETRICS_STAR_I, cx_px=258.0, cy_px=204.0
    )
    e = expected["coplanar"]["ccal_basic_3param"]
    _check_all(cam, e, rel=1e-5)
    np.testing.assert_allclose(cam.rotation, np.array(e["R"]), atol=5e-7)
    _check_stats(tsai.calibration_errors(cam, data), e["error_stats"], tol_px=1e-5)


def test_coplanar_full_optimization_matches_ccal_fo(
    data_dir: Path, expected: dict[str, Any]
) -> None:
    data = tsai.read_points(data_dir / "cc_cd.dat")
    cam = tsai_calibration.calibrate_coplanar(
        data, tsai.PHOTOMETRICS_STAR_I, cx_px=258.0, cy_px=204.0, full=True
    )
    e = expected["coplanar"]["ccal_full_optimization"]
    # The README's criteria for the flat (f, Tz) valley.
    assert _rel(cam.f_mm, e["f"]) < 0.002
    assert _rel(cam.tz, e["Tz"]) < 0.002
    assert abs(cam.cx_px - e["Cx"]) < 0.2
    assert abs(cam.cy_px - e["Cy"]) < 0.2
    for key, value in (("Rx_deg", cam.rx_rad), ("Ry_deg", cam.ry_rad), ("Rz_deg", cam.rz_rad)):
        assert abs(_deg(value) - e[key]) < 0.005, key
    assert abs(cam.tx - e["Tx"]) < 0.05
    assert abs(cam.ty - e["Ty"]) < 0.05
    assert _rel(cam.tz / cam.f_mm, e["Tz_over_f"]) < 1e-4
    errs = tsai.calibration_errors(cam, data)
    assert (
        abs(errs.distorted_image_px.mean - e["error_stats"]["distorted_image_plane_px"]["mean"])
        < 5e-4
    )


@pytest.mark.parametrize(
    ("full", "run"),
    [(False, "nccal_basic_3param"), (True, "nccal_full_optimization")],
    ids=["nccal", "nccal_fo"],
)
def test_noncoplanar_matches_nccal(
    data_dir: Path, expected: dict[str, Any], full: bool, run: str
) -> None:
    """Willson's `nccal` (basic) and `nccal_fo` (full optimization), to the same tolerances."""
    data = tsai.read_points(data_dir / "ncc_cd.dat")
    cam = tsai_calibration.calibrate_noncoplanar(
        data, tsai.PHOTOMETRICS_STAR_I, cx_px=258.0, cy_px=204.0, full=full
    )
    e = expected["noncoplanar"][run]
    _check_all(cam, e, rel=1e-5)
    _check_stats(tsai.calibration_errors(cam, data), e["error_stats"], tol_px=1e-5)


@pytest.mark.parametrize(
    ("points", "model", "block"),
    [
        ("cc_cd.dat", "cc_cpcc.dat", "coplanar"),
        ("ncc_cd.dat", "ncc_cpcc.dat", "noncoplanar"),
    ],
)
def test_extrinsic_only_matches_ecal(
    data_dir: Path, expected: dict[str, Any], points: str, model: str, block: str
) -> None:
    data = tsai.read_points(data_dir / points)
    intrinsic = tsai.read_cpcc(data_dir / model)
    cam = tsai_calibration.calibrate_extrinsic(data, intrinsic)
    e = expected[block]["ecal_extrinsic_only"]
    _check_all(cam, e, rel=1e-6)
    # the intrinsics are untouched
    assert (cam.f_mm, cam.kappa1_per_mm2, cam.cx_px, cam.cy_px, cam.sx) == (
        intrinsic.f_mm,
        intrinsic.kappa1_per_mm2,
        intrinsic.cx_px,
        intrinsic.cy_px,
        intrinsic.sx,
    )
    if "error_stats" in e:
        _check_stats(tsai.calibration_errors(cam, data), e["error_stats"], tol_px=1e-5)


def test_published_model_error_stats(data_dir: Path, expected: dict[str, Any]) -> None:
    """Willson's own full-optimization model gives his logged error statistics."""
    data = tsai.read_points(data_dir / "cc_cd.dat")
    cam = tsai.read_cpcc(data_dir / "cc_cpcc.dat")
    e = expected["coplanar"]["ccal_full_optimization"]["error_stats"]
    _check_stats(tsai.calibration_errors(cam, data), e, tol_px=1e-6)


def test_derived_forward_and_inverse_mapping(data_dir: Path, expected: dict[str, Any]) -> None:
    cam = tsai.read_cpcc(data_dir / "cc_cpcc.dat")
    d = expected["derived_checks"]
    for pair in d["world_to_image_cc_cpcc"]:
        got = cam.world_to_image(np.array([pair["world"]], dtype=float))[0]
        np.testing.assert_allclose(got, pair["image"], atol=1e-5)
    for pair in d["image_to_world_z0_cc_cpcc"]:
        got = cam.image_to_plane(np.array([pair["image"]], dtype=float), 0.0)[0]
        np.testing.assert_allclose(got, pair["world_xy"], atol=1e-5)
    for pair in d["distorted_to_undistorted_sensor_mm_cc_cpcc"]:
        xd = pair["Xd"]
        assert xd * (1 + cam.kappa1_per_mm2 * xd * xd) == pytest.approx(pair["Xu"], abs=1e-9)
    rd_max = math.sqrt(-1.0 / (3.0 * cam.kappa1_per_mm2))
    assert rd_max == pytest.approx(d["max_barrel_radius_mm"], abs=1e-4)
