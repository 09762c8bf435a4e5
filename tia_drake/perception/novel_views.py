"""Novel viewpoints from one frame pair: a coloured point scene from the two views, rendered from new camera poses.

Reconstruction (`reconstruct`): each view's depth by plane sweep against the other view — the other
image warped onto planes parallel to the task frame's table (z = 0 .. 0.6 m: a table, a board, a
pan lie flat in them), a colour cost box-filtered over a window, the best plane per pixel refined
by a parabola — standing where the two views' depths agree. A pixel without a distinct match (no
texture, or a surface the other view does not show) or whose match the other view contradicts is a
hole: on the plane its rim lies in where the rim is flat (a pan's floor), else on the table plane,
else on a far backdrop (the sky). A match that fits as well all along the epipolar line (an edge
along it, the sky) is no match. Where perception tracked the tool, the pixels its mesh covers take
the mesh's depth at that pose (a black pan or a steel head has no texture to match). Every pixel of both views
becomes a point, so a real pose shows its own image. The images come in with the hand already
filled by the background (as the dataset's real views), so the hand is masked out of every novel
view exactly as it is out of the real ones.

Rendering (`render`, `render_view`): the points projected into the new camera, each splatted as a
small square, nearest in front (a z-buffer by sorting; the nearer real view's points first when the
camera is clearly nearer one), then the pixels no point reached filled from their neighbours
(OpenCV's inpainting); the dataset's view is drawn at twice 128x128 and area-averaged. Numpy, not a
differentiable renderer or fitted 3-D Gaussians: the points already carry more detail than a
128x128 view shows, one sort per view keeps it cheap on a CPU (see benchmarks/novel_view_throughput.py),
and fitting splats per frame pair would cost seconds each here.

Camera poses (`sample_pose`): between the two real cameras (the paper's interpolation: the distance
and direction from the point both look at blended, orientations by SLERP, weights from Beta(5, 2)
or Beta(2, 5)) or around one (yaw and pitch about that point, distance scaled; NovelViewOptions).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from tia_drake.perception.silhouette import mesh_depth
from tia_drake.perception.task_frame import PerceptionError


@dataclass(frozen=True)
class PointScene:
    p_Task: np.ndarray  # [N, 3] float32, task frame
    rgb: np.ndarray  # [N, 3] uint8
    spacing: np.ndarray  # [N] float32: metres between neighbouring points (a point's footprint)
    view: np.ndarray | None = None  # [N] int8: the real view each point came from
    cameras: tuple | None = None  # the real views' X_TaskCamera (4x4 each)


def _scaled(K: np.ndarray, scale: float) -> np.ndarray:
    """K of the image resized by `scale` (pixel centres kept: u' = (u + 0.5) s - 0.5)."""
    S = np.array([[scale, 0.0, 0.5 * scale - 0.5], [0.0, scale, 0.5 * scale - 0.5], [0.0, 0.0, 1.0]])
    return S @ K


def _rays(K: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """[H, W, 3] camera-frame rays with z = 1 through every pixel centre."""
    h, w = shape
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    return np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], axis=-1)


