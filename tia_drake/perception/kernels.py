"""Compiled inner loops of the tool tracker: the silhouette raster and the contour fit's normal equations.

Each is a numba kernel over plain arrays, so the tracker's Python code stays the readable description of
the method and these do the per-pixel and per-point arithmetic (docs/decisions.md has their timings). The loops
over whole images (medians, channel differences, colour lookups) are in image_kernels.py, the global search's
candidate scores in search_kernel.py.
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
    cs = np.empty(3)
    ds = np.empty(3)
    kinds = np.empty(3, np.int64)
    for f in range(faces.shape[0]):
        if not front[f]:
            continue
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
        if lo_x > hi_x or lo_y > hi_y:
            continue
        # each edge function is slope x + A y + B, so its bound on x is affine in y: worked out once per face, not
        # per row (x >= c y + d where kind is 1, x <= c y + d where -1; kind 0, along x: no row where A y + B < 0)
        e = 0
        for (px, py, qx, qy) in ((ax, ay, bx, by), (bx, by, cx, cy), (cx, cy, ax, ay)):
            slope = -sign * (qy - py)
            A = sign * (qx - px)
            B = sign * (-(qx - px) * py + (qy - py) * px) + grow * (abs(qx - px) + abs(qy - py))
            if slope > 0.0:
                kinds[e] = 1
                cs[e], ds[e] = -A / slope, -B / slope
            elif slope < 0.0:
                kinds[e] = -1
                cs[e], ds[e] = -A / slope, -B / slope
            else:
                kinds[e] = 0
                cs[e], ds[e] = A, B
            e += 1
        for y in range(lo_y, hi_y + 1):
            left, right = float(lo_x), float(hi_x)
            for k in range(3):
                b = cs[k] * y + ds[k]
                if kinds[k] == 1:
                    left = max(left, b)
                elif kinds[k] == -1:
                    right = min(right, b)
                elif b < 0.0:
                    right = left - 1.0
            first, last = int(np.ceil(left)), int(np.floor(right))
            if last >= first:  # a slice, not a loop of byte stores: 1.5x the whole raster
                fine[y, first:last + 1] = 1
    if n == 1:
        return fine
    out = np.zeros((height, width), np.uint8)
    need = n * n
    if n == 4:  # a pixel's four samples of a row are one 32-bit word: rows added word-wise, then the bytes summed
        words = fine.reshape(-1).view(np.uint32).reshape(fh, width)
        for i in range(height):
            for j in range(width):
                s = np.uint64(words[4 * i, j]) + words[4 * i + 1, j] + words[4 * i + 2, j] + words[4 * i + 3, j]
                if 2 * (((s * np.uint64(0x01010101)) >> np.uint64(24)) & np.uint64(0xFF)) >= need:
                    out[i, j] = 1
        return out
    if n == 2:
        halves = fine.reshape(-1).view(np.uint16).reshape(fh, width)
        for i in range(height):
            for j in range(width):
                s = np.uint64(halves[2 * i, j]) + halves[2 * i + 1, j]
                if 2 * ((s & np.uint64(0xFF)) + (s >> np.uint64(8))) >= need:
                    out[i, j] = 1
        return out
    for i in range(height):
        for j in range(width):
            count = 0
            for a in range(n):
                for b in range(n):
                    count += fine[i * n + a, j * n + b]
            if 2 * count >= need:  # cv2.INTER_AREA of 0/255 then >= 128, as the label images are thresholded
                out[i, j] = 1
    return out


# reassociation lets LLVM vectorise the sums over pairs (1.5-1.9x on the normal equations); no nan or inf
# assumptions, so a degenerate pair still gives what it gave
SUMS_FASTMATH = {"reassoc", "contract", "nsz", "arcp"}


@numba.njit(cache=True, nogil=True, fastmath=SUMS_FASTMATH)
def normal_equations(points: np.ndarray, targets: np.ndarray, normals: np.ndarray, view: np.ndarray,
                     X: np.ndarray, X_CameraTask: np.ndarray, K: np.ndarray, centre: np.ndarray, scale_px: float,
                     slide: float):
    """(H [6, 6], g [6], across [n]) of one soft-L1 weighted Gauss-Newton step for the pose update
    [rotation vector about the task-frame point `centre`, translation] (task frame). Pair k pairs the
    tool-frame point `points[k]` with the outline pixel `targets[k]` of view `view[k]` (its out-of-mask
    normal `normals[k]`): its residual is the pixel offset across the outline and `slide` times the offset
    along it. X_CameraTask [V, 4, 4] and K [V, 3, 3] per view; the pairs of a view come in one run. Each
    residual's Jacobian row goes into a column of J first and the sums are taken over those (_weighted_sums)."""
    n = points.shape[0]
    parts = 2 if slide != 0.0 else 1
    J = np.empty((6, n * parts))  # a residual a column: the sums then run along contiguous rows
    residual = np.empty(n * parts)
    weight = np.empty(n * parts)
    across_all = np.empty(n)
    inverse_scale2 = 1.0 / (scale_px * scale_px)
    first, m = 0, 0
    while first < n:  # a view's run of pairs, with its camera's numbers held outside the loop over them
        v = view[first]
        last = first
        while last < n and view[last] == v:
            last += 1
        X_CameraTool = np.ascontiguousarray(X_CameraTask[v]) @ X
        C = X_CameraTask[v]
        fx, fy, cx, cy = K[v, 0, 0], K[v, 1, 1], K[v, 0, 2], K[v, 1, 2]
        for k in range(first, last):
            p0, p1, p2 = points[k, 0], points[k, 1], points[k, 2]
            x = X_CameraTool[0, 0] * p0 + X_CameraTool[0, 1] * p1 + X_CameraTool[0, 2] * p2 + X_CameraTool[0, 3]
            y = X_CameraTool[1, 0] * p0 + X_CameraTool[1, 1] * p1 + X_CameraTool[1, 2] * p2 + X_CameraTool[1, 3]
            z = max(X_CameraTool[2, 0] * p0 + X_CameraTool[2, 1] * p1 + X_CameraTool[2, 2] * p2
                    + X_CameraTool[2, 3], 1e-6)
            u, w_ = x / z, y / z  # the normalised image point
            du_ = fx * u + cx - targets[k, 0]
            dv_ = fy * w_ + cy - targets[k, 1]
            nx, ny = normals[k, 0], normals[k, 1]
            across = nx * du_ + ny * dv_
            along = slide * (nx * dv_ - ny * du_)
            across_all[k] = across
            w = 1.0 / np.sqrt(1.0 + (across * across + along * along) * inverse_scale2)
            # the point's offset from `centre` in the task frame, for the rotation's columns
            d0 = X[0, 0] * p0 + X[0, 1] * p1 + X[0, 2] * p2 + X[0, 3] - centre[0]
            d1 = X[1, 0] * p0 + X[1, 1] * p1 + X[1, 2] * p2 + X[1, 3] - centre[1]
            d2 = X[2, 0] * p0 + X[2, 1] * p1 + X[2, 2] * p2 + X[2, 3] - centre[2]
            # d pixel / d p_Task: [fx / z, 0, -fx x / z^2] and [0, fy / z, -fy y / z^2], rotated to the task frame
            fz, gz = fx / z, fy / z
            du0, du1, du2 = fz * (C[0, 0] - u * C[2, 0]), fz * (C[0, 1] - u * C[2, 1]), fz * (C[0, 2] - u * C[2, 2])
            dv0, dv1, dv2 = gz * (C[1, 0] - w_ * C[2, 0]), gz * (C[1, 1] - w_ * C[2, 1]), gz * (C[1, 2] - w_ * C[2, 2])
            # the offset across the outline, then (point to point) along it
            _row(J, m, d0, d1, d2, nx * du0 + ny * dv0, nx * du1 + ny * dv1, nx * du2 + ny * dv2)
            residual[m], weight[m] = across, w
            m += 1
            if parts == 2:
                _row(J, m, d0, d1, d2, slide * (nx * dv0 - ny * du0), slide * (nx * dv1 - ny * du1),
                     slide * (nx * dv2 - ny * du2))
                residual[m], weight[m] = along, w
                m += 1
        first = last
    H, g = _weighted_sums(J, residual, weight)
    return H, g, across_all


