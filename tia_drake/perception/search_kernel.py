"""The global search's first score of its candidate rotations (global_search.py) as one compiled kernel: each
candidate drawn in both views, moved once onto the evidence and scored by its silhouettes' IoU.

Beside kernels.py (the silhouette raster it draws with): numba kernels over plain arrays, cached and listed in
perception.KERNEL_FILES.
"""

from __future__ import annotations

import numba
import numpy as np

from tia_drake.perception.kernels import raster_box


@numba.njit(cache=True, nogil=True)
def _dlt(P: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """The task-frame point whose projections by P [2, 3, 4] are nearest uv [2, 2] (linear triangulation)."""
    A = np.empty((4, 4))
    for v in range(2):
        for j in range(4):
            A[2 * v, j] = uv[v, 0] * P[v, 2, j] - P[v, 0, j]
            A[2 * v + 1, j] = uv[v, 1] * P[v, 2, j] - P[v, 1, j]
    h = np.linalg.svd(A)[2][3]
    return h[:3] / h[3]


@numba.njit(cache=True, nogil=True)
def _times(M: np.ndarray, p: np.ndarray) -> np.ndarray:
    """M [3, 3] @ p [3], written out (numba's `@` calls BLAS, slow at this size)."""
    out = np.empty(3)
    for i in range(3):
        out[i] = M[i, 0] * p[0] + M[i, 1] * p[1] + M[i, 2] * p[2]
    return out


@numba.njit(cache=True, nogil=True)
def _times_transposed(M: np.ndarray, p: np.ndarray) -> np.ndarray:
    """M.T @ p for M [3, 3], p [3], written out."""
    out = np.empty(3)
    for i in range(3):
        out[i] = M[0, i] * p[0] + M[1, i] * p[1] + M[2, i] * p[2]
    return out


@numba.njit(cache=True, nogil=True)
def place_candidates(rotations: np.ndarray, centre: np.ndarray, centroid: np.ndarray, vertices: np.ndarray,
                     faces: np.ndarray, face_normals: np.ndarray, face_centres: np.ndarray, X_CameraTask: np.ndarray,
                     K_small: np.ndarray, P: np.ndarray, targets: np.ndarray, evidence: np.ndarray,
                     hidden: np.ndarray, scale: float, n: int, grow: float, place: bool = True):
    """The global search's first score of each rotation [N, 3, 3] (tool in task frame): the tool with its
    centroid at `centre` is moved once so that each view's visible silhouette centroid falls on `targets`
    [2, 2] (pixels of the `scale`d images evidence / hidden [2, h, w]), and scored by the mean two-view IoU
    of its silhouettes, so moved, with the evidence (hidden pixels left out). Returns (scores [N],
    translations [N, 3] of the moved poses). K_small: the scaled intrinsics; P [2, 3, 4]: full-size
    projection matrices. `place` False: scored where they are, with the centroid at `centre`.

    About 95 lines in one numba kernel: each candidate's rasterising, placing and scoring share the candidate's
    boxes and scratch masks, which helpers would have to allocate or pass per call in the hot loop."""
    count = rotations.shape[0]
    h, w = evidence.shape[1], evidence.shape[2]
    seen_evidence = np.zeros(2)
    for v in range(2):
        for i in range(h):
            for j in range(w):
                if evidence[v, i, j] and not hidden[v, i, j]:
                    seen_evidence[v] += 1
    scores = np.zeros(count)
    translations = np.empty((count, 3))
    for c in range(count):
        R = rotations[c]
        t = centre - _times(R, centroid)
        translations[c] = t
        boxes = []
        corrected = np.empty((2, 2))
        centre_px = np.empty((2, 2))
        empty = False
        for v in range(2):
            C = X_CameraTask[v]
            Rv, tv = C[:3, :3], C[:3, 3]
            # written out: a numba `@` per vertex was a BLAS call each, most of a candidate's cost
            Rc = np.empty((3, 3))
            for i in range(3):
                for j in range(3):
                    Rc[i, j] = Rv[i, 0] * R[0, j] + Rv[i, 1] * R[1, j] + Rv[i, 2] * R[2, j]
            tc = _times(Rv, t) + tv
            uv = np.empty((vertices.shape[0], 2))
            for k in range(vertices.shape[0]):
                p0, p1, p2 = vertices[k, 0], vertices[k, 1], vertices[k, 2]
                z = max(Rc[2, 0] * p0 + Rc[2, 1] * p1 + Rc[2, 2] * p2 + tc[2], 1e-6)
                uv[k, 0] = K_small[v, 0, 0] * (Rc[0, 0] * p0 + Rc[0, 1] * p1 + Rc[0, 2] * p2 + tc[0]) / z \
                    + K_small[v, 0, 2]
                uv[k, 1] = K_small[v, 1, 1] * (Rc[1, 0] * p0 + Rc[1, 1] * p1 + Rc[1, 2] * p2 + tc[1]) / z \
                    + K_small[v, 1, 2]
            eye = _times_transposed(R, -_times_transposed(Rv, tv) - t)  # the camera, tool frame
            front = np.empty(faces.shape[0], np.bool_)
            for f in range(faces.shape[0]):
                front[f] = (face_normals[f, 0] * (eye[0] - face_centres[f, 0]) + face_normals[f, 1]
                            * (eye[1] - face_centres[f, 1]) + face_normals[f, 2] * (eye[2] - face_centres[f, 2])) > 0
            x0 = max(int(np.floor(uv[:, 0].min())) - 1, 0)
            y0 = max(int(np.floor(uv[:, 1].min())) - 1, 0)
            x1 = min(int(np.ceil(uv[:, 0].max())) + 2, w)
            y1 = min(int(np.ceil(uv[:, 1].max())) + 2, h)
            if x1 <= x0 or y1 <= y0:
                box = np.zeros((1, 1), np.uint8)
                x0, y0 = 0, 0
            else:
                box = raster_box(uv, faces, front, x0, y0, x1 - x0, y1 - y0, n, grow)
            boxes.append((box, x0, y0))
            m00, m10, m01 = 0.0, 0.0, 0.0
            for i in range(box.shape[0]):
                for j in range(box.shape[1]):
                    if box[i, j] and not hidden[v, y0 + i, x0 + j]:
                        m00 += 1.0
                        m10 += x0 + j
                        m01 += y0 + i
            q = _times(Rv, centre) + tv
            centre_px[v, 0] = K_small[v, 0, 0] * q[0] / q[2] + K_small[v, 0, 2]
            centre_px[v, 1] = K_small[v, 1, 1] * q[1] / q[2] + K_small[v, 1, 2]
            if m00 == 0.0:
                empty = True
            else:
                corrected[v, 0] = (centre_px[v, 0] + targets[v, 0] - m10 / m00) / scale
                corrected[v, 1] = (centre_px[v, 1] + targets[v, 1] - m01 / m00) / scale
        shifts = np.zeros((2, 2), np.int64)
        if place and not empty:
            p = _dlt(P, corrected)
            translations[c] = p - _times(R, centroid)
            for v in range(2):
                q = _times(X_CameraTask[v, :3, :3], p) + X_CameraTask[v, :3, 3]
                shifts[v, 0] = int(np.round(K_small[v, 0, 0] * q[0] / q[2] + K_small[v, 0, 2] - centre_px[v, 0]))
                shifts[v, 1] = int(np.round(K_small[v, 1, 1] * q[1] / q[2] + K_small[v, 1, 2] - centre_px[v, 1]))
        total = 0.0
        for v in range(2):
            box, x0, y0 = boxes[v]
            inter, extra = 0.0, 0.0
            for i in range(box.shape[0]):
                for j in range(box.shape[1]):
                    if not box[i, j]:
                        continue
                    y, x = y0 + i + shifts[v, 1], x0 + j + shifts[v, 0]
                    if y < 0 or y >= h or x < 0 or x >= w or hidden[v, y, x]:
                        continue
                    if evidence[v, y, x]:
                        inter += 1.0
                    else:
                        extra += 1.0
            union = seen_evidence[v] + extra
            total += inter / union if union > 0 else 0.0
        scores[c] = total / 2.0
    return scores, translations