def _table_depth(K: np.ndarray, X_TaskCamera: np.ndarray, shape) -> np.ndarray:
    """[H, W] depth (camera z) at which each pixel's ray meets the task frame's z = 0 plane (inf if never)."""
    rays = _rays(K, shape) @ X_TaskCamera[:3, :3].T  # task-frame directions, scaled to unit camera z
    height = X_TaskCamera[2, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        depth = -height / rays[..., 2]
    return np.where(depth > 0, depth, np.inf)


def _plane_cost(a: np.ndarray, other: np.ndarray, K, K_other, X_OC: np.ndarray, n: np.ndarray, d: float,
                window: int, clip: float) -> np.ndarray:
    """[H, W]: the mean absolute colour difference over a window between image `a` (float) and `other` warped
    onto the plane n.X = d of `a`'s camera (X_OC: that camera in the other's frame); `clip` where the warp
    leaves `other`."""
    h, w = a.shape[:2]
    H = K_other @ (X_OC[:3, :3] + np.outer(X_OC[:3, 3], n / d)) @ np.linalg.inv(K)
    warped = cv2.warpPerspective(other, H, (w, h), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP)
    seen = cv2.warpPerspective(np.ones(other.shape[:2], np.uint8), H, (w, h),
                               flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP)
    c = np.minimum(np.abs(a - warped.astype(np.float32)).mean(axis=-1), clip)
    c[seen == 0] = clip
    return cv2.blur(c, (window, window))


def depth_map(image, other, K, K_other, X_TaskCamera, X_TaskOther, heights: tuple[float, float] = (-0.02, 0.6),
              planes: int = 160, window: int = 7, clip: float = 40.0, table_slack: float = 3.0,
              distinct: float = 5.0, unique: tuple[float, int] = (4.0, 6)) -> np.ndarray:
    """[H, W] depth (camera z, metres) of `image` by plane sweep against `other` over planes parallel to the
    task frame's table (z = const, from heights[0] to heights[1]: nothing is under the table, the work is
    within reach above it; a table, a board, a pan lie flat in them, so a window sees no slant). nan
    where the best match is no match (cost at `clip`), is not `distinct` grey levels better than the mean
    of the planes the pixel sees in the other view (no texture, or a surface the other view does not
    show: any plane fits), is not `unique` (more than unique[1] planes cost within unique[0] grey levels of
    the best: an edge along the epipolar line, or a patch of sky, fits all along it), or the pixel looks
    above every plane. Where the table plane itself (z = 0) costs within `table_slack` of the best, the
    table."""
    levels = np.unique(np.r_[np.linspace(heights[0], heights[1], planes), 0.0])
    X_OC = np.linalg.inv(X_TaskOther) @ X_TaskCamera
    a = image.astype(np.float32)
    n, above = -X_TaskCamera[2, :3], X_TaskCamera[2, 3]  # task z in this camera's frame (down); the camera's height
    rise = (_rays(K, image.shape[:2]) @ X_TaskCamera[2, :3]).astype(np.float32)  # task z per metre of depth
    costs = np.stack([_plane_cost(a, other, K, K_other, X_OC, n, above - z, window, clip) if above - z > 0.05
                      else np.full(a.shape[:2], clip, np.float32) for z in levels])
    best = np.argmin(costs, axis=0)
    least = np.take_along_axis(costs, best[None], 0)[0]
    # sub-plane refinement: a parabola through the best plane's cost and its two neighbours
    i0, i2 = np.clip(best - 1, 0, len(levels) - 1), np.clip(best + 1, 0, len(levels) - 1)
    c0 = np.take_along_axis(costs, i0[None], 0)[0]
    c2 = np.take_along_axis(costs, i2[None], 0)[0]
    curve = c0 - 2 * least + c2
    shift = np.where((curve > 1e-6) & (i0 != best) & (i2 != best), 0.5 * (c0 - c2) / np.maximum(curve, 1e-6), 0.0)
    height = np.interp(best + np.clip(shift, -0.5, 0.5), np.arange(len(levels)), levels)
    table = int(np.flatnonzero(levels == 0.0)[0])
    height = np.where((costs[table] < clip * 0.999) & (costs[table] <= least + table_slack), 0.0, height)
    with np.errstate(divide="ignore", invalid="ignore"):
        depth = (height - above) / rise
    inview = costs < clip * 0.999
    typical = np.sum(np.where(inview, costs, 0.0), axis=0) / np.maximum(inview.sum(axis=0), 1)
    vague = (costs <= least + unique[0]).sum(axis=0) > unique[1]
    depth[((least >= clip * 0.999) | (typical - least < distinct) | vague) & (height != 0.0)] = np.nan
    depth[~((depth > 0) & np.isfinite(depth))] = np.nan
    return depth


def edge_map(image: np.ndarray) -> np.ndarray:
    """[H, W] bool: the image's Canny edges (what parts one textureless region from another)."""
    return cv2.Canny(cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2GRAY), 20, 40) > 0