@numba.njit(cache=True, nogil=True, inline="always")
def _row(J: np.ndarray, m: int, d0: float, d1: float, d2: float, a0: float, a1: float, a2: float) -> None:
    """Column m of J: a residual's derivative by the rotation about the centre (the offset d crossed with its
    derivative by a point's move, a) and by the translation (a)."""
    J[0, m], J[1, m], J[2, m] = d1 * a2 - d2 * a1, d2 * a0 - d0 * a2, d0 * a1 - d1 * a0
    J[3, m], J[4, m], J[5, m] = a0, a1, a2


@numba.njit(cache=True, nogil=True, fastmath=SUMS_FASTMATH)
def _weighted_sums(J: np.ndarray, residual: np.ndarray, weight: np.ndarray):
    """(H = J W J^T [6, 6], g = J W r [6]) for J [6, m], W = diag(weight)."""
    H = np.zeros((6, 6))
    g = np.zeros(6)
    for i in range(6):
        gi = 0.0
        for k in range(J.shape[1]):
            gi += weight[k] * J[i, k] * residual[k]
        g[i] = gi
        for j in range(i, 6):
            s = 0.0
            for k in range(J.shape[1]):
                s += weight[k] * J[i, k] * J[j, k]
            H[i, j] = H[j, i] = s
    return H, g


