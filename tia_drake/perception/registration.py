"""Rigid registration of observed 3-D points to the tool mesh: point-to-plane ICP and a global start.

`icp` aligns points (a partial, noisy scan of the tool: reconstructed points, or another model's
surface) to the mesh's surface: each point paired with the nearest mesh sample, then a linearised
point-to-plane least-squares step, trimmed of the worst pairs (a missing half or clutter),
repeated. Rigid only: no scale, no reflection (trimesh's registration.icp fits both unless told
not to). `register` starts it from the principal axes of both point sets, every proper sign
choice, and keeps the best: no hint of the answer is needed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation


@dataclass(frozen=True)
class Registration:
    X_ModelPoints: np.ndarray  # 4x4: the points' frame in the mesh's frame (model ← points)
    rms: float  # m, of the kept pairs' point-to-plane distances
    inliers: float  # fraction of points kept


class SurfaceModel:
    """Dense samples of a mesh's surface with normals, indexed for nearest-neighbour queries."""

    def __init__(self, mesh: trimesh.Trimesh, samples: int = 20000, seed: int = 0):
        points, faces = trimesh.sample.sample_surface(mesh, samples, seed=seed)
        self.points, self.normals = np.asarray(points), np.asarray(mesh.face_normals[faces])
        self.tree = cKDTree(self.points)


def _apply(X: np.ndarray, p: np.ndarray) -> np.ndarray:
    return p @ X[:3, :3].T + X[:3, 3]


def icp(model: SurfaceModel, points: np.ndarray, X0: np.ndarray, iterations: int = 40, keep: float = 0.9,
        tolerance: float = 1e-7) -> Registration:
    """Refines X_ModelPoints from X0 by trimmed point-to-plane ICP (`keep`: fraction of pairs kept)."""
    X = np.array(X0, float)
    rms, kept = np.inf, 0.0
    for _ in range(iterations):
        p = _apply(X, points)
        distance, index = model.tree.query(p)
        q, n = model.points[index], model.normals[index]
        r = np.einsum("ij,ij->i", p - q, n)
        order = np.argsort(np.abs(r))[: max(6, int(keep * len(r)))]
        p, n, r = p[order], n[order], r[order]
        A = np.c_[np.cross(p, n), n]  # d r / d [rotation vector, translation] for a small motion
        delta = np.linalg.lstsq(A, -r, rcond=None)[0]
        step = np.eye(4)
        step[:3, :3], step[:3, 3] = Rotation.from_rotvec(delta[:3]).as_matrix(), delta[3:]
        X = step @ X
        rms, kept = float(np.sqrt(np.mean(r**2))), len(order) / len(points)
        if np.linalg.norm(delta) < tolerance:
            break
    return Registration(X, rms, kept)


def _frame(points: np.ndarray) -> np.ndarray:
    centre = points.mean(axis=0)
    axes = np.linalg.eigh(np.cov((points - centre).T))[1][:, ::-1]  # largest spread first
    X = np.eye(4)
    X[:3, :3], X[:3, 3] = axes * [1, 1, np.linalg.det(axes)], centre
    return X


def register(model: SurfaceModel, points: np.ndarray, keep: float = 0.9, starts: int = 96,
             seed: int = 0) -> Registration:
    """Global: `starts` seeded random rotations with the points' centre on the model's, and the two
    ways of laying their principal axes on the model's, each refined by icp on a subsample; the best is
    refined on all the points. (A partial scan's principal axes need not be the whole model's, so they
    are only some of the starts.)"""
    rng = np.random.default_rng(seed)
    X_model, X_points = _frame(model.points), _frame(points)
    sample = points[rng.permutation(len(points))[:400]]
    centre = sample.mean(axis=0)
    candidates = [X_model @ np.diag([s, s, 1.0, 1.0]) @ np.linalg.inv(X_points) for s in (1.0, -1.0)]
    for R in Rotation.random(starts, random_state=seed).as_matrix():
        X0 = np.eye(4)
        X0[:3, :3], X0[:3, 3] = R, X_model[:3, 3] - R @ centre
        candidates.append(X0)
    best = None
    for X0 in candidates:
        found = icp(model, sample, X0, iterations=30, keep=keep)
        if best is None or found.rms < best.rms:
            best = found
    return icp(model, points, best.X_ModelPoints, keep=keep)
