"""The views' timeline: the start offset from the motion, the working camera after resizing, the frame choice."""

import cv2
import numpy as np
import pytest

from tia_drake.perception.episode import RecordedEpisode, View
from tia_drake.perception.footage import timeline, work_camera
from tia_drake.recording.sync import start_offset


def _motion(times: np.ndarray, seed: int = 0) -> np.ndarray:
    """A person's motion energy at `times`: a few bursts of different heights and widths."""
    rng = np.random.default_rng(seed)
    out = np.full(len(times), 0.2)
    for centre, height, width in zip(rng.uniform(0.5, 3.5, 5), rng.uniform(1, 6, 5), rng.uniform(0.05, 0.3, 5)):
        out += height * np.exp(-0.5 * ((times - centre) / width) ** 2)
    return out


@pytest.mark.parametrize("rate0, rate1, offset", [(30.0, 30.0, 0.3), (30.0, 25.0, -0.47), (10.0, 10.0, 0.0)])
def test_the_second_views_start_comes_from_the_shared_motion(rate0, rate1, offset):
    rng = np.random.default_rng(1)
    e0 = _motion((np.arange(4.0 * rate0) - 0.5) / rate0)
    # view1 starts `offset` s later on view0's clock: its frame j shows time offset + j / rate1
    frames1 = np.arange(int(3.5 * rate1))
    e1 = _motion(offset + (frames1 - 0.5) / rate1) * 1.7 + rng.normal(0, 0.05, len(frames1))
    found, correlation = start_offset(e0, rate0, e1, rate1)
    assert abs(found - offset) < 0.5 / max(rate0, rate1) and correlation > 0.9


def test_the_working_camera_follows_the_area_resize():
    """A bright square's centroid after cv2.INTER_AREA lands where the scaled K puts its centre."""
    K = np.array([[1000.0, 0.0, 641.3], [0.0, 1000.0, 357.8], [0.0, 0.0, 1.0]])
    K_work, size = work_camera(K, 1280, 720)
    assert size == (640, 360)
    image = np.zeros((720, 1280), np.float32)
    image[301:311, 500:510] = 1.0  # pixel centres 500..509, 301..310: centre (504.5, 305.5)
    small = cv2.resize(image, size, interpolation=cv2.INTER_AREA)
    ys, xs = np.nonzero(small)
    centroid = np.array([(small[ys, xs] * xs).sum(), (small[ys, xs] * ys).sum()]) / small[ys, xs].sum()
    ray = np.linalg.solve(K, [504.5, 305.5, 1.0])
    np.testing.assert_allclose((K_work @ ray)[:2], centroid, atol=1e-4)
    assert work_camera(K[:], 640, 480)[1] == (640, 480)


def test_each_working_frame_is_the_nearest_video_frame_of_its_instant(tmp_path):
    views = [View("view0", tmp_path / "view0.mp4", 1280, 720, np.eye(3), np.zeros(5), 92, 30.0),
             View("view1", tmp_path / "view1.mp4", 1280, 720, np.eye(3), np.zeros(5), 83, 30.0)]
    times, source = timeline(RecordedEpisode(tmp_path, views, 92), np.array([0.0, 0.3]), rate=10.0)
    assert times[0] == pytest.approx(0.3) and times[-1] <= 91 / 30.0 + 1e-9
    np.testing.assert_array_equal(source[0], np.round(times * 30).astype(int))
    np.testing.assert_array_equal(source[1], source[0] - 9)  # 0.3 s later: 9 frames at 30 Hz
