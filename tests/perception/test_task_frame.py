"""The ChArUco board as rendered in the simulator is found again by the detector at the right pose."""

import logging

import numpy as np
import pytest
from pydrake.geometry import (
    ClippingRange,
    ColorRenderCamera,
    DepthRange,
    DepthRenderCamera,
    MakeRenderEngineVtk,
    RenderCameraCore,
    RenderEngineVtkParams,
)
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.sensors import CameraInfo, RgbdSensor

from tia_drake.frames import camera_look_at, pose_error
from tia_drake.human.station import cv_intrinsics
from tia_drake.perception.task_frame import X_TaskBoard, charuco_board, detect_board
from tia_drake.station import MakeParser

logging.getLogger("drake").setLevel(logging.ERROR)
WIDTH, HEIGHT, FOV_Y = 640, 480, np.radians(51.0)  # about 65 degrees across, like a D415


def _render(X_TaskCamera: RigidTransform) -> tuple[np.ndarray, np.ndarray]:
    """The board (task frame = world) seen from `X_TaskCamera`; returns the RGB image and K."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(MultibodyPlantConfig(time_step=0.0), builder)
    parser = MakeParser(plant)
    parser.AddModels(url="package://tia_drake/scenes/table.sdf")  # where the station has it for X_WTask 0.45
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("table"), RigidTransform([-0.45, 0.0, 0.0]))
    parser.AddModels(url="package://tia_drake/scenes/charuco_board.sdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("charuco_board"))
    plant.Finalize()
    scene_graph.AddRenderer("vtk", MakeRenderEngineVtk(RenderEngineVtkParams()))
    info = CameraInfo(WIDTH, HEIGHT, FOV_Y)
    core = RenderCameraCore("vtk", info, ClippingRange(0.01, 10.0), RigidTransform())
    sensor = builder.AddSystem(RgbdSensor(scene_graph.world_frame_id(), X_TaskCamera, ColorRenderCamera(core),
                                          DepthRenderCamera(core, DepthRange(0.02, 9.0))))
    builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    rgba = sensor.color_image_output_port().Eval(sensor.GetMyContextFromRoot(context)).data
    return np.array(rgba[..., :3]), cv_intrinsics(info)


@pytest.mark.parametrize("eye", [[-0.95, -0.45, 0.55], [-0.40, 0.75, 0.60], [-1.0, 0.3, 0.6]])
def test_the_rendered_board_gives_the_camera_pose_from_one_image(eye):
    # One 640x480 image (one ray per pixel, no supersampling) of the 48 x 36 cm board about a metre away:
    # 30-35 of its 35 corners, 0.09-0.18 px RMS, which PnP turns into 0.26-0.59 mm and 0.019-0.032 degrees.
    cols, rows = charuco_board().getChessboardSize()
    board_centre = X_TaskBoard() @ (np.array([cols, rows, 0.0]) * charuco_board().getSquareLength() / 2)
    X_TaskCamera = camera_look_at(np.array(eye), board_centre + [0.2, 0.0, 0.0])  # the work area beside it
    image, K = _render(X_TaskCamera)
    found = detect_board(image, K)
    assert found.X_TaskCamera is not None and found.corners >= 0.8 * (cols - 1) * (rows - 1)
    assert found.reprojection_rms_px < 0.5
    position_error, angle_error = pose_error(found.X_TaskCamera, X_TaskCamera)
    assert position_error < 1.0e-3 and np.degrees(angle_error) < 0.06


def test_an_image_without_the_board_gets_no_pose():
    image, K = _render(camera_look_at(np.array([0.6, 0.0, 0.5]), np.array([1.0, 0.0, 0.0])))  # looking away
    found = detect_board(image, K)
    assert found.X_TaskCamera is None and found.corners < 6 and np.isnan(found.reprojection_rms_px)


def test_a_recorded_view_is_tracked_frame_by_frame_and_bad_videos_fail_clearly(tmp_path):
    import json

    import cv2

    from tia_drake.human.record import collect
    from tia_drake.perception.task_frame import PerceptionError, track_task_frame

    collect("hammer", 1, tmp_path / "held", seed=2, playback=False, wobble_deg=1.0)  # hand-held: the camera moves
    episode = tmp_path / "held" / "episode_0000"
    views = json.loads((episode / "cameras.json").read_text())["views"]
    truth = np.load(episode / "ground_truth.npz")["X_TaskCamera"]
    for k, view in enumerate(views):
        track = track_task_frame(episode / f"{view['name']}.mp4", np.array(view["K"]))
        assert track.X_TaskCamera.shape == truth[k].shape and track.seen.mean() > 0.5
        errors = [pose_error(RigidTransform(track.X_TaskCamera[j]), RigidTransform(truth[k, j]))[0]
                  for j in np.flatnonzero(track.seen)]
        assert np.median(errors) < 0.01  # per frame, through mp4 compression, while the camera sways
        assert np.all(np.isnan(track.reprojection_rms_px[~track.seen]))
    with pytest.raises(PerceptionError, match="video not found"):
        track_task_frame(tmp_path / "missing.mp4", np.eye(3))
    (tmp_path / "corrupt.mp4").write_bytes(b"\x00\x00\x00\x18ftypmp42" + b"\x13" * 2000)
    with pytest.raises(PerceptionError, match="corrupt|cannot read|not a video"):
        track_task_frame(tmp_path / "corrupt.mp4", np.eye(3))
    blank = cv2.VideoWriter(str(tmp_path / "no_board.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), 10, (640, 480))
    for _ in range(3):
        blank.write(np.full((480, 640, 3), 128, np.uint8))
    blank.release()
    with pytest.raises(PerceptionError, match="not seen in any of its 3 frames"):
        track_task_frame(tmp_path / "no_board.mp4", np.array(views[0]["K"]))


def test_a_hidden_board_keeps_the_pose_only_while_the_camera_stands_still():
    import cv2

    from tia_drake.perception.task_frame import track_frames
    from tia_drake.scene_data import board_corners

    cols, rows = charuco_board().getChessboardSize()
    board_centre = X_TaskBoard() @ (np.array([cols, rows, 0.0]) * charuco_board().getSquareLength() / 2)
    X_TaskCamera = camera_look_at(np.array([-0.95, -0.45, 0.55]), board_centre + [0.2, 0.0, 0.0])
    image, K = _render(X_TaskCamera)
    found = detect_board(image, K)
    assert found.X_TaskCamera is not None
    hidden = image.copy()
    X_CameraTask = X_TaskCamera.inverse().GetAsMatrix4()
    outline = np.array(board_corners()) @ X_CameraTask[:3, :3].T + X_CameraTask[:3, 3]
    outline = (outline @ K.T)[:, :2] / outline[:, 2:3]
    outline = np.round(outline).astype(np.int32)
    cv2.fillConvexPoly(hidden, outline, (200, 170, 140))  # a hand over the whole board and 8 px around it
    cv2.polylines(hidden, [outline], True, (200, 170, 140), thickness=16)
    moved = np.roll(hidden, 3, axis=1)  # the same, the camera turned by 3 px
    track = track_frames([image, hidden, moved], K)
    assert list(track.seen) == [True, False, False]
    assert list(track.carried) == [False, True, False]  # still: carried; moved: left unposed, not guessed
    np.testing.assert_array_equal(track.X_TaskCamera[1], track.X_TaskCamera[0])
    assert np.isnan(track.X_TaskCamera[2]).all()
