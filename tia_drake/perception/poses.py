"""Pose sequences of the tracked tool: their temporal smoothing, and the error between two poses modulo a
tool's symmetries (what the tracker and the score report use)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def smooth(poses: np.ndarray, valid: np.ndarray, still_m: float = 0.004, still_deg: float = 2.0) -> np.ndarray:
    """Temporal smoothing that leaves motion alone: a frame between two valid neighbours is moved a
    quarter of the way to their mean where the three lie on a line within the noise (second difference
    under `still_m` and `still_deg`); a hammer's strike, which bends the path far more, is kept."""
    out = poses.copy()
    for t in range(1, len(poses) - 1):
        if not (valid[t - 1] and valid[t] and valid[t + 1]):
            continue
        a, b, c = poses[t - 1], poses[t], poses[t + 1]
        bend = a[:3, 3] - 2 * b[:3, 3] + c[:3, 3]
        r_ab = Rotation.from_matrix(b[:3, :3] @ a[:3, :3].T).as_rotvec()
        r_bc = Rotation.from_matrix(c[:3, :3] @ b[:3, :3].T).as_rotvec()
        if np.linalg.norm(bend) > still_m or np.degrees(np.linalg.norm(r_bc - r_ab)) > still_deg:
            continue
        out[t, :3, 3] = b[:3, 3] + 0.25 * bend
        out[t, :3, :3] = Rotation.from_rotvec(0.25 * (r_bc - r_ab)).as_matrix() @ b[:3, :3]
    return out


def pose_error(X_est: np.ndarray, X_true: np.ndarray, symmetries=(np.eye(4),)) -> tuple[float, float]:
    """(translation m, rotation deg) between two 4x4 poses, the least over the tool's symmetries."""
    best = (np.inf, np.inf)
    for S in symmetries:
        X = X_est @ S
        dp = float(np.linalg.norm(X[:3, 3] - X_true[:3, 3]))
        dR = float(np.degrees(Rotation.from_matrix(X[:3, :3] @ X_true[:3, :3].T).magnitude()))
        best = min(best, (dp, dR), key=lambda e: e[0] / 0.003 + e[1] / 2.0)
    return best

