"""A simulated calibration video: the printed board held in front of one camera with a known lens.

What a person does before recording with a new phone (docs/recording.md): film the board from many angles,
near the image's corners too. Each frame is the board plane seen by the pinhole camera (a homography of its
print, which is exact for a plane), then warped by the lens (recording/lens.py Distorter), as `tia collect`
does for its renders; a little blur and sensor noise stand in for a real image's.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from tia_drake.recording.board import board_image
from tia_drake.recording.lens import Distorter, pinhole_pad
from tia_drake.scene_data import BOARD

TEXTURE_PX_PER_SQUARE = 120  # about the nearest view's: bilinear sampling of a much finer print aliases


def _board_pose(rng: np.random.Generator, K: np.ndarray, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """(R, t) of the board frame in the camera's: 0.55-1.1 m away, tilted up to 40 degrees, its centre anywhere
    in the image's middle 70 % (calibration needs the corners of the image covered)."""
    cols, rows = BOARD["squares"]
    centre_board = np.array([cols, rows, 0.0]) * BOARD["square"] / 2
    distance = rng.uniform(0.55, 1.1)
    u, v = rng.uniform(0.15, 0.85) * width, rng.uniform(0.15, 0.85) * height
    centre = distance * np.linalg.solve(K, [u, v, 1.0])
    tilt = np.radians(rng.uniform(-40, 40, 2))
    spin = np.radians(rng.uniform(-25, 25))
    R = cv2.Rodrigues(np.array([tilt[0], tilt[1], spin]))[0]
    return R, centre - R @ centre_board


def board_frames(K: np.ndarray, distortion, width: int, height: int, frames: int, seed: int) -> list[np.ndarray]:
    """`frames` RGB images [height, width, 3] of the board at seeded poses, through the lens (K, distortion)."""
    rng = np.random.default_rng([seed, 3141])
    K = np.asarray(K, float)
    pad = pinhole_pad(K, distortion, width, height)
    lens = Distorter(K, distortion, width, height, pad) if pad else None
    K_render = K.copy()
    K_render[:2, 2] += pad
    texture = cv2.copyMakeBorder(board_image(TEXTURE_PX_PER_SQUARE), *(TEXTURE_PX_PER_SQUARE // 2,) * 4,
                                 cv2.BORDER_CONSTANT, value=255)
    metres = BOARD["square"] / TEXTURE_PX_PER_SQUARE
    # texture pixel (centre at integers) -> board frame metres (OpenCV's board frame: x right, y down the print)
    S = np.array([[metres, 0, (0.5 - TEXTURE_PX_PER_SQUARE // 2) * metres],
                  [0, metres, (0.5 - TEXTURE_PX_PER_SQUARE // 2) * metres], [0, 0, 1]])
    out = []
    for _ in range(frames):
        R, t = _board_pose(rng, K, width, height)
        H = K_render @ np.column_stack([R[:, 0], R[:, 1], t]) @ S
        plain = cv2.warpPerspective(texture, H, (width + 2 * pad, height + 2 * pad), flags=cv2.INTER_LINEAR,
                                    borderValue=170)  # a grey wall behind the board
        image = plain if lens is None else lens(plain)
        image = cv2.GaussianBlur(image, (0, 0), 0.6)
        image = np.clip(image + rng.normal(0.0, 2.0, image.shape), 0, 255).astype(np.uint8)
        out.append(np.repeat(image[..., None], 3, axis=2))
    return out


def write_board_video(path: Path, K: np.ndarray, distortion, width: int, height: int, frames: int = 40,
                      seed: int = 0, fps: float = 30.0) -> None:
    """board_frames as an mp4 (mp4v) video."""
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (width, height))
    for image in board_frames(K, distortion, width, height, frames, seed):
        writer.write(image[..., ::-1])
    writer.release()
