"""A real camera's lens: OpenCV's distortion models, undistorting a recording, and distorting a pinhole render.

A camera is (K, distortion coefficients) in OpenCV's convention: 4, 5, 8, 12 or 14 coefficients (k1 k2 p1 p2
[k3 [k4 k5 k6 [s1 s2 s3 s4 [tx ty]]]]). Perception works on pinhole images: `Undistorter` maps a recording's
frames to the pinhole camera with the same K. The simulator goes the other way (`Distorter`): it renders a
pinhole image wide enough to cover the lens's view (`pinhole_pad`) and warps it to what the lens shows.
"""

from __future__ import annotations

import functools

import cv2
import numpy as np

from tia_drake.errors import TiaError

COEFFICIENTS = (4, 5, 8, 12, 14)  # the lengths OpenCV's distortion models take
MODELS = {"none": 0, "standard": 5, "rational": 8}  # `tia calibrate --model`: how many coefficients it fits


class LensError(TiaError, ValueError):
    """A distortion model OpenCV does not know, or coefficients that are not numbers."""


def check_distortion(coefficients, where: str) -> np.ndarray:
    """The coefficients as a float array, or a LensError naming `where` (all zero: no distortion)."""
    try:
        d = np.asarray(coefficients, float).ravel()
    except (TypeError, ValueError):
        raise LensError(f"{where}: distortion {coefficients!r} is not a list of numbers") from None
    if len(d) not in COEFFICIENTS:
        raise LensError(f"{where}: {len(d)} distortion coefficients is not a model OpenCV knows; expected "
                        f"{', '.join(map(str, COEFFICIENTS))} (k1 k2 p1 p2 [k3 [k4 k5 k6 [s1..s4 [tx ty]]]])")
    if not np.isfinite(d).all():
        raise LensError(f"{where}: distortion {d.tolist()} is not finite")
    return d


def distorted(distortion) -> bool:
    return distortion is not None and bool(np.any(np.asarray(distortion, float) != 0.0))


def _pixel_grid(width: int, height: int) -> np.ndarray:
    u, v = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    return np.stack([u.ravel(), v.ravel()], axis=1)


def _undistorted_normalised(points: np.ndarray, K: np.ndarray, distortion: np.ndarray) -> np.ndarray:
    """[N, 2] pinhole (normalised) coordinates of distorted pixels `points` [N, 2] (OpenCV's iterative inverse,
    run to convergence: its default 5 iterations leave tenths of a pixel at a wide lens's corners)."""
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-10)
    if hasattr(cv2, "undistortPointsIter"):  # OpenCV 4; 5 took its criteria into undistortPoints
        return cv2.undistortPointsIter(points.reshape(-1, 1, 2), K, distortion, None, None, criteria).reshape(-1, 2)
    found = cv2.undistortPoints(points.reshape(-1, 1, 2), K, distortion, R=None, P=None, criteria=criteria)
    return found.reshape(-1, 2)


def pinhole_pad(K: np.ndarray, distortion, width: int, height: int) -> int:
    """Pixels to add on every side of a pinhole render with K so that it covers every pixel the lens shows."""
    if not distorted(distortion):
        return 0
    edge = np.concatenate([np.stack([np.arange(width), np.zeros(width)], 1),
                           np.stack([np.arange(width), np.full(width, height - 1)], 1),
                           np.stack([np.zeros(height), np.arange(height)], 1),
                           np.stack([np.full(height, width - 1), np.arange(height)], 1)]).astype(np.float64)
    xy = _undistorted_normalised(edge, K, np.asarray(distortion, float))
    uv = xy * [K[0, 0], K[1, 1]] + [K[0, 2], K[1, 2]]
    beyond = max(-uv[:, 0].min(), -uv[:, 1].min(), uv[:, 0].max() - (width - 1), uv[:, 1].max() - (height - 1), 0.0)
    return int(np.ceil(beyond)) + 2  # bilinear reads one pixel further


class Distorter:
    """Warps a pinhole render (K moved by `pad` pixels, `pad` wider on every side) to the lens's image."""

    def __init__(self, K: np.ndarray, distortion, width: int, height: int, pad: int):
        xy = _undistorted_normalised(_pixel_grid(width, height), np.asarray(K, float), np.asarray(distortion, float))
        self.map_x = (xy[:, 0] * K[0, 0] + K[0, 2] + pad).reshape(height, width).astype(np.float32)
        self.map_y = (xy[:, 1] * K[1, 1] + K[1, 2] + pad).reshape(height, width).astype(np.float32)

    def __call__(self, image: np.ndarray, labels: bool = False) -> np.ndarray:
        """The lens's view of `image` (bilinear; nearest for label or mask images)."""
        interpolation = cv2.INTER_NEAREST if labels else cv2.INTER_LINEAR
        return cv2.remap(np.ascontiguousarray(image), self.map_x, self.map_y, interpolation,
                         borderMode=cv2.BORDER_REPLICATE)


@functools.lru_cache(maxsize=8)
def _undistort_maps(K: tuple, distortion: tuple, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    return cv2.initUndistortRectifyMap(np.array(K).reshape(3, 3), np.array(distortion), None,
                                       np.array(K).reshape(3, 3), (width, height), cv2.CV_32FC1)


def undistort(image: np.ndarray, K: np.ndarray, distortion, labels: bool = False) -> np.ndarray:
    """`image` as the pinhole camera with the same K sees it (pixels the lens does not see: black)."""
    height, width = image.shape[:2]
    map_x, map_y = _undistort_maps(tuple(np.asarray(K, float).ravel()), tuple(np.asarray(distortion, float).ravel()),
                                   width, height)
    return cv2.remap(np.ascontiguousarray(image), map_x, map_y, cv2.INTER_NEAREST if labels else cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_CONSTANT)
