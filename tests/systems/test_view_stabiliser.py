import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix

from tia_drake.frames import camera_look_at
from tia_drake.systems.view_stabiliser import ViewStabiliser, intrinsics, padded_fov_y, stabilising_pad

EYE, TARGET = [0.55, -0.55, 0.60], [0.0, 0.0, 0.05]
W, H, FOV = 128, 96, 30.0


def _project(K, X_TaskCamera: RigidTransform, p_Task) -> np.ndarray:
    """Pinhole projection, written out: the camera looks along its +z, x right, y down."""
    p_C = X_TaskCamera.inverse().multiply(np.asarray(p_Task, float))
    return np.array([K[0, 0] * p_C[0] / p_C[2] + K[0, 2], K[1, 1] * p_C[1] / p_C[2] + K[1, 2]])


def _turned(R_TaskView: RotationMatrix, roll: float, pitch: float, yaw: float) -> RotationMatrix:
    R_chain = (RotationMatrix.MakeXRotation(roll) @ RotationMatrix.MakeYRotation(pitch)
               @ RotationMatrix.MakeZRotation(yaw))
    return R_chain @ R_TaskView  # the mount turns about the task axes through the optical centre


def test_points_seen_by_a_turned_camera_land_where_the_still_view_sees_them():
    X_TaskView = camera_look_at(EYE, TARGET)
    bounds = {"roll": np.radians(3.0), "pitch": np.radians(3.0), "yaw": np.radians(3.0)}
    pad = stabilising_pad(W, H, FOV, X_TaskView.rotation(), bounds)
    assert 10 <= pad <= 40, pad
    R_TaskCamera = _turned(X_TaskView.rotation(), *np.radians([2.5, -2.0, 3.0]))
    X_TaskCamera = RigidTransform(R_TaskCamera, X_TaskView.translation())
    K_image = intrinsics(W + 2 * pad, H + 2 * pad, padded_fov_y(H, FOV, pad))
    K_view = intrinsics(W, H, FOV)
    np.testing.assert_allclose(K_image[0, 0], K_view[0, 0])  # the same focal length, a wider image
    gx, gy = np.meshgrid(np.linspace(-0.12, 0.12, 4), np.linspace(-0.09, 0.09, 3))  # 8-20 px apart in the view
    points = np.column_stack([gx.ravel(), gy.ravel(), 0.04 * (np.arange(12) % 3)])
    yy, xx = np.mgrid[0:H + 2 * pad, 0:W + 2 * pad]
    image = np.zeros((H + 2 * pad, W + 2 * pad, 3), np.float64)
    for p in points:  # each point a Gaussian blob in the turned camera's image
        u, v = _project(K_image, X_TaskCamera, p)
        image[..., 0] += 255 * np.exp(-((xx - u) ** 2 + (yy - v) ** 2) / (2 * 1.5 ** 2))
    image = np.clip(image, 0, 255).astype(np.uint8)

    system = ViewStabiliser(W, H, FOV, pad, X_TaskView.rotation())
    context = system.CreateDefaultContext()
    system.GetInputPort("rgb").FixValue(context, AbstractValue.Make(image))
    system.GetInputPort("label").FixValue(context, AbstractValue.Make(np.full(image.shape[:2], 7, np.int16)))
    system.GetInputPort("X_TaskCamera").FixValue(context, AbstractValue.Make(X_TaskCamera))
    view = system.GetOutputPort("rgb").Eval(context)[..., 0].astype(float)
    label = system.GetOutputPort("label").Eval(context)
    assert view.shape == (H, W) and label.shape == (H, W) and np.all(label == 7)  # every view ray was in the image
    vy, vx = np.mgrid[0:H, 0:W]
    checked = 0
    for p in points:
        u, v = _project(K_view, X_TaskView, p)
        if not (4 <= u <= W - 5 and 4 <= v <= H - 5):
            continue
        window = (np.abs(vx - u) <= 4) & (np.abs(vy - v) <= 4)
        weights = view * window
        centroid = np.array([(weights * vx).sum(), (weights * vy).sum()]) / weights.sum()
        assert np.linalg.norm(centroid - [u, v]) < 0.15, (centroid, (u, v))
        checked += 1
    assert checked >= 10


def test_the_pad_covers_every_turn_within_the_bounds_and_nothing_without_one():
    X_TaskView = camera_look_at(EYE, TARGET)
    assert stabilising_pad(W, H, FOV, X_TaskView.rotation(), {}) == 0
    assert stabilising_pad(W, H, FOV, X_TaskView.rotation(), {"x": 0.02, "roll": 0.0}) == 0  # translations: no warp
    bounds = {"roll": np.radians(2.0), "pitch": np.radians(4.0), "yaw": np.radians(1.0)}
    pad = stabilising_pad(W, H, FOV, X_TaskView.rotation(), bounds)
    K_view_inv = np.linalg.inv(intrinsics(W, H, FOV))
    K_image = intrinsics(W + 2 * pad, H + 2 * pad, padded_fov_y(H, FOV, pad))
    corners = np.array([[0, 0, 1], [W - 1, 0, 1], [0, H - 1, 1], [W - 1, H - 1, 1], [W / 2, 0, 1]], float).T
    rng = np.random.default_rng(1)
    worst = 0.0
    for angles in rng.uniform(-1, 1, (500, 3)) * [bounds["roll"], bounds["pitch"], bounds["yaw"]]:
        R_CameraView = (_turned(X_TaskView.rotation(), *angles).inverse() @ X_TaskView.rotation()).matrix()
        x = K_image @ R_CameraView @ K_view_inv @ corners
        x = x[:2] / x[2]
        assert np.all(x >= 0) and np.all(x[0] <= W + 2 * pad - 1) and np.all(x[1] <= H + 2 * pad - 1)
        worst = max(worst, float(np.max(np.abs(x[0] - (W + 2 * pad - 1) / 2))) - (W - 1) / 2)
    assert worst > 0.5 * pad  # and it is not much wider than needed
