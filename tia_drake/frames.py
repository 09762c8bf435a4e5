"""Pose conventions shared by the policy, perception and the deployment diagram.

The action and proprio vector is 9 numbers, ``[p_TaskTool (3), R_TaskTool[:, 0], R_TaskTool[:, 1]]``
(Diffusion Policy's "rotation_6d": the first two columns of the rotation matrix). This module
owns both directions of that conversion, plus the small pose helpers the rest of the code uses.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RigidTransform, RotationMatrix

POSE9_SIZE = 9


def pose_to_vector9(X: RigidTransform) -> np.ndarray:
    """RigidTransform -> [p (3), first two rotation columns (6)]."""
    R = X.rotation().matrix()
    return np.concatenate([X.translation(), R[:, 0], R[:, 1]])


def rotation6d_to_matrix(r6: np.ndarray) -> np.ndarray:
    """Gram-Schmidt the two columns back into a proper rotation matrix (Zhou et al. 2019)."""
    r6 = np.asarray(r6, dtype=float)
    a1, a2 = r6[..., 0:3], r6[..., 3:6]
    b1 = a1 / np.linalg.norm(a1, axis=-1, keepdims=True)
    a2 = a2 - np.sum(b1 * a2, axis=-1, keepdims=True) * b1
    b2 = a2 / np.linalg.norm(a2, axis=-1, keepdims=True)
    b3 = np.cross(b1, b2)
    return np.stack([b1, b2, b3], axis=-1)


def vector9_to_pose(v: np.ndarray) -> RigidTransform:
    """[p (3), rotation_6d (6)] -> RigidTransform; the 6-D part need not be orthonormal."""
    v = np.asarray(v, dtype=float)
    if v.shape != (POSE9_SIZE,):
        raise ValueError(f"a pose vector has {POSE9_SIZE} numbers [xyz, rotation_6d]; got shape {v.shape}")
    return RigidTransform(RotationMatrix(rotation6d_to_matrix(v[3:9])), v[0:3])


def pose_error(X_desired: RigidTransform, X_actual: RigidTransform) -> tuple[float, float]:
    """Translation error (m) and rotation angle error (rad) between two poses in one frame."""
    dp = float(np.linalg.norm(X_desired.translation() - X_actual.translation()))
    dR = X_desired.rotation().InvertAndCompose(X_actual.rotation())
    return dp, float(dR.ToAngleAxis().angle())


def interpolate_pose(X_A: RigidTransform, X_B: RigidTransform, s: float) -> RigidTransform:
    """Linear in position, SLERP in rotation; s in [0, 1]."""
    qa = X_A.rotation().ToQuaternion()
    qb = X_B.rotation().ToQuaternion()
    q = qa.slerp(float(s), qb)
    p = (1.0 - s) * X_A.translation() + s * X_B.translation()
    return RigidTransform(Quaternion(q.wxyz() / np.linalg.norm(q.wxyz())), p)


def camera_look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray = (0.0, 0.0, 1.0)) -> RigidTransform:
    """Pose of a Drake camera frame (+z forward, +x right, +y down) at `eye` looking at `target`."""
    eye, target, up = (np.asarray(x, dtype=float) for x in (eye, target, up))
    z = target - eye
    if np.linalg.norm(z) < 1e-9:
        raise ValueError("camera eye and target coincide")
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-6:  # looking straight along `up`: pick any right vector
        x = np.cross(z, [1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.cross(z, [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return RigidTransform(RotationMatrix(np.column_stack([x, y, z])), eye)


def minimum_jerk(s: np.ndarray | float) -> np.ndarray | float:
    """The minimum-jerk blend 10 s^3 - 15 s^4 + 6 s^5 on s in [0, 1] (clipped)."""
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s**2)
