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

from tia_drake.perception.fit_kernel import icp
from tia_drake.perception.silhouette import DRAWN_GROW, MeshModel, drawn_box, transform

HALF_PIXEL = 0.5  # a binary mask's edge lies this far outside the centres of its outermost pixels
INNER_PX = 2.0  # a pixel's cover is its contrast over that of the pixel this far inside the outline


@dataclass(frozen=True)
class SilhouetteView:
    K: np.ndarray
    X_TaskCamera: np.ndarray  # 4x4
    tool_mask: np.ndarray  # bool (H, W): pixels of the tool
    occluder_mask: np.ndarray  # bool (H, W): pixels of things in front of the tool (the hand)
    # (H, W) float or None: how far each pixel's colour is from the background's; a pixel the tool only
    # partly covers differs in proportion to its cover, which places the edge within the outline's pixels
    contrast: np.ndarray | None = None
    # (x0, y0, x1, y1) or None: tool_mask holds no pixel outside this box, so its outline and counts are
    # worked out in it (a fit's mask is cut to its reach: a whole-image pass per fit cost a fifth of the fit)
    box: tuple[int, int, int, int] | None = None

    def cut(self) -> tuple[slice, slice]:
        """The rows and columns of `box` (the whole image where there is none)."""
        if self.box is None:
            return slice(None), slice(None)
        x0, y0, x1, y1 = self.box
        return slice(y0, y1), slice(x0, x1)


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
    rows, columns = view.cut()
    bx, by, bw, bh = cv2.boundingRect(view.tool_mask[rows, columns].astype(np.uint8))
    bx, by = bx + (columns.start or 0), by + (rows.start or 0)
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


class _Cameras:
    """The views' X_CameraTask [V, 4, 4] and K [V, 3, 3], as the kernels take them."""

    def __init__(self, views: list[SilhouetteView]):
        self.X_CameraTask = np.stack([np.linalg.inv(v.X_TaskCamera) for v in views])
        self.K = np.stack([np.asarray(v.K, float) for v in views])


def _drawn_counts(model: MeshModel, X_TaskTool: np.ndarray, view: SilhouetteView) -> tuple[int, int] | None:
    """(|drawn|, |drawn & mask|) over the pixels the occluder leaves seen, counted in the drawn silhouette's box
    (count_nonzero: a bool sum is 20x slower); None where nothing is drawn."""
    drawn = drawn_box(model, np.linalg.inv(view.X_TaskCamera) @ X_TaskTool, view.K, view.tool_mask.shape)
    if drawn is None:
        return None
    box, x0, y0 = drawn
    cut = (slice(y0, y0 + box.shape[0]), slice(x0, x0 + box.shape[1]))
    inside = box.astype(bool) & ~view.occluder_mask[cut]
    return np.count_nonzero(inside), np.count_nonzero(inside & view.tool_mask[cut])


def silhouette_iou(model: MeshModel, X_TaskTool: np.ndarray, view: SilhouetteView) -> float:
    """The IoU of the drawn silhouette and the tool mask over the pixels the occluder leaves seen: |drawn & mask|,
    |drawn| + |mask| - that the union (the mask counted in the view's box)."""
    counts = _drawn_counts(model, X_TaskTool, view)
    if counts is None:  # nothing drawn: no pixel in common
        return 0.0
    rows, columns = view.cut()
    mask = np.count_nonzero(view.tool_mask[rows, columns] & ~view.occluder_mask[rows, columns])
    drawn, both = counts
    union = drawn + mask - both
    return float(both / union) if union else 0.0


def silhouette_share(model: MeshModel, X_TaskTool: np.ndarray, view: SilhouetteView) -> float:
    """The share of the drawn silhouette, where the occluder leaves it seen, that lies on the tool mask (0 where
    nothing of it is drawn or seen)."""
    counts = _drawn_counts(model, X_TaskTool, view)
    return 0.0 if counts is None else counts[1] / max(counts[0], 1)


