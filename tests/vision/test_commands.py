"""`csfd vision` and `csfd calibrate` as a user runs them."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from csfd.cli import main
from csfd.vision.calibration import DelaunayMapper, TsaiMapper, load_mapper
from csfd.vision.mount import mount_camera
from tests.conftest import ETC


def test_vision_on_the_synthetic_camera(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    plot = tmp_path / "v.png"
    code = main(["vision", "--pose=-1,0,0", "--ball=0.5,-0.3", "--json", "--plot", str(plot)])
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    ball = out["ball"]
    assert math.hypot(ball["x_m"] - 1.5, ball["y_m"] + 0.3) < 0.05
    assert out["goals"][0]["kind"] == "opponent_goal"
    assert plot.stat().st_size > 10_000


def test_vision_on_a_replayed_file_and_a_bad_one(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, rendered_scene: np.ndarray
) -> None:
    np.save(tmp_path / "f.npy", rendered_scene)
    assert main(["vision", "--source", str(tmp_path / "f.npy"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["ball"] is not None
    (tmp_path / "bad.png").write_bytes(b"xx")
    assert main(["vision", "--source", str(tmp_path / "bad.png")]) == 2
    assert "cannot read this image" in capsys.readouterr().err


def test_calibrate_tsai_writes_a_loadable_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from csfd.config import load_config

    m = load_config(ETC, "alpha").vision.cameras["front"].mount
    truth = mount_camera(m)
    xs, ys = np.meshgrid(np.linspace(0.7, 2.0, 8), np.linspace(-0.6, 0.6, 7))
    world = np.stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)], axis=1)
    img = truth.world_to_image(world)
    pts = tmp_path / "points.csv"
    pts.write_text(
        "xw,yw,zw,Xf,Yf\n"
        + "".join(f"{a},{b},{c},{u},{v}\n" for (a, b, c), (u, v) in zip(world, img, strict=True))
    )
    out = tmp_path / "cal.toml"
    code = main(
        [
            "calibrate",
            "tsai",
            "--points",
            str(pts),
            "--full",
            "--out",
            str(out),
            "--json",
            "--plot",
            str(tmp_path / "t.png"),
        ]
    )
    assert code == 0
    res = json.loads(capsys.readouterr().out)
    assert res["distorted_error_mean_px"] < 0.01
    back = load_mapper(out)
    assert isinstance(back, TsaiMapper)
    np.testing.assert_allclose(back.camera.centre, truth.centre, atol=1e-3)
    bad = tmp_path / "few.csv"
    bad.write_text("1,2,0,3,4\n")
    assert main(["calibrate", "tsai", "--points", str(bad), "--out", str(out)]) == 2
    assert "at least 5 points" in capsys.readouterr().err


def test_calibrate_delaunay_and_its_figure(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    s = tmp_path / "s.csv"
    u, v = np.meshgrid(np.linspace(0, 300, 6), np.linspace(100, 230, 5))
    s.write_text(
        "u_px,v_px,x_m,y_m\n"
        + "".join(
            f"{a},{b},{5 - 0.01 * b},{0.002 * a}\n"
            for a, b in zip(u.ravel(), v.ravel(), strict=True)
        )
    )
    out = tmp_path / "d.toml"
    plot = tmp_path / "fig2.png"
    assert (
        main(
            [
                "calibrate",
                "delaunay",
                "--samples",
                str(s),
                "--out",
                str(out),
                "--plot",
                str(plot),
                "--json",
            ]
        )
        == 0
    )
    res = json.loads(capsys.readouterr().out)
    assert res["samples"] == 30
    assert res["triangles"] > 30
    assert isinstance(load_mapper(out), DelaunayMapper)
    assert plot.stat().st_size > 10_000


def test_calibrate_colours_from_a_marked_example(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    rendered_scene: np.ndarray,
    ball_mask: np.ndarray,
) -> None:
    import cv2

    np.save(tmp_path / "img.npy", rendered_scene)
    cv2.imwrite(str(tmp_path / "mask.png"), ball_mask.astype(np.uint8) * 255)
    args = ["calibrate", "colours", "--colour", "orange", "--json"]
    assert main([*args, "--example", str(tmp_path / "img.npy"), str(tmp_path / "mask.png")]) == 0
    c = json.loads(capsys.readouterr().out)
    marked = rendered_scene[ball_mask]
    assert c["v_min"] <= int(np.percentile(marked[:, 2], 5))
    assert c["v_max"] >= int(np.percentile(marked[:, 2], 95))
    assert c["v_min"] > 140  # well away from the carpet and the lines
    empty = tmp_path / "empty.png"
    cv2.imwrite(str(empty), np.zeros(ball_mask.shape, np.uint8))
    assert main([*args, "--example", str(tmp_path / "img.npy"), str(empty)]) == 2
    assert "mark no pixels" in capsys.readouterr().err