@numba.njit(cache=True, nogil=True)
def nearest_within(queries: np.ndarray, points: np.ndarray, reach: float):
    """For each query [Q, 2], the index of the nearest of `points` [P, 2] closer than `reach` (-1 where
    none is) and its distance (inf where none; of equally near points, the first read): a uniform grid of cells about
    one point's share of the points' box, read in rings round the query's cell until no cell further out can hold
    a nearer point; where that share is over half of `reach`, cells `reach` wide, and the 3 x 3 round it."""
    count = queries.shape[0]
    index = np.full(count, -1, np.int64)
    distance = np.full(count, np.inf)
    if points.shape[0] == 0 or count == 0:
        return index, distance
    lo_x, lo_y = points[:, 0].min(), points[:, 1].min()
    hi_x, hi_y = points[:, 0].max(), points[:, 1].max()
    cell = max(np.sqrt((hi_x - lo_x + 1.0) * (hi_y - lo_y + 1.0) / points.shape[0]), 1.0)
    if 2.0 * cell >= reach:  # rings of cells that wide would read about as much as the 3 x 3 cells of `reach`
        cell = max(reach, 1e-6)
    nx = int((hi_x - lo_x) / cell) + 1
    ny = int((hi_y - lo_y) / cell) + 1
    owner = np.empty(points.shape[0], np.int64)
    starts = np.zeros(nx * ny + 1, np.int64)
    for k in range(points.shape[0]):
        owner[k] = int((points[k, 1] - lo_y) / cell) * nx + int((points[k, 0] - lo_x) / cell)
        starts[owner[k] + 1] += 1
    for c in range(nx * ny):
        starts[c + 1] += starts[c]
    order = np.empty(points.shape[0], np.int64)
    fill = starts[:-1].copy()
    for k in range(points.shape[0]):
        order[fill[owner[k]]] = k
        fill[owner[k]] += 1
    for q in range(count):
        qx, qy = queries[q, 0], queries[q, 1]
        ox, oy = max(lo_x - qx, 0.0, qx - hi_x), max(lo_y - qy, 0.0, qy - hi_y)
        if ox * ox + oy * oy >= reach * reach:  # the points' whole box is out of reach
            continue
        cx = int(np.floor((qx - lo_x) / cell))
        cy = int(np.floor((qy - lo_y) / cell))
        best, best_d = -1, reach * reach
        # the 3 x 3 cells round the query hold every point within reach (read inline: through a helper, 1.7x slower)
        if cell >= reach:
            for gy in range(max(cy - 1, 0), min(cy + 2, ny)):
                for gx in range(max(cx - 1, 0), min(cx + 2, nx)):
                    c = gy * nx + gx
                    for s in range(starts[c], starts[c + 1]):
                        k = order[s]
                        dx, dy = points[k, 0] - qx, points[k, 1] - qy
                        d = dx * dx + dy * dy
                        if d < best_d:
                            best, best_d = k, d
            if best >= 0:
                index[q], distance[q] = best, np.sqrt(best_d)
            continue
        r = 0
        while True:
            best, best_d = _ring_nearest(points, starts, order, nx, ny, cx, cy, r, qx, qy, best, best_d)
            # every point in a cell outside the rings read so far is at least `edge` from the query
            edge = min(qx - (lo_x + (cx - r) * cell), lo_x + (cx + r + 1) * cell - qx,
                       qy - (lo_y + (cy - r) * cell), lo_y + (cy + r + 1) * cell - qy)
            if (edge > 0.0 and edge * edge >= best_d) or (cx - r <= 0 and cy - r <= 0 and cx + r >= nx - 1
                                                          and cy + r >= ny - 1):
                break
            r += 1
        if best >= 0:
            index[q], distance[q] = best, np.sqrt(best_d)
    return index, distance