def nearest_occluder_pixel(view: SilhouetteView) -> np.ndarray | None:
    """[H, W, 2]: for every pixel the (x, y) of the nearest occluder pixel (None with under 50 of them)."""
    hidden = view.occluder_mask
    ys, xs = np.nonzero(hidden)
    if len(xs) < 50:
        return None
    _, labels = cv2.distanceTransformWithLabels((~hidden).astype(np.uint8), cv2.DIST_L2, 5,
                                                labelType=cv2.DIST_LABEL_PIXEL)
    return np.stack([xs, ys], axis=1)[labels - 1]  # labels number the occluder pixels in raster order from 1


def nearest_maps(nearest: list, shape) -> np.ndarray:
    """[V, H, W, 2] int32: the views' nearest_occluder_pixel maps as the fit kernel takes them (-1 throughout
    for a view without one)."""
    maps = np.full((len(nearest), *shape, 2), -1, np.int32)
    for v, found in enumerate(nearest):
        if found is not None:
            maps[v] = found
    return maps


def fit_contours(model: MeshModel, views: list[SilhouetteView], X_TaskTool: np.ndarray, iterations: int = 30,
                 reach_px: float = 20.0, scale_px: float = 0.7, spacing: float = 0.001, refine: int = 8,
                 grip: np.ndarray | None = None, grip_weight: int = 20, nearest=None,
                 prior_pairs: float = 0.0, anchor: np.ndarray | None = None,
                 settle: tuple[float, float] = (1e-5, 5e-6), coarse: tuple[float, float] = (0.0, 0.0),
                 coarse_stride: int = 1, steps: int = 3, rim_stale_px: float = 0.0,
                 occluders: np.ndarray | None = None) -> ContourFit:
    """The fitted pose from X_TaskTool. `grip`, a tool-frame point the hand holds (the occluder): where it
    projects outside the hand mask it is pulled to the nearest hand pixel, as `grip_weight` outline pairs.
    `nearest`: per view nearest_occluder_pixel of it (or nearest_maps of those), where the caller has it already
    (the same hand mask for every fit of a frame). `prior_pairs`: a pull back to X_TaskTool as strong as that
    many outline pairs a pixel off where a turn moves a point at the model's radius (or a shift moves the tool)
    by a pixel, in the point-to-line steps: a turn the outline barely sees (a round rod's roll) ends near the
    start, one it sees is hardly slowed; towards `anchor` instead of the start where given. `settle` (rad, m):
    a pairing's steps that move the pose less than this end its phase; `coarse`, the same for the
    point-to-point phase once its reach is down to MIN_REACH_PX (where the re-pairing of pixels keeps it
    jittering). `coarse_stride`: that phase pairs every such outline pixel, and contour points that much
    further apart (fit_kernel.icp); `steps`, the Gauss-Newton steps per pairing; `rim_stale_px`, how far (pixels)
    the drawn silhouette may move before the outline that tells contour points on it from those behind it is drawn
    again (0: every pairing). `occluders`: the views' occluder masks stacked [V, H, W] bool, where the caller has
    them already (every fit of a frame shares them)."""
    outlines = [_outline(v) for v in views]
    if grip is None:
        nearest = np.full((len(views), 1, 1, 2), -1, np.int32)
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
    starts = np.cumsum([0] + [len(points) for points, _ in outlines])
    outline = np.ascontiguousarray(np.concatenate([points for points, _ in outlines]).reshape(-1, 2), float)
    across = np.ascontiguousarray(np.concatenate([normals for _, normals in outlines]).reshape(-1, 2), float)
    if occluders is None:
        occluders = np.stack([v.occluder_mask.astype(bool) for v in views])
    maps = nearest if isinstance(nearest, np.ndarray) else nearest_maps(nearest, occluders.shape[1:])
    X, rms, inliers = icp(X, X0, np.zeros(6) if weights is None else weights, model.vertices, model.faces,
                          model.edges, model.edge_faces, model.face_normals, model.face_centres, model.centroid,
                          cameras.X_CameraTask, cameras.K, occluders, outline, across, starts,
                          np.zeros(3) if grip is None else np.asarray(grip, float), 0 if grip is None else grip_weight,
                          maps, iterations, float(reach_px), float(scale_px), float(spacing),
                          DRAWN_GROW, refine, *map(float, settle), *map(float, coarse), int(coarse_stride), int(steps),
                          float(rim_stale_px))
    iou = float(np.mean([silhouette_iou(model, X, v) for v in views]))
    return ContourFit(X, rms, float(inliers), iou)
