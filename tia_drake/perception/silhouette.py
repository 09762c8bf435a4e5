"""A mesh seen by a calibrated camera: projection, its silhouette, its occluding contour and its depth.

Everything here is plain numpy / OpenCV on the tool mesh's vertices and faces (the tool frame), a
pose X_CameraTool as a 4x4 matrix and OpenCV intrinsics K — what the tool tracker aligns to the
masks it sees.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from tia_drake.perception.kernels import raster_box

DRAWN_GROW = 0.4  # sample spacings: the area OpenCV's fillConvexPoly covers, which the tracker's IoUs were set on


@dataclass(frozen=True)
class MeshModel:
    """The tool mesh prepared for rendering silhouettes: vertices, faces and the edges between faces."""

    vertices: np.ndarray  # [N, 3] in the tool frame, metres
    faces: np.ndarray  # [F, 3]
    edges: np.ndarray  # [E, 2] vertex indices of edges shared by two faces
    edge_faces: np.ndarray  # [E, 2] the two faces of each edge
    face_normals: np.ndarray  # [F, 3]
    face_centres: np.ndarray  # [F, 3]
    radius: float  # of the bounding sphere about the centroid
    centroid: np.ndarray  # [3]
    symmetries: tuple[np.ndarray, ...]  # 4x4 S (identity first) with the mesh's surface at S·surface
    long_axis: np.ndarray  # [3] unit: the surface's principal axis of largest spread (a handle's direction)

    @staticmethod
    def from_trimesh(mesh: trimesh.Trimesh, max_faces: int = 3000) -> "MeshModel":
        """`mesh` ready for silhouettes; a scan of tens of thousands of faces is decimated to `max_faces`
        (quadric error: the outline moves well under a pixel). Kept once made, by the mesh's bytes: every
        episode's tracker prepares the same tool (its symmetry search alone takes 0.15 s)."""
        vertices, faces = np.ascontiguousarray(mesh.vertices, float), np.ascontiguousarray(mesh.faces, np.int64)
        key = hashlib.sha256(vertices.tobytes() + faces.tobytes()).hexdigest()
        return _prepared(key, vertices, faces, max_faces)


_PREPARED: dict = {}  # (sha256 of the vertices and faces, max_faces) -> MeshModel


def _prepared(key: str, vertices: np.ndarray, faces: np.ndarray, max_faces: int) -> MeshModel:
    if (key, max_faces) not in _PREPARED:
        if len(_PREPARED) >= 16:
            _PREPARED.pop(next(iter(_PREPARED)))
        model = _prepare(vertices, faces, max_faces)
        for value in vars(model).values():  # shared by every tracker of the tool: nobody may change it
            for array in (value if isinstance(value, tuple) else (value,)):
                if isinstance(array, np.ndarray):
                    array.setflags(write=False)
        _PREPARED[(key, max_faces)] = model
    return _PREPARED[(key, max_faces)]


def _prepare(vertices: np.ndarray, faces: np.ndarray, max_faces: int) -> MeshModel:
    mesh = trimesh.Trimesh(vertices, faces, process=True)
    if len(mesh.faces) > max_faces:
        mesh = mesh.simplify_quadric_decimation(face_count=max_faces)
    centroid = mesh.vertices.mean(axis=0)
    return MeshModel(np.asarray(mesh.vertices, float), np.asarray(mesh.faces), np.asarray(mesh.face_adjacency_edges),
                     np.asarray(mesh.face_adjacency), np.asarray(mesh.face_normals, float),
                     np.asarray(mesh.triangles_center, float),
                     float(np.max(np.linalg.norm(mesh.vertices - centroid, axis=1))), centroid,
                     find_symmetries(mesh), long_axis(mesh))


def long_axis(mesh: trimesh.Trimesh) -> np.ndarray:
    points = trimesh.sample.sample_surface(mesh, 5000, seed=0)[0]
    return np.linalg.eigh(np.cov((points - points.mean(axis=0)).T))[1][:, -1]


