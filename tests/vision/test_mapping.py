"""Tsai calibration on our own scenes with known parameters, Delaunay interpolation, files."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from csfd.errors import ConfigError
from csfd.vision import tsai, tsai_calibration
from csfd.vision.calibration import (
    DelaunayMapper,
    TsaiMapper,
    load_mapper,
    write_delaunay,
    write_tsai,
)
from csfd.vision.config import CameraMount
from csfd.vision.delaunay import DelaunayMap, SampleError, read_samples, write_samples
from csfd.vision.mount import mount_camera


def _noncoplanar_target(cam: tsai.TsaiCamera, rng: np.random.Generator) -> tsai.CalibrationData:
    """A small dot matrix at three known heights in front of the robot (the paper's intrinsic
    set-up), seen with 0.1 px noise."""
    xs, ys = np.meshgrid(np.linspace(0.6, 1.4, 9), np.linspace(-0.45, 0.45, 9))
    world = np.concatenate(
        [np.stack([xs.ravel(), ys.ravel(), np.full(xs.size, z)], axis=1) for z in (0.0, 0.1, 0.2)]
    )
    img = cam.world_to_image(world)
    ok = np.all(np.isfinite(img), axis=1)
    return tsai.CalibrationData(world[ok], img[ok] + rng.normal(scale=0.1, size=img[ok].shape))


def test_noncoplanar_full_calibration_recovers_a_known_camera(mount: CameraMount) -> None:
    truth = mount_camera(mount, sx=1.01, dcx_px=3.0)
    data = _noncoplanar_target(truth, np.random.default_rng(5))
    k = truth.constants
    cam = tsai_calibration.calibrate_noncoplanar(
        data, k, cx_px=(mount.width_px - 1) / 2, cy_px=(mount.height_px - 1) / 2, full=True
    )
    assert cam.f_mm == pytest.approx(truth.f_mm, rel=0.01)
    assert cam.sx == pytest.approx(truth.sx, abs=0.002)
    assert cam.cx_px == pytest.approx(truth.cx_px, abs=1.0)
    assert cam.kappa1_per_mm2 == pytest.approx(truth.kappa1_per_mm2, rel=0.1)
    np.testing.assert_allclose(cam.centre, truth.centre, atol=0.005)
    assert tsai.calibration_errors(cam, data).distorted_image_px.mean < 0.2


def test_extrinsic_recalibration_on_a_field_target(mount: CameraMount) -> None:
    truth = mount_camera(mount)
    moved = mount_camera(dataclasses.replace(mount, tilt_rad=mount.tilt_rad + 0.03))
    xs, ys = np.meshgrid(np.linspace(0.7, 2.0, 8), np.linspace(-0.6, 0.6, 7))
    world = np.stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)], axis=1)
    img = moved.world_to_image(world)
    ok = np.all(np.isfinite(img), axis=1)
    data = tsai.CalibrationData(world[ok], img[ok])
    cam = tsai_calibration.calibrate_extrinsic(data, truth)
    np.testing.assert_allclose(cam.rotation, moved.rotation, atol=1e-7)
    np.testing.assert_allclose(cam.centre, moved.centre, atol=1e-7)


def test_pixel_to_floor_round_trip(mount: CameraMount) -> None:
    cam = mount_camera(mount)
    pts = np.array([[1.0, 0.0, 0.0], [2.5, -0.8, 0.0], [0.8, 0.5, 0.11]])
    img = cam.world_to_image(pts)
    back = np.stack([cam.image_to_plane(img[i : i + 1], pts[i, 2])[0] for i in range(3)])
    np.testing.assert_allclose(back, pts[:, :2], atol=1e-9)
    assert np.all(np.isnan(cam.image_to_plane(np.array([[160.0, 0.0]]), 0.0)))  # above horizon


def test_calibration_needs_enough_good_points(mount: CameraMount) -> None:
    k = mount_camera(mount).constants
    few = tsai.CalibrationData(np.zeros((4, 3)), np.zeros((4, 2)))
    with pytest.raises(tsai.CalibrationError, match="at least 5"):
        tsai_calibration.calibrate_coplanar(few, k, cx_px=160, cy_px=120)
    with pytest.raises(tsai.CalibrationError, match="several heights"):
        tsai_calibration.calibrate_noncoplanar(few, k, cx_px=160, cy_px=120)
    with pytest.raises(tsai.CalibrationError, match="N, 2"):
        tsai.CalibrationData(np.zeros((4, 3)), np.zeros((3, 2)))


def test_point_files_willson_and_csv(tmp_path: Path) -> None:
    a = tmp_path / "p.dat"
    a.write_text(" 1.0 2.0 0.0 100.5 20.25\n 3 4 0 7 8\n")
    b = tmp_path / "p.csv"
    b.write_text("xw,yw,zw,Xf,Yf\n1.0,2.0,0.0,100.5,20.25\n3,4,0,7,8\n")
    da, db = tsai.read_points(a), tsai.read_points(b)
    np.testing.assert_array_equal(da.world, db.world)
    np.testing.assert_array_equal(da.image, [[100.5, 20.25], [7, 8]])
    bad = tmp_path / "bad.csv"
    bad.write_text("1,2,3\n")
    with pytest.raises(tsai.CalibrationError, match="bad.csv:1: expected five numbers"):
        tsai.read_points(bad)


def test_tsai_calibration_file_round_trip(tmp_path: Path, mount: CameraMount) -> None:
    cam = mount_camera(mount)
    p = tmp_path / "calibration" / "alpha-camera0.toml"
    write_tsai(p, cam, note="test")
    back = load_mapper(p)
    assert isinstance(back, TsaiMapper)
    assert back.camera == cam
    p.write_text(p.read_text().replace("f_mm = ", "f_mm = -"))
    with pytest.raises(ConfigError, match="positive f_mm"):
        load_mapper(p)


# -- Delaunay --------------------------------------------------------------------------------


def _grid_samples() -> tuple[np.ndarray, np.ndarray]:
    u, v = np.meshgrid(np.linspace(0, 300, 7), np.linspace(100, 230, 5))
    img = np.stack([u.ravel(), v.ravel()], axis=1)
    fld = np.stack([5.0 - 0.01 * img[:, 1], 0.002 * img[:, 0] - 0.3], axis=1)  # affine
    return img, fld


def test_interpolation_is_exact_at_nodes_and_for_affine_maps() -> None:
    img, fld = _grid_samples()
    m = DelaunayMap(img, fld)
    np.testing.assert_allclose(m.map(img).xy, fld, atol=1e-12)
    q = np.array([[17.0, 111.0], [151.5, 200.25]])
    np.testing.assert_allclose(m.map(q).xy[:, 0], 5.0 - 0.01 * q[:, 1], atol=1e-12)
    np.testing.assert_allclose(m.map(q).xy[:, 1], 0.002 * q[:, 0] - 0.3, atol=1e-12)


_GRID_MAP = DelaunayMap(*_grid_samples())


@settings(max_examples=50, deadline=None)
@given(st.floats(0, 300), st.floats(100, 230))
def test_inside_the_hull_weights_are_a_convex_combination(u: float, v: float) -> None:
    img, fld = _grid_samples()
    out = _GRID_MAP.map(np.array([[u, v]]))
    assert out.inside[0]
    assert fld[:, 0].min() - 1e-9 <= out.xy[0, 0] <= fld[:, 0].max() + 1e-9


def test_outside_the_hull_there_is_no_answer() -> None:
    img, fld = _grid_samples()
    out = DelaunayMap(img, fld).map(np.array([[-5.0, 150.0], [150.0, 50.0], [10.0, 110.0]]))
    assert out.inside.tolist() == [False, False, True]
    assert np.all(np.isnan(out.xy[:2]))


def test_degenerate_samples_are_refused() -> None:
    with pytest.raises(SampleError, match="at least 3"):
        DelaunayMap(np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 1.0]]), np.zeros((3, 2)))
    with pytest.raises(SampleError, match="cannot be triangulated"):
        DelaunayMap(np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]), np.zeros((3, 2)))


def test_sample_files_round_trip(tmp_path: Path) -> None:
    img, fld = _grid_samples()
    write_samples(tmp_path / "s.csv", img, fld)
    m = read_samples(tmp_path / "s.csv")
    np.testing.assert_allclose(m.map(img).xy, fld, atol=1e-4)
    write_delaunay(tmp_path / "d.toml", m, note="test")
    back = load_mapper(tmp_path / "d.toml")
    assert isinstance(back, DelaunayMapper)
    np.testing.assert_allclose(back.ball(img, 0.11), m.map(img).xy, atol=1e-12)
    assert math.isnan(back.floor(np.array([[-10.0, 0.0]]))[0, 0])


def test_extrinsics_from_a_rendered_dot_matrix_on_the_field(mount: CameraMount) -> None:
    """The paper's large dot matrix in front of the robot: rendered, dots found, matched
    through the nominal mount and recalibrated; the camera was bumped 1.1 degrees down."""
    from csfd.sim.target_image import render_dot_target
    from csfd.vision.dot_target import calibrate_from_target_image

    nominal = mount_camera(mount)
    truth = mount_camera(dataclasses.replace(mount, tilt_rad=mount.tilt_rad + 0.02))
    xs, ys = np.meshgrid(np.arange(0.6, 1.61, 0.1), np.arange(-0.5, 0.51, 0.1))
    dots = np.stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)], axis=1)
    img = render_dot_target(
        truth,
        mount.width_px,
        mount.height_px,
        dots,
        dot_radius=0.015,
        rng=np.random.default_rng(0),
        noise_y=2.0,
    )
    cam, used = calibrate_from_target_image(img, dots, nominal)
    assert used >= 90
    np.testing.assert_allclose(cam.centre, truth.centre, atol=0.003)
    np.testing.assert_allclose(cam.rotation, truth.rotation, atol=5e-4)
