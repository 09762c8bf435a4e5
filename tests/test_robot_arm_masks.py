"""The deployment robot's arm pasted into the human frames: the masker's own silhouette, nothing else changed."""

import numpy as np
import pytest
from pydrake.common.yaml import yaml_dump_typed

from tia_drake.evaluation.end_to_end import PipelineRequest, deployment_scenario
from tia_drake.evaluation.robot_arm_masks import LabelReplaySource, out_of_the_way_seed, paste_robot_arm
from tia_drake.frames import pose_to_vector9
from tia_drake.policy.dataset import Episode, ReplayBuffer, write_dataset
from tia_drake.policy.source import Observation
from tia_drake.scenario import replace
from tia_drake.simulate import run_scenario
from tia_drake.tasks import TASKS


def test_the_replay_source_plays_pose_k_at_time_k_dt_and_holds_the_last():
    poses = np.arange(5 * 9, dtype=float).reshape(5, 9)
    source = LabelReplaySource(poses, 0.1, chunk_steps=3)
    chunk, _ = source.plan(Observation(0.3, None, None), None)
    np.testing.assert_allclose(chunk.times, [0.3, 0.4, 0.5, 0.6])
    np.testing.assert_array_equal(chunk.poses, poses[[3, 4, 4, 4]])


def test_the_replay_scene_puts_the_nail_farthest_from_the_strike():
    task = TASKS["hammer"]
    strike = np.array([0.05, -0.05])
    seed = out_of_the_way_seed("hammer", strike)
    distances = [np.linalg.norm(np.array(task.sample(s)["nail_xy"]) - strike) for s in range(200)]
    assert distances[seed] == max(distances) and distances[seed] > 0.12  # the far corner of the +-6 cm square


def test_the_pasted_arm_is_the_deployment_maskers_and_only_it_changes(tmp_path):
    """Round trip: the demonstrator drives the robot for 1.5 s; a dataset of its commanded poses replayed by
    paste_robot_arm blacks out, frame by frame, exactly the pixels the deployment's masker changed."""
    scenario = replace(deployment_scenario(PipelineRequest("hammer", "unused")), duration=1.5)
    scenario.meshcat.enabled = False
    scenario_path = tmp_path / "scenario.yaml"
    scenario_path.write_text(yaml_dump_typed(scenario))
    commanded, arm = [], []

    def record(station, context):
        commanded.append(pose_to_vector9(station.diagram.GetOutputPort("X_TaskTool_commanded").Eval(context)))
        raw = np.array(station.diagram.GetOutputPort("camera0_rgb").Eval(context).data)[..., :3]
        masked = np.array(station.diagram.GetOutputPort("camera0_masked_rgb").Eval(context).data)[..., :3]
        arm.append(np.any(raw != masked, axis=-1))

    run_scenario(scenario, record=False, on_step=record)
    arm = np.stack(arm)
    poses = np.stack(commanded).astype(np.float32)
    images = np.random.default_rng(0).integers(1, 256, (len(poses), 128, 128, 3), dtype=np.uint8)  # any change shows
    write_dataset(tmp_path / "dataset.zarr", [Episode(images, poses, poses)], {"rate_hz": 10.0})
    summary = paste_robot_arm(tmp_path / "dataset.zarr", scenario_path, tmp_path / "robot.zarr", jobs=1)
    pasted = ReplayBuffer(tmp_path / "robot.zarr")
    black = np.all(pasted.image == 0, axis=-1)
    assert arm.sum(axis=(1, 2)).max() > 500  # the arm came into view
    np.testing.assert_array_equal(black, arm)
    assert np.array_equal(pasted.image[~black], images[~black]) and np.array_equal(pasted.action, poses)
    assert summary["episodes"] == 1
    assert summary["arm_pixels_max_fraction"] == pytest.approx(arm.mean(axis=(1, 2)).max(), abs=1e-4)


def test_a_camera_of_another_size_than_the_images_is_one_clear_error(tmp_path):
    scenario_path = tmp_path / "scenario.yaml"
    scenario_path.write_text(yaml_dump_typed(deployment_scenario(PipelineRequest("hammer", "unused"))))
    pose = np.zeros((3, 9), np.float32)
    write_dataset(tmp_path / "d.zarr", [Episode(np.zeros((3, 64, 64, 3), np.uint8), pose, pose)], {"rate_hz": 10.0})
    with pytest.raises(ValueError, match="camera0 is 128x128; the dataset's images are 64x64"):
        paste_robot_arm(tmp_path / "d.zarr", scenario_path, tmp_path / "out.zarr", jobs=1)
    assert not (tmp_path / "out.zarr").exists()
