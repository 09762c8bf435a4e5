"""`tia export-lerobot`: the LeRobotDataset holds the zarr's frames, actions and images exactly.

The reader here follows LeRobot's v3.0 layout as its loader does (info.json's path templates, each episode's
rows and its span of the one video by timestamp), with pyarrow and PyAV, so the test runs without lerobot;
tests/recording/check_with_lerobot.py does the same comparison through lerobot's own LeRobotDataset.
"""

import json

import av
import numpy as np
import pyarrow.parquet as pq
import pytest

from tia_drake.cli import main
from tia_drake.policy.dataset import Episode, ReplayBuffer, write_dataset


@pytest.fixture
def buffer(tmp_path):
    rng = np.random.default_rng(5)
    episodes = []
    for length in (7, 12, 5):
        image = rng.integers(0, 256, (length, 128, 128, 3), dtype=np.uint8)
        image[:, :64] //= 4  # structure as well as noise
        episodes.append(Episode(image, rng.normal(size=(length, 9)).astype(np.float32),
                                rng.normal(size=(length, 9)).astype(np.float32), rng.uniform(size=length)))
    path = tmp_path / "hammer.zarr"
    sources = [{"episode": f"episode_000{k}", "view": "view0", "first_frame": 0, "synthetic": False} for k in range(3)]
    write_dataset(path, episodes, {"task": "hammer", "rate_hz": 10.0, "episodes": sources, "source": "test"})
    return path


def _frames(video, timestamps, fps):
    """The decoded RGB frames at `timestamps` (seconds), each the frame whose pts is nearest."""
    with av.open(str(video)) as container:
        decoded = {round(float(f.pts * f.time_base) * fps): f.to_ndarray(format="rgb24")
                   for f in container.decode(video=0)}
    return np.stack([decoded[round(t * fps)] for t in timestamps])


def test_an_export_loads_back_frame_for_frame(buffer, tmp_path, capsys):
    out = tmp_path / "lerobot"
    assert main(["export-lerobot", str(buffer), "--out", str(out)]) == 0
    assert "3 episodes, 24 frames at 10 fps" in capsys.readouterr().out
    info = json.loads((out / "meta" / "info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["total_frames"] == 24 and info["fps"] == 10.0
    assert "task frame" in info["tia_drake"]["convention"] and info["features"]["action"]["names"][0] == "x"
    zarr_buffer = ReplayBuffer(buffer)
    data = pq.read_table(out / info["data_path"].format(chunk_index=0, file_index=0)).to_pydict()
    episodes = pq.read_table(out / "meta" / "episodes" / "chunk-000" / "file-000.parquet").to_pydict()
    tasks = pq.read_table(out / "meta" / "tasks.parquet")  # pandas (LeRobot's reader) takes the index from this
    assert json.loads(tasks.schema.metadata[b"pandas"])["index_columns"] == ["__index_level_0__"]
    assert tasks.column("__index_level_0__").to_pylist() == ["hammer"] and tasks.column("task_index").to_pylist() == [0]
    video = out / info["video_path"].format(video_key="observation.image", chunk_index=0, file_index=0)
    for e, rows in enumerate(zarr_buffer.episode_slices()):
        a, b = episodes["dataset_from_index"][e], episodes["dataset_to_index"][e]
        assert (a, b) == (rows.start, rows.stop) and episodes["length"][e] == b - a
        assert json.loads(episodes["tia_source"][e])["episode"] == f"episode_000{e}"
        assert data["episode_index"][a:b] == [e] * (b - a) and data["frame_index"][a:b] == list(range(b - a))
        np.testing.assert_array_equal(np.array(data["action"][a:b], np.float32), zarr_buffer.action[rows])
        np.testing.assert_array_equal(np.array(data["observation.state"][a:b], np.float32), zarr_buffer.tool_pose[rows])
        np.testing.assert_array_equal(np.array(data["observation.tool_fit_iou"][a:b], np.float32),
                                      zarr_buffer.fit_iou[rows])
        stamps = [episodes["videos/observation.image/from_timestamp"][e] + t for t in data["timestamp"][a:b]]
        np.testing.assert_array_equal(_frames(video, stamps, info["fps"]), zarr_buffer.image[rows])
    stats = json.loads((out / "meta" / "stats.json").read_text())
    np.testing.assert_allclose(stats["action"]["mean"], zarr_buffer.action.mean(axis=0), rtol=1e-5, atol=1e-6)
    assert np.array(stats["observation.image"]["mean"]).shape == (3, 1, 1)


def test_an_export_never_overwrites_a_dataset(buffer, tmp_path, capsys):
    out = tmp_path / "lerobot"
    assert main(["export-lerobot", str(buffer), "--out", str(out)]) == 0
    before = (out / "meta" / "info.json").read_bytes()
    capsys.readouterr()
    assert main(["export-lerobot", str(buffer), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "already holds a LeRobotDataset" in err
    assert (out / "meta" / "info.json").read_bytes() == before
    assert main(["export-lerobot", str(tmp_path / "missing.zarr"), "--out", str(tmp_path / "x")]) == 2
    assert "dataset not found" in capsys.readouterr().err
