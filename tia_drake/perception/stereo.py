"""Two-view reconstruction: 3-D points in the task frame from one frame pair and the two estimated
camera poses (each view's X_TaskCamera from the board; no extrinsics are given).

Behind `StereoBackend`: the default matches SIFT features between the views inside the region of
interest (masks), keeps the pairs that obey the epipolar geometry of the two estimated poses and
triangulates them (linear DLT, then the reprojection error per point). A learned backend
(MASt3R-style dense matching, for users with the weights) plugs in with the same call.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Protocol

import cv2
import numpy as np


@dataclass(frozen=True)
class StereoPoints:
    p_Task: np.ndarray  # [N, 3] points in the task frame
    uv: tuple[np.ndarray, np.ndarray]  # [N, 2] where each point is seen in view 0 and in view 1
    reprojection_px: np.ndarray  # [N] the larger of the two views' reprojection errors


def projection_matrix(K: np.ndarray, X_TaskCamera: np.ndarray) -> np.ndarray:
    """3x4 P mapping task-frame points to pixels: K [R_CameraTask | p_CameraTask]."""
    X_CameraTask = np.linalg.inv(X_TaskCamera)
    return K @ X_CameraTask[:3]


def fundamental_matrix(K0, X_TaskCamera0, K1, X_TaskCamera1) -> np.ndarray:
    """F with x1^T F x0 = 0 for pixels x0 in view 0 and x1 in view 1 of the same point."""
    X_C1C0 = np.linalg.inv(X_TaskCamera1) @ X_TaskCamera0
    R, t = X_C1C0[:3, :3], X_C1C0[:3, 3]
    tx = np.array([[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0]])
    return np.linalg.inv(K1).T @ tx @ R @ np.linalg.inv(K0)


def triangulate(P0: np.ndarray, P1: np.ndarray, uv0: np.ndarray, uv1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Task-frame points [N, 3] from pixel pairs, and each point's larger reprojection error (px)."""
    uv0, uv1 = np.asarray(uv0, float).reshape(-1, 2), np.asarray(uv1, float).reshape(-1, 2)
    h = cv2.triangulatePoints(P0, P1, uv0.T, uv1.T)
    p = (h[:3] / h[3]).T
    errors = []
    for P, uv in ((P0, uv0), (P1, uv1)):
        x = np.c_[p, np.ones(len(p))] @ P.T
        errors.append(np.linalg.norm(x[:, :2] / x[:, 2:3] - uv, axis=1))
    return p, np.maximum(*errors)


class StereoBackend(Protocol):
    def points(self, images: tuple[np.ndarray, np.ndarray], K: tuple[np.ndarray, np.ndarray],
               X_TaskCamera: tuple[np.ndarray, np.ndarray],
               masks: tuple[np.ndarray, np.ndarray] | None = None) -> StereoPoints:
        """3-D points of the scene (within `masks` where given) seen in both views."""


SIFT_MARGIN_PX = 32  # around a mask's box: the scale-space filters' reach at the scales that matter


@functools.cache
def _sift() -> cv2.SIFT:
    return cv2.SIFT_create(nfeatures=1500, contrastThreshold=0.02)


class FeatureStereo:
    """SIFT matches, filtered by the ratio test and the epipolar constraint, triangulated."""

    def __init__(self, ratio: float = 0.8, epipolar_px: float = 2.0, max_reprojection_px: float = 2.0):
        self.ratio, self.epipolar_px, self.max_reprojection_px = ratio, epipolar_px, max_reprojection_px

    def points(self, images, K, X_TaskCamera, masks=None) -> StereoPoints:
        found, corners = [], []
        for i, image in enumerate(images):
            grey = cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2GRAY)
            mask, corner = None, np.zeros(2)
            if masks is not None:  # only the masks' box (and a margin for the filters) is searched: 10-20x faster
                mask = cv2.dilate(masks[i].astype(np.uint8) * 255, np.ones((5, 5), np.uint8))
                ys, xs = np.nonzero(mask)
                if len(xs):
                    x0, y0 = max(xs.min() - SIFT_MARGIN_PX, 0), max(ys.min() - SIFT_MARGIN_PX, 0)
                    x1, y1 = xs.max() + SIFT_MARGIN_PX + 1, ys.max() + SIFT_MARGIN_PX + 1
                    grey, mask, corner = grey[y0:y1, x0:x1], mask[y0:y1, x0:x1], np.array([x0, y0], float)
            found.append(_sift().detectAndCompute(np.ascontiguousarray(grey), np.ascontiguousarray(mask)
                                                  if mask is not None else None))
            corners.append(corner)
        empty = StereoPoints(np.zeros((0, 3)), (np.zeros((0, 2)), np.zeros((0, 2))), np.zeros(0))
        (k0, d0), (k1, d1) = found
        if d0 is None or d1 is None or len(k0) < 2 or len(k1) < 2:
            return empty
        pairs = cv2.BFMatcher(cv2.NORM_L2).knnMatch(d0, d1, k=2)
        good = [m for m, n in (p for p in pairs if len(p) == 2) if m.distance < self.ratio * n.distance]
        if not good:
            return empty
        uv0 = np.array([k0[m.queryIdx].pt for m in good]) + corners[0]
        uv1 = np.array([k1[m.trainIdx].pt for m in good]) + corners[1]
        F = fundamental_matrix(K[0], X_TaskCamera[0], K[1], X_TaskCamera[1])
        line = np.c_[uv0, np.ones(len(uv0))] @ F.T  # epipolar lines in view 1
        distance = np.abs(np.sum(line * np.c_[uv1, np.ones(len(uv1))], axis=1)) / np.linalg.norm(line[:, :2], axis=1)
        keep = distance < self.epipolar_px
        P0, P1 = projection_matrix(K[0], X_TaskCamera[0]), projection_matrix(K[1], X_TaskCamera[1])
        p, error = triangulate(P0, P1, uv0[keep], uv1[keep])
        ok = error < self.max_reprojection_px
        return StereoPoints(p[ok], (uv0[keep][ok], uv1[keep][ok]), error[ok])
