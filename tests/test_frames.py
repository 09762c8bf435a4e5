import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from tia_drake.frames import (
    camera_look_at,
    interpolate_pose,
    minimum_jerk,
    pose_error,
    pose_to_vector9,
    rotation6d_to_matrix,
    vector9_to_pose,
)


def random_pose(rng):
    return RigidTransform(RollPitchYaw(rng.uniform(-np.pi, np.pi, 3)), rng.normal(size=3))


def test_vector9_round_trip():
    rng = np.random.default_rng(0)
    for _ in range(50):
        X = random_pose(rng)
        v = pose_to_vector9(X)
        assert v.shape == (9,)
        np.testing.assert_allclose(v[3:6], X.rotation().matrix()[:, 0])
        np.testing.assert_allclose(vector9_to_pose(v).GetAsMatrix4(), X.GetAsMatrix4(), atol=1e-12)


def test_rotation6d_orthonormalises_a_noisy_vector():
    rng = np.random.default_rng(1)
    R = RotationMatrix(RollPitchYaw(0.3, -0.4, 1.2)).matrix()
    r6 = np.concatenate([R[:, 0], R[:, 1]]) + 0.01 * rng.normal(size=6)
    M = rotation6d_to_matrix(r6)
    np.testing.assert_allclose(M.T @ M, np.eye(3), atol=1e-12)
    assert np.linalg.det(M) == pytest.approx(1.0)
    assert np.degrees(RotationMatrix(R).InvertAndCompose(RotationMatrix(M)).ToAngleAxis().angle()) < 2.0


def test_vector9_rejects_wrong_size():
    with pytest.raises(ValueError, match="9 numbers"):
        vector9_to_pose(np.zeros(7))


def test_interpolate_pose_midpoint_and_ends():
    X_A = RigidTransform(RotationMatrix.MakeZRotation(0.0), [0, 0, 0])
    X_B = RigidTransform(RotationMatrix.MakeZRotation(1.0), [1, 2, 3])
    mid = interpolate_pose(X_A, X_B, 0.5)
    np.testing.assert_allclose(mid.translation(), [0.5, 1.0, 1.5])
    assert pose_error(mid, RigidTransform(RotationMatrix.MakeZRotation(0.5), [0.5, 1, 1.5]))[1] < 1e-12
    assert pose_error(interpolate_pose(X_A, X_B, 1.0), X_B) == pytest.approx((0.0, 0.0), abs=1e-9)


def test_camera_look_at_points_z_at_target_and_y_down():
    X = camera_look_at([1.0, -1.0, 1.0], [0.0, 0.0, 0.0])
    z = X.rotation().matrix()[:, 2]
    np.testing.assert_allclose(z, -np.array([1.0, -1.0, 1.0]) / np.sqrt(3))
    assert X.rotation().matrix()[2, 1] < 0  # image y points down in the world
    with pytest.raises(ValueError):
        camera_look_at([0, 0, 0], [0, 0, 0])


def test_minimum_jerk_boundary_values():
    s = np.linspace(0, 1, 101)
    b = minimum_jerk(s)
    assert b[0] == 0 and b[-1] == pytest.approx(1.0) and np.all(np.diff(b) >= 0)
    assert minimum_jerk(0.5) == pytest.approx(0.5)