def fill_holes(depth: np.ndarray, K: np.ndarray, X_TaskCamera: np.ndarray, flat_m: float = 0.004,
               image: np.ndarray | None = None) -> np.ndarray:
    """`depth` with each hole (a connected region without a match: a textureless pan's floor, a board square)
    on the plane its rim lies in, where the rim's points lie in one within `flat_m` (RMS) and the plane
    keeps the whole hole within the rim's depths (0.8x to 1.25x: a hole the rim closes, not the sky past a
    table's edge); other holes stay nan. With the `image`, its edges part holes
    (a black pan's floor from the tan table beside it, both without texture) and the edge pixels left
    take their nearest filled neighbour's depth (an object's outline belongs to the object)."""
    edges = np.zeros(depth.shape, bool) if image is None else edge_map(image)
    hole = np.isnan(depth) & ~edges
    count, labels, stats, _ = cv2.connectedComponentsWithStats(hole.astype(np.uint8), connectivity=4)
    if count <= 1:
        return depth
    rays = _rays(K, depth.shape)
    found = np.nan_to_num(depth, nan=0.0)
    rim = cv2.dilate(labels.astype(np.float32), np.ones((3, 3), np.uint8)).astype(np.int32)  # a neighbour's label
    out = depth.copy()
    ys, xs = np.nonzero(~np.isnan(depth) & (rim > 0))
    owner = rim[ys, xs]
    order = np.argsort(owner)
    ys, xs, owner = ys[order], xs[order], owner[order]
    starts = np.searchsorted(owner, np.arange(count + 1))
    for label in range(1, count):
        a, b = starts[label], starts[label + 1]
        if b - a < 6:
            continue
        p = rays[ys[a:b], xs[a:b]] * found[ys[a:b], xs[a:b], None]  # camera frame
        centre = p.mean(axis=0)
        normal = np.linalg.svd(p - centre, full_matrices=False)[2][-1]
        if np.sqrt(np.mean(((p - centre) @ normal) ** 2)) > flat_m:
            continue
        region = labels == label
        facing = rays[region] @ normal
        with np.errstate(divide="ignore", invalid="ignore"):
            fill = (centre @ normal) / facing
        z = p[:, 2]
        if not np.all((fill > 0.8 * z.min()) & (fill < 1.25 * z.max())):
            continue  # the plane runs on past the rim's depths: an open region (the sky over a table's edge)
        out[region] = fill
    for _ in range(3):  # the edge pixels between holes: the nearest filled neighbour
        left = np.isnan(out) & edges
        if not left.any():
            break
        # replicated borders: erode's default border value is FLT_MAX, a finite depth for a pixel with no neighbour
        near = cv2.erode(np.where(np.isnan(out), np.inf, out).astype(np.float32), np.ones((3, 3), np.uint8),
                         borderType=cv2.BORDER_REPLICATE)
        out[left & np.isfinite(near)] = near[left & np.isfinite(near)]
    return out


def backdrop(depth: np.ndarray, K: np.ndarray, X_TaskCamera: np.ndarray, far: float = 3.0,
             sky: float = 6.0, image: np.ndarray | None = None) -> np.ndarray:
    """`depth` with its holes on the plane of their rim (fill_holes, parted by `image`'s edges), and those
    left on the table plane where the pixel's ray meets it within `far`, else at `sky` (the backdrop)."""
    depth = fill_holes(depth, K, X_TaskCamera, image=image)
    table = _table_depth(K, X_TaskCamera, depth.shape)
    fill = np.where(np.isfinite(table) & (table < far), table, sky)
    return np.where(np.isnan(depth), fill, depth)


def _points(depth: np.ndarray, K: np.ndarray, X_TaskCamera: np.ndarray) -> np.ndarray:
    p_C = _rays(K, depth.shape) * depth[..., None]
    return p_C @ X_TaskCamera[:3, :3].T + X_TaskCamera[:3, 3]


