"""Compiled inner loops of the tool tracker: the silhouette raster and the contour fit's normal equations.

Each is a numba kernel over plain arrays, so the tracker's Python code stays the readable description of
the method and these do the per-pixel and per-point arithmetic (docs/decisions.md has their timings).
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def raster_box(uv: np.ndarray, faces: np.ndarray, front: np.ndarray, x0: int, y0: int, width: int, height: int,
               n: int, grow: float = 0.0) -> np.ndarray:
    """uint8 [height, width]: 1 where at least half of the pixel (x0 + j, y0 + i) is covered by the front
    triangles `faces[front]` of the projected vertices `uv` [N, 2] (pixel centres at integers), counted on
    an n x n grid of sample points per pixel (a sample is covered when it lies inside or on a triangle;
    `grow`: when it lies within that many sample spacings of one, in x or y)."""
    fine = np.zeros((height * n, width * n), np.uint8)
    fh, fw = height * n, width * n
    for f in range(faces.shape[0]):
        if not front[f]:
            continue
        # fine sample (i, j) sits at coarse (x0 - 0.5 + (j + 0.5) / n, y0 - 0.5 + (i + 0.5) / n)
        ax = (uv[faces[f, 0], 0] - x0 + 0.5) * n - 0.5
        ay = (uv[faces[f, 0], 1] - y0 + 0.5) * n - 0.5
        bx = (uv[faces[f, 1], 0] - x0 + 0.5) * n - 0.5
        by = (uv[faces[f, 1], 1] - y0 + 0.5) * n - 0.5
        cx = (uv[faces[f, 2], 0] - x0 + 0.5) * n - 0.5
        cy = (uv[faces[f, 2], 1] - y0 + 0.5) * n - 0.5
        area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
        if area == 0.0:
            continue
        sign = 1.0 if area > 0 else -1.0
        lo_x = max(int(np.ceil(min(ax, bx, cx) - grow)), 0)
        hi_x = min(int(np.floor(max(ax, bx, cx) + grow)), fw - 1)
        lo_y = max(int(np.ceil(min(ay, by, cy) - grow)), 0)
        hi_y = min(int(np.floor(max(ay, by, cy) + grow)), fh - 1)
        for y in range(lo_y, hi_y + 1):  # per row, the span where all three edge functions are >= 0
            left, right = float(lo_x), float(hi_x)
            for (px, py, qx, qy) in ((ax, ay, bx, by), (bx, by, cx, cy), (cx, cy, ax, ay)):
                # sign * ((qx - px) (y - py) - (qy - py) (x - px)) = slope x + offset
                slope = -sign * (qy - py)
                offset = sign * ((qx - px) * (y - py) + (qy - py) * px) + grow * (abs(qx - px) + abs(qy - py))
                if slope > 0.0:
                    left = max(left, -offset / slope)
                elif slope < 0.0:
                    right = min(right, -offset / slope)
                elif offset < 0.0:
                    right = left - 1.0
            for x in range(int(np.ceil(left)), int(np.floor(right)) + 1):
                fine[y, x] = 1
    out = np.zeros((height, width), np.uint8)
    need = n * n
    for i in range(height):
        for j in range(width):
            count = 0
            for a in range(n):
                for b in range(n):
                    count += fine[i * n + a, j * n + b]
            if 2 * count >= need:  # cv2.INTER_AREA of 0/255 then >= 128, as the label images are thresholded
                out[i, j] = 1
    return out


@numba.njit(cache=True, nogil=True)
def normal_equations(points: np.ndarray, targets: np.ndarray, normals: np.ndarray, view: np.ndarray,
                     X: np.ndarray, X_CameraTask: np.ndarray, K: np.ndarray, centre: np.ndarray, scale_px: float,
                     slide: float):
    """(H [6, 6], g [6], across [n]) of one soft-L1 weighted Gauss-Newton step for the pose update
    [rotation vector about the task-frame point `centre`, translation] (task frame). Pair k pairs the
    tool-frame point `points[k]` with the outline pixel `targets[k]` of view `view[k]` (its out-of-mask
    normal `normals[k]`): its residual is the pixel offset across the outline and `slide` times the offset
    along it. X_CameraTask [V, 4, 4] and K [V, 3, 3] per view."""
    H = np.zeros((6, 6))
    g = np.zeros(6)
    across_all = np.empty(points.shape[0])
    row = np.empty(6)
    a = np.empty(3)
    for k in range(points.shape[0]):
        v = view[k]
        p = np.empty(3)
        for i in range(3):
            p[i] = X[i, 0] * points[k, 0] + X[i, 1] * points[k, 1] + X[i, 2] * points[k, 2] + X[i, 3]
        C = X_CameraTask[v]
        x = C[0, 0] * p[0] + C[0, 1] * p[1] + C[0, 2] * p[2] + C[0, 3]
        y = C[1, 0] * p[0] + C[1, 1] * p[1] + C[1, 2] * p[2] + C[1, 3]
        z = max(C[2, 0] * p[0] + C[2, 1] * p[1] + C[2, 2] * p[2] + C[2, 3], 1e-6)
        fx, fy = K[v, 0, 0], K[v, 1, 1]
        du_ = fx * x / z + K[v, 0, 2] - targets[k, 0]
        dv_ = fy * y / z + K[v, 1, 2] - targets[k, 1]
        nx, ny = normals[k, 0], normals[k, 1]
        across = nx * du_ + ny * dv_
        along = slide * (nx * dv_ - ny * du_)
        across_all[k] = across
        w = 1.0 / np.sqrt(1.0 + (across * across + along * along) / (scale_px * scale_px))
        d0, d1, d2 = p[0] - centre[0], p[1] - centre[1], p[2] - centre[2]
        for part in range(2 if slide != 0.0 else 1):
            for i in range(3):  # d pixel / d p_Task along the normal (part 0) or the outline (part 1)
                du = fx / z * C[0, i] - fx * x / (z * z) * C[2, i]
                dv = fy / z * C[1, i] - fy * y / (z * z) * C[2, i]
                a[i] = nx * du + ny * dv if part == 0 else slide * (nx * dv - ny * du)
            r = across if part == 0 else along
            row[0], row[1], row[2] = d1 * a[2] - d2 * a[1], d2 * a[0] - d0 * a[2], d0 * a[1] - d1 * a[0]
            row[3], row[4], row[5] = a[0], a[1], a[2]
            for i in range(6):
                g[i] += w * row[i] * r
                for j in range(6):
                    H[i, j] += w * row[i] * row[j]
    return H, g, across_all