@numba.njit(cache=True, nogil=True)
def _ring_nearest(points, starts, order, nx, ny, cx, cy, r, qx, qy, best, best_d):
    """nearest_within's best (index, squared distance) after also reading the grid cells r cells round (cx, cy)."""
    for gy in range(max(cy - r, 0), min(cy + r + 1, ny)):
        edge_row = gy == cy - r or gy == cy + r
        gx = max(cx - r, 0)
        while gx < min(cx + r + 1, nx):
            c = gy * nx + gx
            for s in range(starts[c], starts[c + 1]):
                k = order[s]
                dx, dy = points[k, 0] - qx, points[k, 1] - qy
                d = dx * dx + dy * dy
                if d < best_d:
                    best, best_d = k, d
            gx = gx + 1 if edge_row or gx >= cx + r else cx + r  # a middle row's ring cells: its two ends
    return best, best_d


@numba.njit(cache=True, nogil=True)
def visible_contour(vertices: np.ndarray, faces: np.ndarray, edges: np.ndarray, edge_faces: np.ndarray,
                    face_normals: np.ndarray, face_centres: np.ndarray, X_CameraTool: np.ndarray, K: np.ndarray,
                    occluder: np.ndarray, spacing: float, grow: float, rim: np.ndarray, drawn_at: np.ndarray,
                    box: np.ndarray, stale_px: float):
    """The tool-frame points of the mesh's occluding contour (one every `spacing` metres along each edge
    between a face turned to the camera and one turned away) that this view sees as the silhouette's
    outline: inside the image, not behind the `occluder` mask [H, W], and within a pixel (3 x 3) of the
    outline of the silhouette drawn at the image's resolution (rim edges behind the tool itself project
    inside it). That outline, `rim` [H, W] bool, is drawn again only where a vertex has moved more than
    `stale_px` in x or y from `drawn_at` [N, 2], its vertices' pixels when last drawn (inf: never), within
    `box` [4] (x0, y0, x1, y1); all three are updated in place. Returns (points [m, 3], their pixels [m, 2])."""
    h, w = occluder.shape
    R = np.ascontiguousarray(X_CameraTool[:3, :3])
    t = np.ascontiguousarray(X_CameraTool[:3, 3])
    eye = -(R.T @ t)  # the camera in the tool frame
    front = np.empty(faces.shape[0], np.bool_)
    for f in range(faces.shape[0]):
        front[f] = (face_normals[f, 0] * (eye[0] - face_centres[f, 0])
                    + face_normals[f, 1] * (eye[1] - face_centres[f, 1])
                    + face_normals[f, 2] * (eye[2] - face_centres[f, 2])) > 0
    uv_v = np.empty((vertices.shape[0], 2))
    moved = 0.0
    for k in range(vertices.shape[0]):
        qx = R[0, 0] * vertices[k, 0] + R[0, 1] * vertices[k, 1] + R[0, 2] * vertices[k, 2] + t[0]
        qy = R[1, 0] * vertices[k, 0] + R[1, 1] * vertices[k, 1] + R[1, 2] * vertices[k, 2] + t[1]
        qz = max(R[2, 0] * vertices[k, 0] + R[2, 1] * vertices[k, 1] + R[2, 2] * vertices[k, 2] + t[2], 1e-6)
        uv_v[k, 0] = K[0, 0] * qx / qz + K[0, 2]
        uv_v[k, 1] = K[1, 1] * qy / qz + K[1, 2]
        moved = max(moved, abs(uv_v[k, 0] - drawn_at[k, 0]), abs(uv_v[k, 1] - drawn_at[k, 1]))
    if not moved <= stale_px:  # (nan and inf: drawn afresh)
        draw_rim(uv_v, faces, front, grow, rim, box)
        drawn_at[:] = uv_v
    total = 0
    for e in range(edges.shape[0]):
        if front[edge_faces[e, 0]] != front[edge_faces[e, 1]]:
            i0, i1 = edges[e, 0], edges[e, 1]
            length = np.sqrt((vertices[i1, 0] - vertices[i0, 0]) ** 2 + (vertices[i1, 1] - vertices[i0, 1]) ** 2
                             + (vertices[i1, 2] - vertices[i0, 2]) ** 2)
            total += max(1, int(np.ceil(length / spacing)))
    points = np.empty((total, 3))
    pixels = np.empty((total, 2))
    m = 0
    for e in range(edges.shape[0]):
        if front[edge_faces[e, 0]] == front[edge_faces[e, 1]]:
            continue
        i0, i1 = edges[e, 0], edges[e, 1]
        ax, ay, az = vertices[i0, 0], vertices[i0, 1], vertices[i0, 2]
        bx, by, bz = vertices[i1, 0] - ax, vertices[i1, 1] - ay, vertices[i1, 2] - az
        n = max(1, int(np.ceil(np.sqrt(bx * bx + by * by + bz * bz) / spacing)))
        for s in range(n):
            f = (s + 0.5) / n
            px, py, pz = ax + f * bx, ay + f * by, az + f * bz
            qx = R[0, 0] * px + R[0, 1] * py + R[0, 2] * pz + t[0]
            qy = R[1, 0] * px + R[1, 1] * py + R[1, 2] * pz + t[1]
            qz = max(R[2, 0] * px + R[2, 1] * py + R[2, 2] * pz + t[2], 1e-6)
            u, v = K[0, 0] * qx / qz + K[0, 2], K[1, 1] * qy / qz + K[1, 2]
            if not (u >= 0 and u < w - 1 and v >= 0 and v < h - 1):
                continue
            i, j = int(np.round(v)), int(np.round(u))
            if occluder[i, j]:
                continue
            near = False
            for a_ in range(max(i - 1, 0), min(i + 2, h)):
                for b_ in range(max(j - 1, 0), min(j + 2, w)):
                    if rim[a_, b_]:
                        near = True
            if near:
                points[m, 0], points[m, 1], points[m, 2] = px, py, pz
                pixels[m, 0], pixels[m, 1] = u, v
                m += 1
    return points[:m], pixels[:m]