def _project(K, X_TaskCamera, p_Task):
    """(pixels [..., 2], camera z [...]) of task-frame points (in double precision: a pixel's rounding)."""
    p_C = (p_Task - X_TaskCamera[:3, 3]) @ X_TaskCamera[:3, :3]
    z = p_C[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = np.stack([K[0, 0] * p_C[..., 0] / z + K[0, 2], K[1, 1] * p_C[..., 1] / z + K[1, 2]], axis=-1)
    return uv, z


@dataclass(frozen=True)
class ToolPrior:
    """The tracked tool in a frame pair: its mesh (tool frame, metres) at perception's X_TaskTool, and the
    hand's pixels per view (where the hand-filled image shows background, not the tool)."""

    vertices: np.ndarray  # [N, 3]
    faces: np.ndarray  # [F, 3]
    X_TaskTool: np.ndarray  # 4x4
    hand_masks: tuple[np.ndarray, ...]  # per view [H, W] bool


def reconstruct(images, Ks, X_TaskCameras, scale: float = 0.5, agree: float = 0.03, tool: ToolPrior | None = None,
                **sweep) -> PointScene:
    """The coloured points of one frame pair (images hand-filled, [H, W, 3] uint8 RGB; Ks 3x3; X_TaskCamera
    4x4 from the board) at `scale` of the views' resolution: each view's plane-sweep depth, kept where
    the other view's depth at the point's projection agrees within `agree` of the depth (relative);
    pixels without a match on the table plane or the far backdrop. With the tracked `tool`, the pixels
    its mesh covers (not the hand's) take the mesh's depth: a black pan or a steel head has no texture
    to match, and perception already knows where it is."""
    if len(images) != 2:
        raise PerceptionError(f"novel views: {len(images)} views given; the reconstruction needs two")
    if any(np.isnan(X).any() for X in X_TaskCameras):
        raise PerceptionError("novel views: a view has no camera pose (the board was not seen in this frame)")
    baseline = np.linalg.norm(X_TaskCameras[0][:3, 3] - X_TaskCameras[1][:3, 3])
    if baseline < 0.01:
        raise PerceptionError(f"novel views: the two cameras are at the same place ({baseline * 1000:.1f} mm apart); "
                              f"depth from two views needs a baseline")
    for i, image in enumerate(images):
        grey = cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2GRAY).astype(np.float32)
        spread = np.sqrt(np.maximum(cv2.blur(grey**2, (7, 7)) - cv2.blur(grey, (7, 7)) ** 2, 0.0))
        if np.mean(spread > 2.0) < 0.01:
            raise PerceptionError(f"novel views: view {i} has no texture to match (a blank or uniform image)")
    small = [cv2.resize(im, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA) for im in images]
    Ks_ = [_scaled(K, scale) for K in Ks]
    depths = [depth_map(small[i], small[1 - i], Ks_[i], Ks_[1 - i], X_TaskCameras[i], X_TaskCameras[1 - i], **sweep)
              for i in range(2)]
    known = [np.zeros(d.shape, bool) for d in depths]
    if tool is not None and np.isfinite(tool.X_TaskTool).all():
        for i in range(2):
            X_CameraTool = np.linalg.inv(X_TaskCameras[i]) @ tool.X_TaskTool
            z = mesh_depth(tool.vertices, tool.faces, X_CameraTool, Ks_[i], depths[i].shape)
            hand = cv2.resize(tool.hand_masks[i].astype(np.float32), depths[i].shape[::-1],
                              interpolation=cv2.INTER_AREA) > 0
            known[i] = np.isfinite(z) & ~hand
            depths[i][known[i]] = z[known[i]]
    points, colours, spacing, source = [], [], [], []
    for i in range(2):
        matched = np.isfinite(depths[i])
        uv, z = _project(Ks_[1 - i], X_TaskCameras[1 - i], _points(np.where(matched, depths[i], 1.0), Ks_[i],
                                                                    X_TaskCameras[i]))
        h, w = depths[1 - i].shape
        ij = np.round(np.nan_to_num(uv, nan=-1.0)).astype(int)
        inside = matched & (ij[..., 0] >= 0) & (ij[..., 0] < w) & (ij[..., 1] >= 0) & (ij[..., 1] < h)
        there = np.full(depths[i].shape, np.nan)
        there[inside] = depths[1 - i][ij[..., 1][inside], ij[..., 0][inside]]
        # a match stands where the other view's depth there is the same surface (within `agree`, relative)
        # or a nearer one (the point hidden from the other view: a pan's floor behind its wall), or it falls
        # outside the other view; not where the other view sees past it or has no match either (a sky's
        # chance match); those are holes: on their rim's plane, else the table or the backdrop. Every pixel
        # is kept: its own view shows it.
        agreed = known[i] | (matched & (~inside | (there <= (1.0 + agree) * z)))
        depth = backdrop(np.where(agreed, depths[i], np.nan), Ks_[i], X_TaskCameras[i], image=small[i])
        points.append(_points(depth, Ks_[i], X_TaskCameras[i]).reshape(-1, 3))
        colours.append(small[i].reshape(-1, 3))
        spacing.append((depth / Ks_[i][0, 0]).astype(np.float32).ravel())
        source.append(np.full(depth.size, i, np.int8))
    p = np.concatenate(points).astype(np.float32)
    if len(p) < 100:
        raise PerceptionError(f"novel views: the reconstruction has {len(p)} points (expected thousands): the two "
                              f"views share too little of the scene")
    return PointScene(p, np.concatenate(colours), np.concatenate(spacing), np.concatenate(source),
                      tuple(np.array(X, float) for X in X_TaskCameras))


