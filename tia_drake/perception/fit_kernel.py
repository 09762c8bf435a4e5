"""The contour fit's whole loop as one compiled kernel: pairing, Gauss-Newton steps and the settle test.

contour_fit.fit_contours prepares the outlines and the views and reads the result; `icp` here runs every
round of the two-sided contour ICP that it describes, so no Python runs between a round's kernels.
"""

from __future__ import annotations

import numba
import numpy as np

from tia_drake.perception.kernels import nearest_within, normal_equations, visible_contour

MIN_REACH_PX = 3.0


@numba.njit(cache=True, nogil=True)
def rotation(r: np.ndarray) -> np.ndarray:
    """The rotation matrix of rotation vector r (Rodrigues)."""
    angle = np.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
    if angle < 1e-12:
        return np.eye(3)
    k = r / angle
    cross = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(angle) * cross + (1.0 - np.cos(angle)) * (cross @ cross)


@numba.njit(cache=True, nogil=True)
def rotation_vector(R: np.ndarray) -> np.ndarray:
    """The rotation vector (angle at most pi) of rotation matrix R, through its unit quaternion."""
    trace = R[0, 0] + R[1, 1] + R[2, 2]
    q = np.empty(4)  # x, y, z, w
    if trace > max(R[0, 0], R[1, 1], R[2, 2]):
        q[3] = 0.5 * np.sqrt(1.0 + trace)
        q[0], q[1], q[2] = (R[2, 1] - R[1, 2]) / (4 * q[3]), (R[0, 2] - R[2, 0]) / (4 * q[3]), \
            (R[1, 0] - R[0, 1]) / (4 * q[3])
    else:
        i = 0 if R[0, 0] >= R[1, 1] and R[0, 0] >= R[2, 2] else (1 if R[1, 1] >= R[2, 2] else 2)
        j, k = (i + 1) % 3, (i + 2) % 3
        q[i] = 0.5 * np.sqrt(max(1.0 + R[i, i] - R[j, j] - R[k, k], 0.0))
        q[j] = (R[j, i] + R[i, j]) / (4 * q[i])
        q[k] = (R[k, i] + R[i, k]) / (4 * q[i])
        q[3] = (R[k, j] - R[j, k]) / (4 * q[i])
    if q[3] < 0:
        q = -q
    s = np.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2])
    if s < 1e-15:
        return 2.0 * q[:3]  # a turn this small: 2 sin(a/2) = a
    return 2.0 * np.arctan2(s, q[3]) * q[:3] / s


@numba.njit(cache=True, nogil=True)
def _moved(X: np.ndarray, p: np.ndarray) -> np.ndarray:
    """X [4, 4] applied to the point p [3]."""
    out = np.empty(3)
    for i in range(3):
        out[i] = X[i, 0] * p[0] + X[i, 1] * p[1] + X[i, 2] * p[2] + X[i, 3]
    return out


@numba.njit(cache=True, nogil=True)
def _apply(delta: np.ndarray, X: np.ndarray, centre_T: np.ndarray) -> np.ndarray:
    """X moved by a rotation vector delta[:3] about the tool point `centre_T` and a translation delta[3:]."""
    R = rotation(delta[:3])
    c = _moved(X, centre_T)
    out = X.copy()
    for i in range(3):
        for j in range(3):
            out[i, j] = R[i, 0] * X[0, j] + R[i, 1] * X[1, j] + R[i, 2] * X[2, j]
        out[i, 3] = (R[i, 0] * (X[0, 3] - c[0]) + R[i, 1] * (X[1, 3] - c[1]) + R[i, 2] * (X[2, 3] - c[2])
                     + c[i] + delta[3 + i])
    return out


@numba.njit(cache=True, nogil=True)
def _offset(X: np.ndarray, X0: np.ndarray, centre_T: np.ndarray) -> np.ndarray:
    """[rotation vector, shift of the tool point `centre_T`] (task frame) that takes X0 to X."""
    out = np.empty(6)
    out[:3] = rotation_vector(np.ascontiguousarray(X[:3, :3]) @ np.ascontiguousarray(X0[:3, :3].T))
    out[3:] = _moved(X, centre_T) - _moved(X0, centre_T)
    return out


