"""A mesh seen by a calibrated camera: projection, its silhouette, and its occluding contour.

Everything here is plain numpy / OpenCV on the tool mesh's vertices and faces (the tool frame), a
pose X_CameraTool as a 4x4 matrix and OpenCV intrinsics K — what the tool tracker aligns to the
masks it sees.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import trimesh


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

    @staticmethod
    def from_trimesh(mesh: trimesh.Trimesh) -> "MeshModel":
        mesh = trimesh.Trimesh(mesh.vertices, mesh.faces, process=True)
        adjacency = mesh.face_adjacency
        edges = mesh.face_adjacency_edges
        centroid = mesh.vertices.mean(axis=0)
        return MeshModel(np.asarray(mesh.vertices, float), np.asarray(mesh.faces), np.asarray(edges),
                         np.asarray(adjacency), np.asarray(mesh.face_normals, float),
                         np.asarray(mesh.triangles_center, float),
                         float(np.max(np.linalg.norm(mesh.vertices - centroid, axis=1))), centroid,
                         find_symmetries(mesh))


def find_symmetries(mesh: trimesh.Trimesh, tolerance: float = 0.001) -> tuple[np.ndarray, ...]:
    """The half-turns about the mesh's principal axes (through its centre of area) that map its surface
    onto itself within `tolerance` metres: a claw-less hammer's head looks the same both ways round, so
    its pose is only defined up to these."""
    from scipy.spatial import cKDTree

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
                      subpixel_bits: int = 2) -> np.ndarray:
    """uint8 mask (1 inside) of the mesh's projection into an image of `shape` (H, W)."""
    uv = project(K, transform(X_CameraTool, model.vertices))
    scale = 1 << subpixel_bits
    tris = np.round(uv[model.faces] * scale).astype(np.int32)
    mask = np.zeros(shape, np.uint8)
    cv2.fillPoly(mask, list(tris), 1, lineType=cv2.LINE_8, shift=subpixel_bits)
    return mask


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
