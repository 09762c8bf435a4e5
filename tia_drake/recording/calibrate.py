"""`tia calibrate`: one camera's intrinsics and lens distortion from videos or images of the printed board.

The ChArUco corners of every frame (OpenCV's CharucoDetector, the task frame's own board); frames whose corners
barely moved from a kept frame's add nothing and are skipped; then cv2.calibrateCamera over the kept views,
whose RMS reprojection error is reported. Too few distinct views is a refusal, not a poor calibration.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from tia_drake.errors import TiaError
from tia_drake.files import write_atomic
from tia_drake.perception.task_frame import _detector, charuco_board, read_video
from tia_drake.recording.lens import MODELS
from tia_drake.scene_data import BOARD

IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff"}
MIN_CORNERS = 8  # per view: fewer constrain a homography poorly
DISTINCT_PX = 0.04  # of the image diagonal: the mean corner displacement that makes a view new
MAX_VIEWS = 60  # calibrateCamera's cost grows with views; 60 well spread ones pin a phone lens down


class CalibrationError(TiaError, ValueError):
    """Inputs that cannot calibrate a camera: unreadable, without the board, too few views, mixed sizes."""


@dataclass(frozen=True)
class Calibration:
    K: np.ndarray
    distortion: np.ndarray
    width: int
    height: int
    rms_px: float
    views: int  # distinct views used
    frames: int  # frames read


def _images(inputs: list[Path]):
    for path in inputs:
        if path.suffix.lower() in IMAGE_SUFFIXES:
            image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
            if image is None:
                raise CalibrationError(f"{path}: not an image OpenCV can read")
            yield path, image
        else:
            try:
                for frame in read_video(path):
                    yield path, cv2.cvtColor(frame, cv2.COLOR_RGB2GRAY)
            except TiaError as e:
                raise CalibrationError(str(e)) from None


def board_views(inputs: list[Path]) -> tuple[list[tuple[np.ndarray, np.ndarray]], tuple[int, int], int]:
    """([(board points [n, 3], image points [n, 2])] of the distinct views, (width, height), frames read)."""
    views, ids_seen, size, frames = [], [], None, 0
    for path, grey in _images(inputs):
        frames += 1
        if size is None:
            size = grey.shape[::-1]
        elif grey.shape[::-1] != size:
            raise CalibrationError(f"{path}: {grey.shape[1]}x{grey.shape[0]} images, but the first input's are "
                                   f"{size[0]}x{size[1]}; calibrate one camera (one image size) at a time")
        corners, ids, _, _ = _detector().detectBoard(grey)
        if ids is None or len(ids) < MIN_CORNERS:
            continue
        at = dict(zip(ids.ravel().tolist(), corners.reshape(-1, 2)))
        reach = DISTINCT_PX * np.hypot(*size)
        if any(len(set(at) & set(old)) >= MIN_CORNERS
               and np.mean([np.linalg.norm(at[i] - old[i]) for i in set(at) & set(old)]) < reach for old in ids_seen):
            continue
        ids_seen.append(at)
        board_points, image_points = charuco_board().matchImagePoints(corners, ids)
        views.append((board_points.reshape(-1, 3).astype(np.float32), image_points.reshape(-1, 2).astype(np.float32)))
    return views, size, frames


def _flags(model: str) -> int:
    if model not in MODELS:
        raise CalibrationError(f"--model {model}: not a distortion model OpenCV calibrates here; expected one of "
                               f"{', '.join(MODELS)}")
    if model == "none":
        return (cv2.CALIB_FIX_K1 | cv2.CALIB_FIX_K2 | cv2.CALIB_FIX_K3 | cv2.CALIB_ZERO_TANGENT_DIST)
    return cv2.CALIB_RATIONAL_MODEL if model == "rational" else 0


def calibrate(inputs: list[str | Path], model: str = "standard", min_views: int = 12) -> Calibration:
    flags = _flags(model)
    inputs = [Path(p) for p in inputs]
    for path in inputs:
        if not path.is_file():
            raise CalibrationError(f"{path}: not found (expected a video or an image of the board)")
    views, size, frames = board_views(inputs)
    names = ", ".join(str(p) for p in inputs[:3]) + (" ..." if len(inputs) > 3 else "")
    board = f"ChArUco {BOARD['squares'][0]}x{BOARD['squares'][1]} {BOARD['dictionary']} (`tia board`)"
    if not views:
        raise CalibrationError(f"{names}: the board {board} is not seen in any of the {frames} frames")
    if len(views) < min_views:
        raise CalibrationError(f"{names}: {len(views)} distinct views of the board in {frames} frames; expected at "
                               f"least {min_views} (tilt the board and move it over the whole image between views)")
    if len(views) > MAX_VIEWS:  # evenly through the recording
        views = [views[i] for i in np.linspace(0, len(views) - 1, MAX_VIEWS).round().astype(int)]
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-9)
    rms, K, dist, _, _ = cv2.calibrateCamera([v[0] for v in views], [v[1] for v in views], size, None, None,
                                             flags=flags, criteria=criteria)
    dist = dist.ravel()[:max(MODELS[model], 5)]
    return Calibration(K, dist, size[0], size[1], float(rms), len(views), frames)


def write_cameras(out: Path, name: str, calibration: Calibration) -> None:
    """Adds (or replaces) view `name` in cameras.json `out`, keeping the other views there."""
    cameras = {"views": []}
    if out.exists():
        try:
            cameras = json.loads(out.read_text())
            assert isinstance(cameras.get("views"), list)
        except (ValueError, AssertionError, AttributeError):
            raise CalibrationError(f"--out {out}: exists but is not a cameras.json ({{'views': [...]}}); "
                                   "refusing to overwrite it") from None
    entry = {"name": name, "width": calibration.width, "height": calibration.height,
             "K": np.round(calibration.K, 6).tolist(), "distortion": np.round(calibration.distortion, 8).tolist(),
             "calibration": {"rms_px": round(calibration.rms_px, 4), "views": calibration.views}}
    cameras["views"] = [v for v in cameras["views"] if v.get("name") != name] + [entry]
    cameras["views"].sort(key=lambda v: str(v.get("name")))
    write_atomic(out, json.dumps(cameras, indent=1) + "\n")