@numba.njit(cache=True, nogil=True)
def draw_rim(uv_v: np.ndarray, faces: np.ndarray, front: np.ndarray, grow: float, rim: np.ndarray,
             box: np.ndarray) -> None:
    """The outline of the silhouette of the front faces at vertex pixels `uv_v` into `rim` [H, W] bool: its
    pixels inside with a neighbour (3 x 3) outside; the last one drawn, in `box` [4] (x0, y0, x1, y1), is
    cleared first, and `box` becomes this one's."""
    h, w = rim.shape
    rim[box[1]:box[3], box[0]:box[2]] = False
    x0 = max(int(np.floor(uv_v[:, 0].min())) - 3, 0)
    y0 = max(int(np.floor(uv_v[:, 1].min())) - 3, 0)
    x1 = min(int(np.ceil(uv_v[:, 0].max())) + 4, w)
    y1 = min(int(np.ceil(uv_v[:, 1].max())) + 4, h)
    box[0], box[1], box[2], box[3] = x0, y0, max(x1, x0), max(y1, y0)
    if x1 <= x0 or y1 <= y0:
        return
    inside = raster_box(uv_v, faces, front, x0, y0, x1 - x0, y1 - y0, 1, grow)
    bh, bw = inside.shape
    # an outline pixel: inside, with a neighbour (3 x 3) outside, the box's border counted inside; first each
    # pixel with its left and right neighbours, then those rows' results above and below it
    across = np.empty((bh, bw), np.uint8)
    for i in range(bh):
        for j in range(bw):
            across[i, j] = inside[i, j] & inside[i, max(j - 1, 0)] & inside[i, min(j + 1, bw - 1)]
    for i in range(bh):
        up, down = max(i - 1, 0), min(i + 1, bh - 1)
        for j in range(bw):
            if inside[i, j] and not (across[i, j] & across[up, j] & across[down, j]):
                rim[y0 + i, x0 + j] = True
