"""The tool pose that makes the mesh's occluding contour meet the tool mask's outline in every view.

A two-sided contour ICP in the images: model contour points (projected) are paired with the
nearest pixel of the observed outline, and observed outline pixels with the nearest projected
contour point; the pose is then solved by robust least squares over those pairs, and the pairing
repeated. The last steps count only each pair's offset across the outline (point to line), and the
outline lies within its pixels where the view says how far each pixel differs from the background
(a pixel the tool half covers is half as changed), which takes out most of the fit's bias from the pixel
grid. Outline pixels next to an
occluder (the hand) or the image border are not the tool's silhouette and are left out, as are model
points the occluder hides: a tool half covered by the hand is fitted on the half that shows.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from tia_drake.perception.kernels import nearest_within, normal_equations, visible_contour
from tia_drake.perception.silhouette import DRAWN_GROW, MeshModel, project, render_silhouette, transform

HALF_PIXEL = 0.5  # a binary mask's edge lies this far outside the centres of its outermost pixels
INNER_PX = 2.0  # a pixel's cover is its contrast over that of the pixel this far inside the outline
MIN_REACH_PX = 3.0


@dataclass(frozen=True)
class SilhouetteView:
    K: np.ndarray
    X_TaskCamera: np.ndarray  # 4x4
    tool_mask: np.ndarray  # bool (H, W): pixels of the tool
    occluder_mask: np.ndarray  # bool (H, W): pixels of things in front of the tool (the hand)
    # (H, W) float or None: how far each pixel's colour is from the background's; a pixel the tool only
    # partly covers differs in proportion to its cover, which places the edge within the outline's pixels
    contrast: np.ndarray | None = None


@dataclass(frozen=True)
class ContourFit:
    X_TaskTool: np.ndarray  # 4x4
    rms_px: float  # of the inlier pairs at the end
    inliers: float  # fraction of model contour points within reach of the outline
    iou: float  # mean over views of the silhouette's IoU with the tool mask, occluded pixels ignored


def _outline(view: SilhouetteView, margin: int = 2, pad: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """The tool mask's outline that is the tool's own silhouette: (M, 2) pixel coordinates (x, y) and
    (M, 2) unit normals pointing out of the mask. Worked out in the mask's bounding box grown by `pad`
    pixels, more than the filters below reach."""
    h, w = view.tool_mask.shape
    bx, by, bw, bh = cv2.boundingRect(view.tool_mask.astype(np.uint8))
    if bw == 0:
        return np.zeros((0, 2)), np.zeros((0, 2))
    x0, y0, x1, y1 = max(bx - pad, 0), max(by - pad, 0), min(bx + bw + pad, w), min(by + bh + pad, h)
    mask = view.tool_mask[y0:y1, x0:x1].astype(np.uint8)
    edge = mask - cv2.erode(mask, np.ones((3, 3), np.uint8))
    blocked = cv2.dilate(view.occluder_mask[y0:y1, x0:x1].astype(np.uint8), np.ones((2 * margin + 3,) * 2, np.uint8))
    edge[blocked > 0] = 0
    y, x = np.nonzero(edge)
    inside = (x + x0 >= margin) & (x + x0 < w - margin) & (y + y0 >= margin) & (y + y0 < h - margin)
    y, x = y[inside], x[inside]
    # the silhouette's edge lies about half a pixel outside the centres of its outermost pixels
    smooth = cv2.GaussianBlur(mask.astype(np.float32), (5, 5), 1.0)
    gx, gy = cv2.Sobel(smooth, cv2.CV_32F, 1, 0)[y, x], cv2.Sobel(smooth, cv2.CV_32F, 0, 1)[y, x]
    normal = -np.stack([gx, gy], axis=1) / np.maximum(np.hypot(gx, gy), 1e-6)[:, None]
    x, y = x + x0, y + y0
    offset = np.full(len(x), HALF_PIXEL)
    if view.contrast is not None:  # the pixel's cover, from its contrast over an inner pixel's: the edge within it
        xi = np.clip(np.round(x - INNER_PX * normal[:, 0]).astype(int), 0, w - 1)
        yi = np.clip(np.round(y - INNER_PX * normal[:, 1]).astype(int), 0, h - 1)
        inner = np.where(view.tool_mask[yi, xi], view.contrast[yi, xi], view.contrast[y, x])
        offset = np.clip(view.contrast[y, x] / np.maximum(inner, 1e-6), 0.0, 1.0) - 0.5
    return np.stack([x, y], axis=1) + offset[:, None] * normal, normal.astype(float)


def _pose(x: np.ndarray, X0: np.ndarray, centre_T: np.ndarray) -> np.ndarray:
    """X0 moved by a rotation vector x[:3] about the tool point `centre_T` and a translation x[3:] (task frame)."""
    R = _rotation(x[:3])
    X = X0.copy()
    c = transform(X0, centre_T[None])[0]
    X[:3, :3] = R @ X0[:3, :3]
    X[:3, 3] = R @ (X0[:3, 3] - c) + c + x[3:]
    return X


def _rotation(r: np.ndarray) -> np.ndarray:
    """The rotation matrix of rotation vector r (Rodrigues)."""
    angle = float(np.sqrt(r @ r))
    if angle < 1e-12:
        return np.eye(3)
    k = r / angle
    cross = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(angle) * cross + (1.0 - np.cos(angle)) * (cross @ cross)


class _Cameras:
    """The views' X_CameraTask [V, 4, 4] and K [V, 3, 3], as the kernels take them."""

    def __init__(self, views: list[SilhouetteView]):
        self.X_CameraTask = np.stack([np.linalg.inv(v.X_TaskCamera) for v in views])
        self.K = np.stack([np.asarray(v.K, float) for v in views])


