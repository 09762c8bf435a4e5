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

from tia_drake.errors import TiaError
from tia_drake.scene_data import BOARD


@dataclass(frozen=True)
class BoardPose:
    X_TaskCamera: RigidTransform | None  # None: the board was not seen well enough
    corners: int  # chessboard corners found
    reprojection_rms_px: float  # of the found corners under the pose (nan without a pose)
    object_points: np.ndarray | None = None  # [n, 3] board-frame corners found, and where: [n, 2] pixels
    image_points: np.ndarray | None = None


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
    return BoardPose(X_TaskBoard() @ X_CameraBoard.inverse(), n, rms, object_points.reshape(-1, 3),
                     image_points.reshape(-1, 2))


class PerceptionError(TiaError, RuntimeError):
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
        yield cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)  # the same bytes as frame[..., ::-1] copied, 10x faster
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
    carried: np.ndarray | None = None  # [T] bool: board hidden, pose carried from a frame the image shows the
    #                                     camera had not moved from (see _carry_still)


def _still_spans(poses: np.ndarray, seen: np.ndarray, metres: float, degrees: float) -> list[list[int]]:
    """Runs of seen frames whose poses stay within (metres, degrees) of the run's first frame."""
    spans: list[list[int]] = []
    for t in np.nonzero(seen)[0]:
        if spans:
            ref = poses[spans[-1][0]]
            angle = np.degrees(np.arccos(np.clip((np.trace(ref[:3, :3].T @ poses[t][:3, :3]) - 1) / 2, -1, 1)))
            if np.linalg.norm(ref[:3, 3] - poses[t][:3, 3]) < metres and angle < degrees:
                spans[-1].append(int(t))
                continue
        spans.append([int(t)])
    return spans


def _fuse(found: list[BoardPose], span: list[int], K, dist) -> tuple[np.ndarray, float] | None:
    """One pose from the corners of every frame in `span` (a camera that did not move), if they agree."""
    obj = np.concatenate([found[t].object_points for t in span])
    img = np.concatenate([found[t].image_points for t in span])
    X_CameraBoard = (X_TaskBoard().inverse() @ RigidTransform(np.nanmedian([found[t].X_TaskCamera.GetAsMatrix4()
                                                                              for t in span], axis=0))).inverse()
    rvec = cv2.Rodrigues(X_CameraBoard.rotation().matrix())[0]
    tvec = np.array(X_CameraBoard.translation(), float).reshape(3, 1)
    rvec, tvec = cv2.solvePnPRefineLM(obj, img, K, dist, rvec, tvec)
    projected, _ = cv2.projectPoints(obj, rvec, tvec, K, dist)
    rms = float(np.sqrt(np.mean(np.sum((projected.reshape(-1, 2) - img) ** 2, axis=1))))
    alone = np.mean([found[t].reprojection_rms_px for t in span])
    if rms > 1.5 * alone + 0.3:  # the corners disagree more than one frame's noise: the camera moved
        return None
    X = X_TaskBoard() @ RigidTransform(RotationMatrix(cv2.Rodrigues(rvec)[0]), tvec.ravel()).inverse()
    return X.GetAsMatrix4(), rms


def track_frames(images, K: np.ndarray, distortion: np.ndarray | None = None, name: str = "video",
                 still_mm: float = 8.0, still_deg: float = 0.5) -> TaskFrameTrack:
    """Detects the board in every frame; frames without it are flagged, never guessed. Where the camera
    stood still (consecutive poses within the frame-to-frame noise, and one pose explains all their
    corners as well as each frame's own does), the frames share one pose fitted to all their corners."""
    images = list(images)
    found = [detect_board(image, K, distortion) for image in images]
    poses = np.array([f.X_TaskCamera.GetAsMatrix4() if f.X_TaskCamera is not None else np.full((4, 4), np.nan)
                      for f in found]).reshape(-1, 4, 4)
    errors = np.array([f.reprojection_rms_px for f in found])
    seen = ~np.isnan(poses[:, 0, 0])
    if not seen.any():
        raise PerceptionError(f"{name}: the task frame's ChArUco board ({BOARD['squares'][0]}x{BOARD['squares'][1]} "
                              f"{BOARD['dictionary']}) is not seen in any of its {len(poses)} frames")
    dist = np.zeros(5) if distortion is None else np.asarray(distortion, float)
    for span in _still_spans(poses, seen, still_mm / 1000, still_deg):
        fused = _fuse(found, span, K, dist) if len(span) > 1 else None
        if fused is not None:
            poses[span], errors[span] = fused
    carried = _carry_still(images, poses, seen, np.array([f.corners for f in found]))
    return TaskFrameTrack(poses, seen, np.array([f.corners for f in found]), errors, carried)


def _carry_still(images, poses: np.ndarray, seen: np.ndarray, corners: np.ndarray, max_shift_px: float = 0.25,
                 min_response: float = 0.08, tries: int = 3) -> np.ndarray:
    """Fills frames where the hand hides the board with the pose of a frame that has one (those that saw
    the most corners first), where phase correlation of the two whole images (the static scene dominates
    it) finds no shift: a tripod camera that did not move. A moving camera's frames stay unposed.
    Returns which frames were filled."""
    carried = np.zeros(len(poses), bool)
    posed = np.nonzero(seen)[0]
    grey = {}

    def g(t):
        if t not in grey:
            image = images[t]
            grey[t] = np.float32(image if image.ndim == 2
                                 else cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2GRAY))
        return grey[t]

    window = None
    for t in np.nonzero(~seen)[0]:
        if window is None:
            window = cv2.createHanningWindow(g(t).shape[::-1], cv2.CV_32F)
        for source in sorted(posed, key=lambda k: (-corners[k], abs(k - t)))[:tries]:
            (dx, dy), response = cv2.phaseCorrelate(g(source), g(t), window)
            if np.hypot(dx, dy) < max_shift_px and response > min_response:
                poses[t], carried[t] = poses[source], True
                break
    return carried


def track_task_frame(video: str | Path, K: np.ndarray, distortion: np.ndarray | None = None) -> TaskFrameTrack:
    """track_frames over the frames of a video file."""
    return track_frames(read_video(video), K, distortion, str(video))
