"""`tia calibrate` against simulated board videos whose lens is known."""

import json

import cv2
import numpy as np
import pytest

from tia_drake.cli import main
from tia_drake.human.board_video import board_frames, write_board_video
from tia_drake.recording.lens import Distorter, LensError, check_distortion, pinhole_pad, undistort

K = np.array([[1004.6, 0.0, 641.3], [0.0, 1003.9, 357.8], [0.0, 0.0, 1.0]])
DISTORTION = [-0.18, 0.05, 0.0008, -0.0006, 0.0]  # a webcam's barrel: about 80 px at the image's corners


def test_distorting_then_undistorting_gives_the_pinhole_image_back():
    """The simulator's lens warp and perception's undistortion are inverses (up to resampling)."""
    pad = pinhole_pad(K, DISTORTION, 1280, 720)
    assert 40 < pad < 200
    rng = np.random.default_rng(0)
    pinhole = cv2.GaussianBlur(rng.uniform(0, 255, (720 + 2 * pad, 1280 + 2 * pad)).astype(np.float32), (0, 0), 4)
    lensed = Distorter(K, DISTORTION, 1280, 720, pad)(pinhole)
    back = undistort(lensed, K, DISTORTION)
    inner = (slice(100, 620), slice(150, 1130))
    assert np.abs(back[inner] - pinhole[pad:-pad, pad:-pad][inner]).mean() < 0.05 * pinhole.std()
    assert np.abs(lensed[inner] - pinhole[pad:-pad, pad:-pad][inner]).mean() > 0.3 * pinhole.std()  # it did warp


def test_calibration_recovers_a_known_lens(tmp_path, capsys):
    video = tmp_path / "board.mp4"
    write_board_video(video, K, DISTORTION, 1280, 720, frames=40, seed=7)
    out = tmp_path / "cameras.json"
    assert main(["calibrate", str(video), "--out", str(out), "--name", "view1"]) == 0
    assert "RMS reprojection error" in capsys.readouterr().out
    (view,) = json.loads(out.read_text())["views"]
    found = np.array(view["K"])
    assert view["name"] == "view1" and (view["width"], view["height"]) == (1280, 720)
    assert abs(found[0, 0] / K[0, 0] - 1) < 0.005 and abs(found[1, 1] / K[1, 1] - 1) < 0.005
    assert np.hypot(*(found[:2, 2] - K[:2, 2])) < 2.0
    assert view["calibration"]["rms_px"] < 0.5 and view["calibration"]["views"] >= 12
    assert np.allclose(view["distortion"][:2], DISTORTION[:2], atol=0.02)
    # a second camera's calibration joins the first's in the same file
    images = []
    for k, frame in enumerate(board_frames(K, [0.0] * 5, 1280, 720, 20, seed=8)):
        images.append(tmp_path / f"still_{k}.png")
        cv2.imwrite(str(images[-1]), frame)
    assert main(["calibrate", *map(str, images), "--out", str(out), "--name", "view0", "--model", "none"]) == 0
    names = [v["name"] for v in json.loads(out.read_text())["views"]]
    assert names == ["view0", "view1"]
    assert json.loads(out.read_text())["views"][0]["distortion"] == [0.0] * 5


def _one_line(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith("tia: error: ")
    return err


def test_bad_calibration_inputs_are_one_line_each(tmp_path, capsys):
    blank = tmp_path / "blank.mp4"
    writer = cv2.VideoWriter(str(blank), cv2.VideoWriter_fourcc(*"mp4v"), 30, (320, 240))
    for _ in range(5):
        writer.write(np.full((240, 320, 3), 128, np.uint8))
    writer.release()
    out = tmp_path / "cameras.json"
    assert main(["calibrate", str(blank), "--out", str(out)]) == 2
    assert "is not seen in any of the 5 frames" in _one_line(capsys)
    few = tmp_path / "few.mp4"
    write_board_video(few, K, DISTORTION, 1280, 720, frames=4, seed=3)
    assert main(["calibrate", str(few), "--out", str(out)]) == 2
    assert "4 distinct views of the board in 4 frames; expected at least 12" in _one_line(capsys)
    assert main(["calibrate", str(few), "--out", str(out), "--model", "fisheye"]) == 2
    assert "--model fisheye: not a distortion model" in _one_line(capsys)
    assert main(["calibrate", str(tmp_path / "missing.mp4"), "--out", str(out)]) == 2
    assert "missing.mp4: not found" in _one_line(capsys)
    assert not out.exists()
    with pytest.raises(LensError, match="6 distortion coefficients is not a model OpenCV knows"):
        check_distortion([0.1] * 6, "cameras.json view0")
