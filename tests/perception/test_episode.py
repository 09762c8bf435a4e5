"""A recorded episode opens as perception's input, and every inconsistency is one clear error."""

import json
import shutil

import cv2
import numpy as np
import pytest

from tia_drake.human.record import Rig, collect
from tia_drake.perception.episode import frame_rates, open_episode
from tia_drake.perception.footage import starts
from tia_drake.perception.task_frame import PerceptionError


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    out = tmp_path_factory.mktemp("demos") / "soccer"
    collect("soccer", 1, out, seed=1, playback=False, rig=Rig())  # 10 Hz: a third of soccer's own 30 Hz frames
    return out / "episode_0000"


def _copy(recorded, tmp_path):
    folder = tmp_path / "episode"
    shutil.copytree(recorded, folder)
    return folder


def test_a_recorded_episode_opens_with_both_views(recorded):
    episode = open_episode(recorded)
    meta = json.loads((recorded / "meta.json").read_text())
    assert [v.name for v in episode.views] == ["view0", "view1"] and episode.frames == meta["frames"]
    assert episode.views[0].K.shape == (3, 3) and episode.views[0].width == 640


def test_the_working_frame_rate_is_the_recordings_own(recorded, tmp_path):
    """`tia process` without --rate works on every recorded frame; recordings at two rates need --rate."""
    from tia_drake.perception.pipeline import recorded_rate

    assert frame_rates(recorded) == [10.0, 10.0] and recorded_rate([recorded]) == 10.0
    fast = _copy(recorded, tmp_path / "fast")
    cameras = json.loads((fast / "cameras.json").read_text())
    for view in cameras["views"]:
        view["frame_rate_hz"] = 30.0  # a phone's own clock, as real recordings give it
    (fast / "cameras.json").write_text(json.dumps(cameras))
    assert frame_rates(fast) == [30.0, 30.0] and recorded_rate([fast]) == 30.0
    with pytest.raises(PerceptionError, match="recordings at 10, 30 frames per second; pass --rate HZ"):
        recorded_rate([recorded, fast])


def test_inconsistent_recordings_fail_in_one_line(recorded, tmp_path):
    folder = _copy(recorded, tmp_path)
    cameras = json.loads((folder / "cameras.json").read_text())
    cameras["views"][1]["width"] = 800
    (folder / "cameras.json").write_text(json.dumps(cameras))
    with pytest.raises(PerceptionError, match="frames are 640x480, but cameras.json says 800x480"):
        open_episode(folder)
    (folder / "cameras.json").write_text("{not json")
    with pytest.raises(PerceptionError, match="cameras.json: malformed"):
        open_episode(folder)
    (folder / "cameras.json").unlink()
    with pytest.raises(PerceptionError, match="cameras.json: not found"):
        open_episode(folder)
    folder = _copy(recorded, tmp_path / "short")
    short = cv2.VideoWriter(str(folder / "view1.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), 10, (640, 480))
    for _ in range(3):
        short.write(np.zeros((480, 640, 3), np.uint8))
    short.release()
    with pytest.raises(PerceptionError, match="videos differ in length .* pass --sync auto"):
        starts(open_episode(folder))  # two phones started by hand: their start must come from somewhere
    (folder / "view1.mp4").write_bytes((folder / "view0.mp4").read_bytes()[:300])  # truncated
    with pytest.raises(PerceptionError, match="view1.mp4: (no frames|not a video)"):
        open_episode(folder)
    (folder / "view1.mp4").unlink()
    with pytest.raises(PerceptionError, match="view1.mp4: video not found"):
        open_episode(folder)


def test_a_recording_replaced_in_the_same_folder_is_perceived_again(recorded, tmp_path):
    """The per-episode cache holds for the recording it was made from, not for whatever later lies in the
    folder: demos recorded again (other cameras, other seeds) must not reuse stale tool poses."""
    from tia_drake.perception.pipeline import EpisodePerception, _plans, load, save

    demos = tmp_path / "demos"
    folder = demos / "episode_0000"
    shutil.copytree(recorded, folder)
    (_, _, path, settings), = _plans([folder], tmp_path / "cache", None, "colour")
    T = json.loads((folder / "meta.json").read_text())["frames"]
    result = EpisodePerception(folder, np.zeros((2, T, 4, 4)), np.zeros((2, T)), np.zeros((2, T, 4, 6), bool),
                               np.zeros((T, 4, 4)), np.zeros(T, int), np.ones(T))
    save(result, path, settings)
    assert load(path, folder, _plans([folder], tmp_path / "cache", None, "colour")[0][3]) is not None
    with open(folder / "view1.mp4", "ab") as video:  # the same folder, another recording
        video.write(b"\0")
    again = _plans([folder], tmp_path / "cache", None, "colour")[0][3]
    assert again != settings and load(path, folder, again) is None
