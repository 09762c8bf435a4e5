"""A phone-like recording end to end: a webcam lens, 1280x720 at 30 Hz, the second video started 0.3 s late.

The user's path (docs/recording.md): each camera calibrated from its own board video, cameras.json from
`tia calibrate` (not the simulator's truth), then `tia process --sync auto`, graded against the ground truth.
"""

import json

import numpy as np

from tia_drake.cli import main
from tia_drake.human.board_video import write_board_video
from tia_drake.human.record import Rig, collect

DISTORTION = (-0.18, 0.05, 0.0008, -0.0006, 0.0)


def test_a_distorted_30_hz_offset_recording_is_perceived_as_well_as_a_clean_one(tmp_path, capsys):
    demos = tmp_path / "demos"
    rig = Rig(1280, 720, 39.4, 30.0, DISTORTION, 0.3)
    collect("hammer", 1, demos, seed=0, playback=False, rig=rig)
    episode = demos / "episode_0000"
    truth = json.loads((episode / "cameras.json").read_text())
    calibrated = tmp_path / "cameras.json"
    for k, view in enumerate(truth["views"]):
        video = tmp_path / f"board_{view['name']}.mp4"
        write_board_video(video, np.array(view["K"]), view["distortion"], 1280, 720, frames=30, seed=10 + k)
        assert main(["calibrate", str(video), "--out", str(calibrated), "--name", view["name"]]) == 0
    (episode / "cameras.json").write_text(calibrated.read_text())
    out = tmp_path / "hd.zarr"
    assert main(["process", str(demos), "--out", str(out), "--sync", "auto", "--score", "--quiet", "--rate", "10",
                 "--tool-model", str(_models() / "tools" / "hammer")]) == 0
    assert "view1 started +0.3" in capsys.readouterr().out
    (row, _) = json.loads((tmp_path / "hd.zarr.score.json").read_text())
    assert row["sync_error_ms"] < 1000 / 30  # within a frame
    assert row["frames_lost"] == 0 and row["task_frame_mm"] < 1.0
    assert row["tool_mm_median"] < 2.0 and row["tool_deg_median"] < 1.5  # the bar, met on clean video
    assert row["tool_mm_p95"] < 10.0 and row["tool_deg_p95"] < 10.0
    assert row["frames"] == 28  # 0.3 s to 3.03 s at 10 Hz: the span both views cover


def _models():
    from tia_drake import MODELS_DIR

    return MODELS_DIR