def find_symmetries(mesh: trimesh.Trimesh, tolerance: float = 0.001) -> tuple[np.ndarray, ...]:
    """The half-turns about the mesh's principal axes (through its centre of area) that map its surface
    onto itself within `tolerance` metres: a claw-less hammer's head looks the same both ways round, so
    its pose is only defined up to these."""

    points = trimesh.sample.sample_surface(mesh, 20000, seed=0)[0]
    centre = points.mean(axis=0)
    _, axes = np.linalg.eigh(np.cov((points - centre).T))
    tree = cKDTree(points)
    spacing = float(np.mean(tree.query(trimesh.sample.sample_surface(mesh, 4000, seed=1)[0])[0]))
    found = [np.eye(4)]
    for axis in axes.T:
        axis = np.where(np.abs(axis) < 0.02, 0.0, axis)  # a principal axis along a tool-frame axis is that axis
        axis /= np.linalg.norm(axis)
        R = 2.0 * np.outer(axis, axis) - np.eye(3)  # half-turn about `axis`
        S = np.eye(4)
        S[:3, :3], S[:3, 3] = R, centre - R @ centre
        distance, _ = tree.query(transform(S, points))
        if np.mean(distance) < spacing + tolerance / 4 and np.percentile(distance, 99) < 3 * tolerance:
            found.append(S)
    return tuple(found)


def transform(X: np.ndarray, points: np.ndarray) -> np.ndarray:
    return points @ X[:3, :3].T + X[:3, 3]


def project(K: np.ndarray, points_C: np.ndarray) -> np.ndarray:
    """Pixel coordinates (OpenCV: x right, y down, integer = pixel centre) of camera-frame points."""
    z = np.maximum(points_C[:, 2], 1e-6)
    return np.stack([K[0, 0] * points_C[:, 0] / z + K[0, 2], K[1, 1] * points_C[:, 1] / z + K[1, 2]], axis=1)


def render_silhouette(model: MeshModel, X_CameraTool: np.ndarray, K: np.ndarray, shape: tuple[int, int],
                      supersample: int = 4) -> np.ndarray:
    """uint8 mask (1 inside) of the mesh's projection into an image of `shape` (H, W): a pixel is inside
    when at least half of it is covered (for straight edges: when its centre is), like a camera's label
    image. Sampled `supersample` x `supersample` times per pixel within the projection's bounding box, a
    sample counted within DRAWN_GROW of a triangle, as a polygon fill marks the samples its edges cross."""
    mask = np.zeros(shape, np.uint8)
    drawn = drawn_box(model, X_CameraTool, K, shape, supersample)
    if drawn is not None:
        box, x0, y0 = drawn
        mask[y0:y0 + box.shape[0], x0:x0 + box.shape[1]] = box
    return mask


def drawn_box(model: MeshModel, X_CameraTool: np.ndarray, K: np.ndarray, shape: tuple[int, int],
              supersample: int = 4) -> tuple[np.ndarray, int, int] | None:
    """(uint8 box, x0, y0): render_silhouette's mask within the projection's bounding box, whose corner is
    (x0, y0); None where the box is outside the image."""
    uv = project(K, transform(X_CameraTool, model.vertices))
    h, w = shape
    x0, y0 = np.maximum(np.floor(uv.min(axis=0)).astype(int) - 1, 0)
    x1, y1 = np.minimum(np.ceil(uv.max(axis=0)).astype(int) + 2, [w, h])
    if x1 <= x0 or y1 <= y0:
        return None
    eye = np.linalg.inv(X_CameraTool)[:3, 3]  # faces turned away are covered by those turned to the camera
    front = np.einsum("ij,ij->i", model.face_normals, eye - model.face_centres) > 0
    return raster_box(uv, model.faces, front, int(x0), int(y0), int(x1 - x0), int(y1 - y0), supersample,
                      DRAWN_GROW), int(x0), int(y0)


