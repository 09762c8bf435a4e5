"""The policy view cut out of a demonstration frame: a point lands where the virtual camera projects it, the
warp agrees with rendering the virtual camera directly, and the robot camera of `tia pipeline` is that camera."""

import numpy as np
import pytest

from tia_drake.frames import camera_look_at
from tia_drake.perception import novel_views as nv
from tia_drake.perception.policy_view import PolicyView, policy_view_image

K = np.array([[503.17, 0.0, 319.5], [0.0, 503.17, 239.5], [0.0, 0.0, 1.0]])
EYE, TARGET = np.array([0.35, -0.45, 0.5]), np.array([-0.05, 0.0, 0.05])
X_TaskReal = camera_look_at(EYE, TARGET).GetAsMatrix4()
VIEW = PolicyView((0.0, 0.0, 0.10), 27.0)


def _project(K, X_TaskCamera, p):
    q = np.linalg.inv(X_TaskCamera) @ np.append(p, 1.0)
    return (K @ q[:3])[:2] / q[2]


def test_a_task_point_lands_where_the_virtual_camera_projects_it():
    X_TaskVirtual = camera_look_at(EYE, VIEW.target).GetAsMatrix4()
    K128 = VIEW.intrinsics(128)
    for p in ([0.0, 0.0, 0.03], [0.04, -0.05, 0.03], [-0.05, 0.05, 0.03], [-0.06, 0.0, 0.18]):
        image = np.zeros((480, 640), np.uint8)
        u, v = np.round(_project(K, X_TaskReal, p)).astype(int)
        image[v - 3:v + 4, u - 3:u + 4] = 255  # a 7x7 px dot in the real frame
        out = policy_view_image(image, K, X_TaskReal, VIEW).astype(float)
        rows, cols = np.indices(out.shape)
        centroid = np.array([(cols * out).sum(), (rows * out).sum()]) / out.sum()
        expected = _project(K128, X_TaskVirtual, p) + (np.array([u, v]) - _project(K, X_TaskReal, p)) * \
            (K128[0, 0] / K[0, 0])  # the dot's own rounding, scaled to the policy view
        np.testing.assert_allclose(centroid, expected, atol=0.35)


def test_the_warp_matches_rendering_the_policy_camera_directly():
    rng = np.random.default_rng(0)
    p = np.c_[rng.uniform(-0.3, 0.3, (300000, 2)), np.zeros(300000)].astype(np.float32)
    rgb = np.c_[p[:, 0] * 400 + 128, p[:, 1] * 400 + 128, (np.sin(60 * p[:, 0]) > 0) * 150 + 50]
    scene = nv.PointScene(p, rgb.clip(0, 255).astype(np.uint8), np.full(len(p), 0.0015, np.float32))
    full, _ = nv.render(scene, K, X_TaskReal, (480, 640))
    warped = policy_view_image(full, K, X_TaskReal, VIEW)
    direct = nv.render_view(scene, K, X_TaskReal, (480, 640), policy_view=VIEW)
    assert warped.shape == direct.shape == (128, 128, 3)
    assert np.abs(warped.astype(float) - direct.astype(float)).mean() < 2.0  # 0.8; a 1 cm other target: 10.7
    # and it is not the centre crop: the policy view is twice as close (27 vs 51 degrees)
    assert np.abs(warped.astype(float) - nv.render_view(scene, K, X_TaskReal, (480, 640)).astype(float)).mean() > 10


def test_the_pipelines_robot_camera_is_the_policy_view():
    from tia_drake.evaluation.end_to_end import PipelineRequest, deployment_scenario

    (camera,) = deployment_scenario(PipelineRequest("hammer", "unused")).cameras
    assert camera.target == [0.0, 0.0, 0.1] and camera.fov_y == 27.0  # the hammer's policy view
    from pydrake.systems.sensors import CameraInfo

    robot = CameraInfo(width=camera.width, height=camera.height, fov_y=np.radians(camera.fov_y)).intrinsic_matrix()
    np.testing.assert_allclose(VIEW.intrinsics(camera.width), robot, atol=1e-9)  # a dataset pixel is a robot pixel
    (crop,) = deployment_scenario(PipelineRequest("hammer", "unused", policy_view="centre")).cameras
    assert crop.fov_y == 51.0 and crop.target == [-0.05, 0.0, 0.05]


def test_bad_policy_views_are_clear_errors():
    from tia_drake.evaluation.end_to_end import PipelineRequest
    from tia_drake.evaluation.evaluate import EvaluationError

    with pytest.raises(ValueError, match="field of view"):
        PolicyView((0.0, 0.0, 0.1), 200.0)
    with pytest.raises(EvaluationError, match="--policy-view.*three numbers"):
        PipelineRequest("hammer", "unused", policy_view=((0.0, 0.1), 30.0))
    with pytest.raises(EvaluationError, match="--policy-view.*centre"):
        PipelineRequest("hammer", "unused", policy_view="center")


def test_the_robot_camera_renders_as_soft_as_the_policy_view_cut_from_the_tripods_frame():
    """The dataset's policy view is resampled from ~242 of the tripod's 640x480 pixels; a robot camera rendered
    straight at 128 px is sharper (the hammer policy struck ~20 mm further from the nail on such images).
    Rendered at `supersample` 2 and area-resized, it matches the cut image more closely."""
    import dataclasses

    from pydrake.systems.sensors import CameraInfo

    from tia_drake.evaluation.end_to_end import DEFAULT_CAMERA, PipelineRequest, demo_supersample, deployment_scenario
    from tia_drake.frames import camera_look_at
    from tia_drake.perception.policy_view import policy_view_image
    from tia_drake.scenario import replace
    from tia_drake.simulate import run_scenario

    assert demo_supersample(27.0, 128) == 2 and demo_supersample(51.0, 128) == 4  # 242 and 480 tripod px per 128
    scenario = replace(deployment_scenario(PipelineRequest("hammer", "unused")), duration=1e-3)
    scenario.meshcat.enabled = False
    (camera,) = scenario.cameras
    assert camera.supersample == 2
    eye, target = DEFAULT_CAMERA
    tripod = dataclasses.replace(camera, name="tripod", target=list(target), width=640, height=480, fov_y=51.0,
                                 supersample=1)
    plain = dataclasses.replace(camera, name="plain", supersample=1)

    def images(cameras):
        run = run_scenario(replace(scenario, cameras=cameras), record=False)
        return [np.array(run.station.diagram.GetOutputPort(f"{c.name}_rgb").Eval(run.context)) for c in cameras]

    soft, sharp, frame = images([camera, plain, tripod])
    K = CameraInfo(width=640, height=480, fov_y=np.radians(51.0)).intrinsic_matrix()
    cut = policy_view_image(frame, K, camera_look_at(list(eye), list(target)).GetAsMatrix4(),
                            PipelineRequest("hammer", "unused").view())
    assert soft.shape == sharp.shape == cut.shape == (128, 128, 3)
    # pixels off by more than 30 grey levels (summed over RGB): the edges; the rest differs by the ~4 levels of
    # shading that the renderer's camera-fixed light gives a camera looking elsewhere (the tripod's target)
    soft_edges, sharp_edges = ((np.abs(im.astype(int) - cut.astype(int)).sum(axis=-1) > 30).sum()
                               for im in (soft, sharp))
    assert soft_edges < 0.5 * sharp_edges, (soft_edges, sharp_edges)  # 296 against 839