@numba.njit(cache=True, nogil=True, inline="always")
def _pair(view, points, targets, directions, n, v, P, i, line, across, j) -> None:
    """Row n of a round's pairs: contour point P[i] of view v with outline pixel line[j] and its normal across[j],
    element by element (row slices made about half of a round's cost)."""
    view[n] = v
    points[n, 0], points[n, 1], points[n, 2] = P[i, 0], P[i, 1], P[i, 2]
    targets[n, 0], targets[n, 1] = line[j, 0], line[j, 1]
    directions[n, 0], directions[n, 1] = across[j, 0], across[j, 1]


@numba.njit(cache=True, nogil=True)
def _round_pairs(X, vertices, faces, edges, edge_faces, face_normals, face_centres, X_CameraTask, K, occluders,
                 outline, normals, starts, reach, spacing, grow, grip, grip_weight, nearest, stride, rims):
    """One round's pairs at pose X: per view, projected contour points with their nearest outline pixel and
    outline pixels with their nearest contour point, both within `reach`, and the grip pulled to the hand
    (contour_fit.fit_contours); every `stride`-th outline pixel only. `rims`, the drawn silhouettes' outlines
    kept from round to round (rims_for; kernels.visible_contour). Returns (view [n], model points [n, 3],
    targets [n, 2], normals [n, 2], contour points within reach, contour points seen)."""
    rim, drawn_at, boxes, stale_px = rims
    V = X_CameraTask.shape[0]
    found_P, found_uv = [], []
    size = 0
    for v in range(V):
        X_CameraTool = np.ascontiguousarray(X_CameraTask[v]) @ X
        P, uv = visible_contour(vertices, faces, edges, edge_faces, face_normals, face_centres, X_CameraTool,
                                np.ascontiguousarray(K[v]), occluders[v], spacing, grow, rim[v], drawn_at[v],
                                boxes[v], stale_px)
        found_P.append(P)
        found_uv.append(uv)
        if starts[v + 1] > starts[v]:
            size += P.shape[0] + (starts[v + 1] - starts[v] + stride - 1) // stride + grip_weight
    view = np.empty(size, np.int64)
    points = np.empty((size, 3))
    targets = np.empty((size, 2))
    directions = np.empty((size, 2))
    n, matched, total = 0, 0, 0
    for v in range(V):
        a, b = starts[v], starts[v + 1]
        if b == a:
            continue
        P, uv = found_P[v], found_uv[v]
        line = np.ascontiguousarray(outline[a:b:stride])
        across = np.ascontiguousarray(normals[a:b:stride])
        total += P.shape[0]
        k, _ = nearest_within(uv, line, reach)
        for i in range(P.shape[0]):
            if k[i] >= 0:
                _pair(view, points, targets, directions, n, v, P, i, line, across, k[i])
                n += 1
                matched += 1
        k2, _ = nearest_within(line, uv, reach)  # the other side: every outline pixel pulls its nearest point
        for i in range(line.shape[0]):
            if k2[i] >= 0:
                _pair(view, points, targets, directions, n, v, P, k2[i], line, across, i)
                n += 1
        if grip_weight > 0 and nearest[v, 0, 0, 0] >= 0:  # the grip, where it projects outside the hand
            q = _moved(X_CameraTask[v], _moved(X, grip))
            z = max(q[2], 1e-6)
            u, w_ = K[v, 0, 0] * q[0] / z + K[v, 0, 2], K[v, 1, 1] * q[1] / z + K[v, 1, 2]
            h, w = nearest.shape[1], nearest.shape[2]
            if 0 <= u < w and 0 <= w_ < h:
                tx, ty = float(nearest[v, int(w_), int(u), 0]), float(nearest[v, int(w_), int(u), 1])
                dx, dy = u - tx, w_ - ty
                d = np.sqrt(dx * dx + dy * dy)
                if d > 2.0:
                    for _ in range(grip_weight):
                        view[n] = v
                        points[n, 0], points[n, 1], points[n, 2] = grip[0], grip[1], grip[2]
                        targets[n, 0], targets[n, 1] = tx, ty
                        directions[n, 0], directions[n, 1] = dx / d, dy / d
                        n += 1
    return view[:n], points[:n], targets[:n], directions[:n], matched, total


