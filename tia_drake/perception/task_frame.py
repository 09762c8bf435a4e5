"""The task frame from the ChArUco board on the table: X_TaskCamera in one image.

The board's layout and where it lies in the task frame are data (tia_drake/scene_data.py BOARD),
as a printed calibration target's are. Detection is OpenCV's ChArUco detector (sub-pixel
interpolated chessboard corners between the ArUco markers), the pose PnP (IPPE start, then
Levenberg-Marquardt refinement); the RMS reprojection error comes with every pose, and an image
where too few corners are seen gets no pose (flagged, never guessed).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from tia_drake.scene_data import BOARD


@dataclass(frozen=True)
class BoardPose:
    X_TaskCamera: RigidTransform | None  # None: the board was not seen well enough
    corners: int  # chessboard corners found
    reprojection_rms_px: float  # of the found corners under the pose (nan without a pose)


@functools.cache
def charuco_board() -> cv2.aruco.CharucoBoard:
    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, BOARD["dictionary"]))
    return cv2.aruco.CharucoBoard(tuple(BOARD["squares"]), BOARD["square"], BOARD["marker"], dictionary)


def X_TaskBoard() -> RigidTransform:
    """OpenCV's board frame in the task frame: x along task x, y along task -y, z into the table."""
    x0, y0 = BOARD["top_left"]
    return RigidTransform(RotationMatrix(np.diag([1.0, -1.0, -1.0])), [x0, y0, BOARD["height"]])


@functools.cache
def _detector() -> cv2.aruco.CharucoDetector:
    return cv2.aruco.CharucoDetector(charuco_board())


def detect_board(image: np.ndarray, K: np.ndarray, distortion: np.ndarray | None = None,
                 min_corners: int = 6) -> BoardPose:
    """The camera's pose in the task frame from one RGB (H, W, 3) or grey (H, W) uint8 image."""
    grey = image if image.ndim == 2 else cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2GRAY)
    corners, ids, _, _ = _detector().detectBoard(grey)
    n = 0 if ids is None else len(ids)
    if n < min_corners:
        return BoardPose(None, n, float("nan"))
    object_points, image_points = charuco_board().matchImagePoints(corners, ids)
    dist = np.zeros(5) if distortion is None else np.asarray(distortion, float)
    ok, rvec, tvec = cv2.solvePnP(object_points, image_points, K, dist, flags=cv2.SOLVEPNP_IPPE)
    if not ok:
        return BoardPose(None, n, float("nan"))
    rvec, tvec = cv2.solvePnPRefineLM(object_points, image_points, K, dist, rvec, tvec)
    projected, _ = cv2.projectPoints(object_points, rvec, tvec, K, dist)
    rms = float(np.sqrt(np.mean(np.sum((projected.reshape(-1, 2) - image_points.reshape(-1, 2)) ** 2, axis=1))))
    X_CameraBoard = RigidTransform(RotationMatrix(cv2.Rodrigues(rvec)[0]), tvec.ravel())
    return BoardPose(X_TaskBoard() @ X_CameraBoard.inverse(), n, rms)


class PerceptionError(RuntimeError):
    """Input perception cannot use: a missing or unreadable video, no board in it."""


def read_video(path: str | Path):
    """The frames of a video file as RGB (H, W, 3) uint8 arrays, in order."""
    path = Path(path)
    if not path.is_file():
        raise PerceptionError(f"{path}: video not found")
    video = cv2.VideoCapture(str(path))
    if not video.isOpened():
        raise PerceptionError(f"{path}: not a video OpenCV can read")
    count = 0
    while True:
        ok, frame = video.read()
        if not ok:
            break
        count += 1
        yield np.ascontiguousarray(frame[..., ::-1])
    video.release()
    if count == 0:
        raise PerceptionError(f"{path}: no frames could be decoded (empty or corrupt video)")


@dataclass(frozen=True)
class TaskFrameTrack:
    """X_TaskCamera for every frame of one view (the camera may move); nan where the board was not seen."""

    X_TaskCamera: np.ndarray  # [T, 4, 4]
    seen: np.ndarray  # [T] bool: a pose was found in this frame
    corners: np.ndarray  # [T] chessboard corners found
    reprojection_rms_px: np.ndarray  # [T], nan where not seen


def track_task_frame(video: str | Path, K: np.ndarray, distortion: np.ndarray | None = None) -> TaskFrameTrack:
    """Detects the board in every frame of `video`; frames without it are flagged, never guessed."""
    poses, corners, errors = [], [], []
    for image in read_video(video):
        found = detect_board(image, K, distortion)
        poses.append(found.X_TaskCamera.GetAsMatrix4() if found.X_TaskCamera is not None else np.full((4, 4), np.nan))
        corners.append(found.corners)
        errors.append(found.reprojection_rms_px)
    seen = ~np.isnan(np.array(poses)[:, 0, 0])
    if not seen.any():
        raise PerceptionError(f"{video}: the task frame's ChArUco board ({BOARD['squares'][0]}x{BOARD['squares'][1]} "
                              f"{BOARD['dictionary']}) is not seen in any of its {len(poses)} frames")
    return TaskFrameTrack(np.array(poses), seen, np.array(corners), np.array(errors))
