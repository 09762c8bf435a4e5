"""The score report against a recording's ground truth, on a synthetic result with known errors."""

import json

import numpy as np
import pytest

from tia_drake.perception.pipeline import EpisodePerception
from tia_drake.perception.score import auc, score
from tia_drake.perception.tool_tracking import LOST, TRACKED


def test_known_offsets_come_out_in_the_table(tmp_path):
    folder = tmp_path / "episode_0000"
    folder.mkdir()
    (folder / "meta.json").write_text(json.dumps({"tool": "spoon"}))
    T, h, w = 5, 8, 8
    camera = np.stack([np.stack([np.eye(4)] * T)] * 2)
    camera[:, :, 2, 3] = -1.0  # a metre above the task origin
    tool = np.stack([np.eye(4)] * T)
    hand = np.zeros((2, T, h, w), bool)
    hand[:, :, :4] = True
    np.savez(folder / "ground_truth.npz", X_TaskCamera=camera, X_TaskTool=tool, hand_mask=hand)
    est_camera = camera.copy()
    est_camera[:, :, 0, 3] += 0.001  # the camera 1 mm off, and turned 0.1 deg about its x axis
    theta = np.radians(0.1)
    est_camera[:, :, 1:3, 1:3] = [[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]]
    est_tool = tool.copy()
    est_tool[:, 0, 3] += 0.002  # 2 mm off
    status = np.full(T, TRACKED)
    status[4], est_tool[4] = LOST, np.nan
    est_hand = hand.copy()
    est_hand[:, :, 4] = True  # 5 rows found where 4 are: IoU 0.8
    result = EpisodePerception(folder, est_camera, np.zeros((2, T)), est_hand, est_tool, status, np.ones(T))
    table = score([result], None, tmp_path / "out.zarr")
    rows = json.loads((tmp_path / "out.zarr.score.json").read_text())
    # the task origin, a metre in front of the camera, moves by 1 mm across and 2 sin(0.05 deg) m sideways
    assert rows[0]["task_frame_mm"] == pytest.approx(1000 * np.hypot(0.001, 2 * np.sin(theta / 2)))
    assert rows[0]["task_frame_deg"] == pytest.approx(0.1) and rows[0]["camera_mm"] == pytest.approx(1.0)
    assert rows[0]["tool_mm_median"] == pytest.approx(2.0) and rows[0]["tool_deg_median"] == pytest.approx(0.0)
    assert rows[0]["tool_centre_mm_median"] == pytest.approx(2.0)  # shifted, not turned: the centre moves as much
    assert rows[0]["hand_iou_median"] == pytest.approx(0.8) and rows[0]["frames_lost"] == 1
    assert rows[0]["add_s_auc"] == pytest.approx(0.8 * auc(np.array([0.002])), abs=0.01)  # 4 of 5 frames at 2 mm
    assert "| episode_0000 | 5 | 2.01 | 0.100 | 1.00 |" in table and (tmp_path / "out.zarr.score.md").is_file()


def test_auc_is_one_for_perfect_and_zero_for_all_missed():
    assert auc(np.zeros(10)) == pytest.approx(1.0)
    assert auc(np.full(10, np.inf)) == 0.0
    assert auc(np.full(4, 0.05)) == pytest.approx(0.5, abs=0.01)


def test_a_turn_about_the_mesh_centre_moves_the_origin_but_not_the_centre(tmp_path):
    """The tool frame's origin can lie far from the mesh (a scan's at its handle's end): a turn about the mesh's
    centre moves the origin by the turn times that distance, the centre not at all."""
    from scipy.spatial.transform import Rotation

    from tia_drake import MODELS_DIR
    from tia_drake.perception.silhouette import MeshModel
    from tia_drake.perception.tool_model import load_tool_mesh

    folder = tmp_path / "episode_0000"
    folder.mkdir()
    (folder / "meta.json").write_text(json.dumps({"tool": "spoon"}))
    T = 3
    camera = np.stack([np.stack([np.eye(4)] * T)] * 2)
    camera[:, :, 2, 3] = -1.0
    tool = np.stack([np.eye(4)] * T)
    np.savez(folder / "ground_truth.npz", X_TaskCamera=camera, X_TaskTool=tool, hand_mask=np.zeros((2, T, 4, 4), bool))
    c = MeshModel.from_trimesh(load_tool_mesh(MODELS_DIR / "tools" / "spoon")).centroid
    turn = np.eye(4)
    turn[:3, :3] = Rotation.from_rotvec(np.radians(2.0) * np.array([0.0, 0.0, 1.0])).as_matrix()
    turn[:3, 3] = c - turn[:3, :3] @ c  # 2 deg about the vertical through the mesh's centre
    result = EpisodePerception(folder, camera, np.zeros((2, T)), np.zeros((2, T, 4, 4), bool),
                               np.stack([turn] * T), np.full(T, TRACKED), np.ones(T))
    score([result], None, tmp_path / "out.zarr")
    row = json.loads((tmp_path / "out.zarr.score.json").read_text())[0]
    assert row["tool_deg_median"] == pytest.approx(2.0, abs=1e-6)
    assert row["tool_mm_median"] == pytest.approx(1000 * 2 * np.sin(np.radians(1.0)) * np.linalg.norm(c[:2]), rel=1e-6)
    assert row["tool_centre_mm_median"] == pytest.approx(0.0, abs=1e-9)


def test_an_episode_lost_in_every_frame_scores_nan_without_warnings():
    import warnings

    from tia_drake.perception.score import _summary

    cam = np.array([[0.001, 0.02, 0.0003], [0.002, 0.03, np.nan]])
    mixed = np.array([[0.004, 1.0, 0.005], [np.nan, np.nan, np.nan], [0.002, 3.0, 0.001]])
    lost = np.full((3, 3), np.nan)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        row = _summary(cam, mixed, np.array([0.01, np.inf, 0.02]), np.array([0.9, 0.8]))
        gone = _summary(cam, lost, np.full(3, np.inf), np.array([0.0, 0.0]))
    assert row["tool_mm_median"] == pytest.approx(np.nanmedian(mixed[:, 0]) * 1000)
    assert row["tool_deg_p95"] == pytest.approx(np.nanpercentile(mixed[:, 1], 95))
    assert row["task_frame_mm"] == pytest.approx(0.3)
    assert np.isnan(gone["tool_mm_median"]) and np.isnan(gone["tool_deg_p95"]) and gone["add_s_auc"] == 0.0