def _gauss_newton_step(pairs, X: np.ndarray, centre_T: np.ndarray, scale_px: float, slide: float, prior,
                       cameras: _Cameras):
    """One robust (soft-L1 weighted) Gauss-Newton step of the pose update [rotation vector about the tool
    point `centre_T`, translation] (task frame) for the pairs (view index, model points, outline points,
    outline normals): a pair's residual is its pixel offset across the outline and `slide` times its offset
    along it (0: point to line, a point may slide along the outline; 1: point to point). `prior`, None or
    (weights [6], the pose's offset from the start [6]): a pull back to the start. Returns the step and the
    offsets across the outline [n] in pixels. `pairs`: _packed."""
    index, points, targets, normals = pairs
    H, g, residuals = normal_equations(points, targets, normals, index, X, cameras.X_CameraTask, cameras.K,
                                       transform(X, centre_T[None])[0], float(scale_px), float(slide))
    if prior is not None:
        weights, offset = prior
        H += np.diag(weights)
        g += weights * offset
    delta = -np.linalg.solve(H + 1e-9 * np.trace(H) * np.eye(6), g)
    return delta, residuals


def _packed(pairs) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per-view pairs (view index, model points, outline points, normals) as the kernel's four arrays."""
    index = np.concatenate([np.full(len(p[1]), p[0]) for p in pairs])
    return (index, *(np.ascontiguousarray(np.concatenate([p[j] for p in pairs]), float) for j in (1, 2, 3)))


def _offset(X: np.ndarray, X0: np.ndarray, centre_T: np.ndarray) -> np.ndarray:
    """[rotation vector, translation of the tool point `centre_T`] (task frame) that takes X0 to X."""
    r = Rotation.from_matrix(X[:3, :3] @ X0[:3, :3].T).as_rotvec()
    return np.concatenate([r, transform(X, centre_T[None])[0] - transform(X0, centre_T[None])[0]])


def silhouette_iou(model: MeshModel, X_TaskTool: np.ndarray, view: SilhouetteView) -> float:
    X_CameraTool = np.linalg.inv(view.X_TaskCamera) @ X_TaskTool
    rendered = render_silhouette(model, X_CameraTool, view.K, view.tool_mask.shape).astype(bool)
    seen = ~view.occluder_mask
    union = ((rendered | view.tool_mask) & seen).sum()
    return float(((rendered & view.tool_mask) & seen).sum() / union) if union else 0.0


def nearest_occluder_pixel(view: SilhouetteView) -> np.ndarray | None:
    """[H, W, 2]: for every pixel the (x, y) of the nearest occluder pixel (None with under 50 of them)."""
    hidden = view.occluder_mask
    ys, xs = np.nonzero(hidden)
    if len(xs) < 50:
        return None
    _, labels = cv2.distanceTransformWithLabels((~hidden).astype(np.uint8), cv2.DIST_L2, 5,
                                                labelType=cv2.DIST_LABEL_PIXEL)
    return np.stack([xs, ys], axis=1)[labels - 1]  # labels number the occluder pixels in raster order from 1


def _grip_pairs(view: SilhouetteView, nearest: np.ndarray | None, X: np.ndarray, grip: np.ndarray, weight: int):
    """A grip outside the hand in this view: the grip point paired `weight` times with the nearest hand pixel
    (normal: the way to it); inside the hand (or no hand seen) nothing."""
    uv = project(view.K, transform(np.linalg.inv(view.X_TaskCamera) @ X, grip[None]))[0]
    h, w = view.occluder_mask.shape
    if nearest is None or not (0 <= uv[0] < w and 0 <= uv[1] < h):
        return None
    target = nearest[int(uv[1]), int(uv[0])].astype(float)
    offset = uv - target
    if np.linalg.norm(offset) <= 2.0:
        return None
    normal = offset / np.linalg.norm(offset)
    return np.repeat(grip[None], weight, 0), np.repeat(target[None], weight, 0), np.repeat(normal[None], weight, 0)