SHARED_DEG = 10.0  # a camera within this of being as near to both real views draws both in one z-buffer
GAP_PX, GAP_REL = 2, 0.03  # a far surface seen through a gap this wide, this much farther, is a gap (seen_through)


def _splat(uv, z, rgb, radius, image, depth, covered, allowed) -> None:
    """Draws points (far first, so the nearest wins) as squares of their radius into the pixels `allowed`."""
    h, w = covered.shape
    order = np.argsort(-z)
    uv, z, rgb, radius = uv[order], z[order], rgb[order], radius[order]
    base = np.round(uv).astype(int)
    for r in range(int(radius.max(initial=0)) + 1):
        sel = radius >= r
        for dx in range(-r, r + 1):
            for dy in range(-r, r + 1):
                if max(abs(dx), abs(dy)) != r:
                    continue
                x, y = base[sel, 0] + dx, base[sel, 1] + dy
                ok = (x >= 0) & (x < w) & (y >= 0) & (y < h)
                xs, ys, zs, cs = x[ok], y[ok], z[sel][ok], rgb[sel][ok]
                # a ring written after the centres only where it is nearer than what is there
                nearer = (zs < depth[ys, xs] - (0.0 if r == 0 else 0.01 * zs)) & allowed[ys, xs]
                xs, ys, zs, cs = xs[nearer], ys[nearer], zs[nearer], cs[nearer]
                image[ys, xs], depth[ys, xs], covered[ys, xs] = cs, zs, True


def seen_through(depth: np.ndarray, gap_px: int = GAP_PX, rel: float = GAP_REL) -> np.ndarray:
    """[H, W] bool: pixels of a z-buffer that show a far surface through a gap, up to `gap_px` wide, between
    a nearer surface's points (a pan's floor seen far more obliquely by its real view than by the novel
    one): farther by `rel` (relative) than the depth's grey opening (min then max filter), which removes
    far specks narrower than its window and leaves the edges of wider regions where they are."""
    window = np.ones((2 * gap_px + 1,) * 2, np.uint8)
    opened = cv2.dilate(cv2.erode(depth, window), window)
    with np.errstate(invalid="ignore", over="ignore"):  # empty pixels: inf
        return np.isfinite(depth) & (depth > opened * (1.0 + rel))