def contour_points(model: MeshModel, X_CameraTool: np.ndarray, spacing: float = 0.004) -> np.ndarray:
    """Tool-frame points on the occluding contour: along edges between a face turned to the camera and
    one turned away, one point every `spacing` metres."""
    X_ToolCamera = np.linalg.inv(X_CameraTool)
    eye = X_ToolCamera[:3, 3]
    facing = np.einsum("ij,ij->i", model.face_normals, eye - model.face_centres) > 0
    rim = facing[model.edge_faces[:, 0]] != facing[model.edge_faces[:, 1]]
    a, b = model.vertices[model.edges[rim, 0]], model.vertices[model.edges[rim, 1]]
    lengths = np.linalg.norm(b - a, axis=1)
    counts = np.maximum(1, np.ceil(lengths / spacing).astype(int))
    owner = np.repeat(np.arange(len(a)), counts)
    step = (np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts) + 0.5) / counts[owner]
    return a[owner] + step[:, None] * (b - a)[owner]

def mesh_depth(vertices: np.ndarray, faces: np.ndarray, X_CameraTool: np.ndarray, K: np.ndarray,
               shape: tuple[int, int], chunk: int = 2_000_000) -> np.ndarray:
    """[H, W] float64: the camera-frame depth (z) of the nearest surface of the mesh (`vertices` [N, 3] in the
    tool frame, `faces` [F, 3]) at each pixel centre, inf where the mesh is not seen; a z-buffer over every
    face in front of the camera, each pixel's depth where its ray meets the face's plane (exact, not
    interpolated across the face's corners)."""
    h, w = shape
    depth = np.full(h * w, np.inf)
    p_C = vertices @ X_CameraTool[:3, :3].T + X_CameraTool[:3, 3]
    tri = p_C[faces]  # [F, 3, 3]
    tri = tri[(tri[..., 2] > 1e-4).all(axis=1)]  # faces wholly in front of the camera
    if len(tri) == 0:
        return depth.reshape(h, w)
    uv = np.stack([K[0, 0] * tri[..., 0] / tri[..., 2] + K[0, 2], K[1, 1] * tri[..., 1] / tri[..., 2] + K[1, 2]], -1)
    lo = np.maximum(np.ceil(uv.min(axis=1)), 0).astype(np.int64)  # the pixel centres inside each face's box
    hi = np.minimum(np.floor(uv.max(axis=1)), [w - 1, h - 1]).astype(np.int64)
    size = np.maximum(hi - lo + 1, 0)
    count = size[:, 0] * size[:, 1]
    keep = count > 0
    tri, uv, lo, size, count = tri[keep], uv[keep], lo[keep], size[keep], count[keep]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    offset = np.einsum("ij,ij->i", normal, tri[:, 0])
    bounds = np.concatenate([[0], np.cumsum(count)])
    start = 0
    while start < len(tri):  # faces in chunks of about `chunk` candidate pixels
        stop = int(np.searchsorted(bounds, bounds[start] + chunk, side="right")) - 1
        stop = max(stop, start + 1)
        f = np.repeat(np.arange(start, stop), count[start:stop])
        k = np.arange(bounds[start], bounds[stop]) - bounds[f]
        x = lo[f, 0] + k % size[f, 0]
        y = lo[f, 1] + k // size[f, 0]
        a, b, c = uv[f, 0], uv[f, 1], uv[f, 2]
        # inside: the three edge functions of the pixel centre share the sign of the face's area
        e0 = (b[:, 0] - a[:, 0]) * (y - a[:, 1]) - (b[:, 1] - a[:, 1]) * (x - a[:, 0])
        e1 = (c[:, 0] - b[:, 0]) * (y - b[:, 1]) - (c[:, 1] - b[:, 1]) * (x - b[:, 0])
        e2 = (a[:, 0] - c[:, 0]) * (y - c[:, 1]) - (a[:, 1] - c[:, 1]) * (x - c[:, 0])
        inside = ((e0 >= 0) & (e1 >= 0) & (e2 >= 0)) | ((e0 <= 0) & (e1 <= 0) & (e2 <= 0))
        ray = np.stack([(x - K[0, 2]) / K[0, 0], (y - K[1, 2]) / K[1, 1], np.ones(len(x))], -1)
        along = np.einsum("ij,ij->i", normal[f], ray)
        with np.errstate(divide="ignore", invalid="ignore"):
            z = offset[f] / along
        inside &= np.isfinite(z) & (z > 0)
        np.minimum.at(depth, (y * w + x)[inside], z[inside])
        start = stop
    return depth.reshape(h, w)