def fit_contours(model: MeshModel, views: list[SilhouetteView], X_TaskTool: np.ndarray, iterations: int = 30,
                 reach_px: float = 20.0, scale_px: float = 0.7, spacing: float = 0.001, refine: int = 8,
                 grip: np.ndarray | None = None, grip_weight: int = 20, nearest=None,
                 prior_pairs: float = 0.0, anchor: np.ndarray | None = None,
                 settle: tuple[float, float] = (1e-5, 5e-6), coarse: tuple[float, float] = (0.0, 0.0)) -> ContourFit:
    """The fitted pose from X_TaskTool. `grip`, a tool-frame point the hand holds (the occluder): where it
    projects outside the hand mask it is pulled to the nearest hand pixel, as `grip_weight` outline pairs.
    `nearest`: per view nearest_occluder_pixel of it, where the caller has it already (the same hand mask
    for every fit of a frame). `prior_pairs`: a pull back to X_TaskTool as strong as that many outline pairs
    a pixel off where a turn moves a point at the model's radius (or a shift moves the tool) by a pixel, in the
    point-to-line steps: a turn the outline barely sees (a round rod's roll) ends near the start, one it sees
    is hardly slowed; towards `anchor` instead of the start where given. `settle` (rad, m): a round of
    three steps that moves the pose less than this ends its phase; `coarse`, the same for the point-to-point
    phase once its reach is down to MIN_REACH_PX (where the re-pairing of pixels keeps it jittering)."""
    outlines = [_outline(v) for v in views]
    if grip is None:
        nearest = [None] * len(views)
    elif nearest is None:
        nearest = [nearest_occluder_pixel(v) for v in views]
    X = np.array(X_TaskTool, float)
    X0 = X.copy() if anchor is None else np.array(anchor, float)
    weights = None
    if prior_pairs > 0:  # as `prior_pairs` outline pairs a pixel off where the model's radius moves a pixel
        px_per_m = np.mean([v.K[0, 0] / max(transform(np.linalg.inv(v.X_TaskCamera) @ X, model.centroid[None])[0, 2],
                                            1e-3) for v in views])
        weights = prior_pairs * px_per_m**2 * np.r_[[model.radius**2] * 3, [1.0] * 3]
    cameras = _Cameras(views)
    rms, inliers = float("nan"), 0.0
    # first each pair's whole offset counts (point to point: a wide basin), with a shrinking reach, until
    # the pose settles; then, up to `refine` more times, only the offset across the outline (point to line),
    # so the pairing's sideways slack along a straight edge biases nothing
    slide, it, refining = 1.0, 0, 0
    while True:
        reach = max(reach_px * (0.7 ** it), MIN_REACH_PX) if slide else MIN_REACH_PX
        pairs, matched, total = [], 0, 0  # pairs per view: (view index, model points, outline points, normals)
        for v, (view, (points, normals), hand) in enumerate(zip(views, outlines, nearest)):
            if not len(points):
                continue
            P, uv = visible_contour(model.vertices, model.faces, model.edges, model.edge_faces, model.face_normals,
                                    model.face_centres, cameras.X_CameraTask[v] @ X, cameras.K[v],
                                    view.occluder_mask, spacing, DRAWN_GROW)
            total += len(P)
            k, _ = nearest_within(uv, points, reach)
            ok = k >= 0
            matched += ok.sum()
            found = [(P[ok], points[k[ok]], normals[k[ok]])]
            # the other side: every outline pixel pulls its nearest projected contour point
            k2, _ = nearest_within(points, uv, reach)
            ok2 = k2 >= 0
            found.append((P[k2[ok2]], points[ok2], normals[ok2]))
            held = None if grip is None else _grip_pairs(view, hand, X, grip, grip_weight)
            if held is not None:
                found.append(held)
            pairs.append((v, *(np.concatenate(part) for part in zip(*found))))
        inliers = matched / max(total, 1)
        if not pairs or sum(len(p[1]) for p in pairs) < 12:
            break
        step, packed = np.zeros(6), _packed(pairs)
        for _ in range(3):  # Gauss-Newton steps with these pairs
            # the pull back to the start acts in the point-to-line steps only, once the fit is in its basin: a
            # pull from the first step on holds a fast move (a golf club's kick) back out of it
            prior = None if weights is None or slide else (weights, _offset(X, X0, model.centroid))
            delta, r = _gauss_newton_step(packed, X, model.centroid, scale_px, slide, prior, cameras)
            X = _pose(delta, X, model.centroid)
            step += np.abs(delta)
        good = np.abs(r) < 3 * scale_px
        rms = float(np.sqrt(np.mean(r[good] ** 2))) if good.any() else float("nan")
        settled = np.linalg.norm(step[:3]) < settle[0] and np.linalg.norm(step[3:]) < settle[1]
        near = reach <= MIN_REACH_PX and np.linalg.norm(step[:3]) < coarse[0] and np.linalg.norm(step[3:]) < coarse[1]
        it, refining = it + 1, refining + (slide == 0.0)
        if slide and (settled or near or it >= iterations):
            slide = 0.0
        elif not slide and (settled or refining >= refine):
            break
    iou = float(np.mean([silhouette_iou(model, X, v) for v in views]))
    return ContourFit(X, rms, float(inliers), iou)