def render(scene: PointScene, K: np.ndarray, X_TaskCamera: np.ndarray, shape: tuple[int, int],
           fill: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """(image [H, W, 3] uint8, covered [H, W] bool) of the scene seen by a camera with intrinsics K at
    X_TaskCamera: every point a square of its footprint, the nearest in front. Where the scene knows its
    views and one is nearer the camera by SHARED_DEG or more, its points are drawn first and the other
    view's only where they left a pixel empty (a point the far view placed wrongly does not cover what
    the near view saw right); about as near to both, one z-buffer for all (there, drawing one view first
    misplaces more than it saves). Where no point lands, or a far surface shows through a gap in a
    nearer one (seen_through), the neighbours' colours are filled in (`fill`). An empty scene, or one of
    which nothing is in view, is an error."""
    h, w = shape
    if len(scene.p_Task) == 0:
        raise PerceptionError("novel views: the scene is empty; nothing to render")
    uv, z = _project(K, X_TaskCamera, scene.p_Task)
    front = z > 1e-3
    radius = np.zeros(len(z), int)
    # a square as wide as the point's footprint in pixels (1 px up to a footprint of 3; inpainting fills the rest)
    radius[front] = np.clip(np.round(0.5 * K[0, 0] * scene.spacing[front] / z[front] - 0.5), 0, 3)
    front &= (uv[:, 0] > -4) & (uv[:, 0] < w + 3) & (uv[:, 1] > -4) & (uv[:, 1] < h + 3)  # in view
    image = np.zeros((h, w, 3), np.uint8)
    depth = np.full((h, w), np.inf, np.float32)
    covered = np.zeros((h, w), bool)
    groups = [front]
    if scene.view is not None and scene.cameras is not None:
        target = look_point(scene.cameras)
        angles = [view_angle_deg(X_TaskCamera, target, [X]) for X in scene.cameras]
        if abs(angles[0] - angles[1]) >= SHARED_DEG:
            near = int(np.argmin(angles))
            groups = [front & (scene.view == near), front & (scene.view != near)]
    for group in groups:
        allowed = ~covered
        _splat(uv[group], z[group], scene.rgb[group], radius[group], image, depth, covered, allowed)
    if not covered.any():
        raise PerceptionError("novel views: no point of the scene is in view of the novel camera")
    if fill:
        covered &= ~seen_through(depth)
    if fill and not covered.all():
        image = cv2.inpaint(image, (~covered).astype(np.uint8), 3, cv2.INPAINT_TELEA)
    return image, covered


def crop_intrinsics(K: np.ndarray, shape: tuple[int, int], side: int) -> np.ndarray:
    """K of the dataset's view of an image of `shape` (H, W): its centred square crop area-resized to side."""
    h, w = shape
    s = min(h, w)
    K = np.array(K, float)
    K[0, 2] -= (w - s) // 2
    K[1, 2] -= (h - s) // 2
    return _scaled(K, side / s)


def render_view(scene: PointScene, K: np.ndarray, X_TaskCamera: np.ndarray, shape: tuple[int, int], side: int = 128,
                supersample: int = 2, policy_view=None) -> np.ndarray:
    """[side, side, 3] uint8: what the dataset holds of a camera (intrinsics K, images of `shape`) at
    X_TaskCamera — the centred square crop, area-resized, or the `policy_view` camera (policy_view.py) at
    its position — rendered `supersample` times finer, then area-averaged as the real views are."""
    fine = side * supersample
    if policy_view is not None:
        image, _ = render(scene, policy_view.intrinsics(fine), policy_view.camera_at(X_TaskCamera), (fine, fine))
        return cv2.resize(image, (side, side), interpolation=cv2.INTER_AREA)
    image, _ = render(scene, crop_intrinsics(K, shape, fine), X_TaskCamera, (fine, fine))
    return cv2.resize(image, (side, side), interpolation=cv2.INTER_AREA)


@dataclass(frozen=True)
class NovelViewOptions:
    """Where novel cameras go: with probability `between` the paper's interpolation between the two real
    cameras (weight from Beta(5, 2) or Beta(2, 5)), else around a real camera by uniform yaw, pitch and
    distance offsets."""

    between: float = 0.5
    yaw_deg: float = 30.0
    pitch_deg: float = 15.0
    distance: tuple[float, float] = (0.9, 1.1)

    def __post_init__(self):
        if not 0.0 <= self.between <= 1.0:
            raise PerceptionError(f"novel views: between={self.between}; expected a share in [0, 1]")
        if self.yaw_deg < 0 or self.pitch_deg < 0 or not 0 < self.distance[0] <= self.distance[1]:
            raise PerceptionError(f"novel views: yaw {self.yaw_deg}, pitch {self.pitch_deg}, distance "
                                  f"{self.distance}; expected ranges >= 0 and 0 < near <= far")


def sample_pose(X_TaskCameras, rng: np.random.Generator, options: NovelViewOptions = NovelViewOptions()):
    """(kind, X_TaskCamera) of one seeded novel camera for the two real ones."""
    if rng.random() < options.between:
        w = rng.beta(5, 2) if rng.random() < 0.5 else rng.beta(2, 5)
        return "between", interpolated_pose(X_TaskCameras[0], X_TaskCameras[1], w)
    X = X_TaskCameras[int(rng.integers(2))]
    return "around", orbited_pose(X, look_point(X_TaskCameras), rng.uniform(-1, 1) * options.yaw_deg,
                                  rng.uniform(-1, 1) * options.pitch_deg, rng.uniform(*options.distance))


def look_point(X_TaskCameras) -> np.ndarray:
    """The point nearest both cameras' optical axes (least squares)."""
    A, b = np.zeros((3, 3)), np.zeros(3)
    for X in X_TaskCameras:
        d = X[:3, 2] / np.linalg.norm(X[:3, 2])
        P = np.eye(3) - np.outer(d, d)
        A += P
        b += P @ X[:3, 3]
    return np.linalg.solve(A, b)


def interpolated_pose(X0: np.ndarray, X1: np.ndarray, weight: float) -> np.ndarray:
    """The camera `weight` of the way from X0 to X1: the distance to the look-at point and the direction from it
    blended, the orientation by SLERP."""
    target = look_point([X0, X1])
    r0, r1 = X0[:3, 3] - target, X1[:3, 3] - target
    direction = (1 - weight) * r0 / np.linalg.norm(r0) + weight * r1 / np.linalg.norm(r1)
    distance = (1 - weight) * np.linalg.norm(r0) + weight * np.linalg.norm(r1)
    X = np.eye(4)
    X[:3, :3] = Slerp([0.0, 1.0], Rotation.from_matrix([X0[:3, :3], X1[:3, :3]]))(weight).as_matrix()
    X[:3, 3] = target + distance * direction / np.linalg.norm(direction)
    return X


def orbited_pose(X: np.ndarray, target: np.ndarray, yaw_deg: float, pitch_deg: float = 0.0,
                 distance_scale: float = 1.0) -> np.ndarray:
    """Camera X moved on a sphere about `target`, still looking the same way at it: turned by `yaw_deg` about
    the axis through the target that is upright (task z) but for the part along the view, then tilted by
    `pitch_deg` about the level axis across the view, its distance scaled. A yaw (or a pitch) alone moves
    the camera's direction from the target by exactly that angle."""
    d = (X[:3, 3] - target) / np.linalg.norm(X[:3, 3] - target)
    up = np.array([0.0, 0.0, 1.0]) - d[2] * d
    up = up / np.linalg.norm(up) if np.linalg.norm(up) > 1e-6 else np.cross(d, [1.0, 0.0, 0.0])
    across = np.cross(d, up)
    R = Rotation.from_rotvec(np.radians(pitch_deg) * across).as_matrix() @ \
        Rotation.from_rotvec(np.radians(yaw_deg) * up).as_matrix()
    out = np.eye(4)
    out[:3, :3] = R @ X[:3, :3]
    out[:3, 3] = target + distance_scale * (R @ (X[:3, 3] - target))
    return out


def view_angle_deg(X: np.ndarray, target: np.ndarray, real: list[np.ndarray]) -> float:
    """Degrees between the directions from `target` to camera X and to the nearest real camera."""
    d = X[:3, 3] - target
    angles = []
    for Y in real:
        e = Y[:3, 3] - target
        angles.append(np.degrees(np.arccos(np.clip(d @ e / (np.linalg.norm(d) * np.linalg.norm(e)), -1.0, 1.0))))
    return float(min(angles))