@numba.njit(cache=True, nogil=True)
def rims_for(views: int, height: int, width: int, vertices: int, stale_px: float):
    """A fit's outlines of the drawn silhouettes, per view, as _round_pairs keeps them: (rim [V, H, W] bool,
    vertex pixels when drawn [V, N, 2] (inf: not yet), boxes drawn [V, 4], stale_px)."""
    return (np.zeros((views, height, width), np.bool_), np.full((views, vertices, 2), np.inf),
            np.zeros((views, 4), np.int64), stale_px)


@numba.njit(cache=True, nogil=True)
def icp(X_start, X_anchor, weights, vertices, faces, edges, edge_faces, face_normals, face_centres, centroid,
        X_CameraTask, K, occluders, outline, normals, starts, grip, grip_weight, nearest,
        iterations, reach_px, scale_px, spacing, grow, refine, settle_rad, settle_m, coarse_rad, coarse_m,
        coarse_stride, steps, rim_stale_px):
    """The fitted pose from X_start, as contour_fit.fit_contours describes. Outline pixels [M, 2] and
    their normals of view v are rows starts[v]:starts[v + 1]; `weights` [6] the pull to X_anchor (all 0:
    none); grip_weight 0: no grip; `nearest` [V, H, W, 2] each pixel's nearest occluder pixel (-1: no map).
    `coarse_stride`: the point-to-point rounds pair every such outline pixel and contour points that much
    further apart; `steps` Gauss-Newton steps per pairing; `rim_stale_px`, how far the silhouette's vertices may
    move before its outline is drawn again. Returns (X, rms of the last inlier offsets in pixels,
    inlier fraction)."""
    X = X_start.copy()
    rims = rims_for(X_CameraTask.shape[0], occluders.shape[1], occluders.shape[2], vertices.shape[0], rim_stale_px)
    pulled = weights.sum() > 0
    rms, inliers = np.nan, 0.0
    # first each pair's whole offset counts (point to point: a wide basin), with a shrinking reach, until the
    # pose settles; then, up to `refine` more times, only the offset across the outline (point to line)
    slide, it, refining = 1.0, 0, 0
    while True:
        reach = max(reach_px * (0.7 ** it), MIN_REACH_PX) if slide else MIN_REACH_PX
        stride = coarse_stride if slide != 0.0 else 1
        view, points, targets, directions, matched, total = _round_pairs(
            X, vertices, faces, edges, edge_faces, face_normals, face_centres, X_CameraTask, K, occluders, outline,
            normals, starts, reach, spacing * stride, grow, grip, grip_weight, nearest, stride, rims)
        inliers = matched / max(total, 1)
        if view.shape[0] < 12:
            break
        step = np.zeros(6)
        residuals = np.zeros(0)
        for _ in range(steps):  # Gauss-Newton steps with these pairs
            H, g, residuals = normal_equations(points, targets, directions, view, X, X_CameraTask, K,
                                               _moved(X, centroid), scale_px, slide)
            # the pull back to the start acts in the point-to-line steps only, once the fit is in its basin
            if pulled and slide == 0.0:
                offset = _offset(X, X_anchor, centroid)
                for i in range(6):
                    H[i, i] += weights[i]
                    g[i] += weights[i] * offset[i]
            delta = -np.linalg.solve(H + 1e-9 * np.trace(H) * np.eye(6), g)
            X = _apply(delta, X, centroid)
            step += np.abs(delta)
        good = np.abs(residuals) < 3 * scale_px
        rms = np.sqrt(np.mean(residuals[good] ** 2)) if good.any() else np.nan
        turned, moved = np.sqrt((step[:3] ** 2).sum()), np.sqrt((step[3:] ** 2).sum())
        settled = turned < settle_rad and moved < settle_m
        near = reach <= MIN_REACH_PX and turned < coarse_rad and moved < coarse_m
        it += 1
        if slide == 0.0:
            refining += 1
        if slide != 0.0 and (settled or near or it >= iterations):
            slide = 0.0
        elif slide == 0.0 and (settled or refining >= refine):
            break
    return X, rms, inliers
