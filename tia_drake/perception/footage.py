"""A recording's videos as perception's frames: on one timeline at the working rate, undistorted, at working size.

Perception's stages (task frame, hand masks, tool tracking, dataset) take per view [T, H, W, 3] frames of a
pinhole camera, frame t of every view showing the same instant. A real rig gives neither: each view has its
own lens, size, frame rate and start. Here view v's video frame j is at time start_v + j / rate_v on view0's
clock; the working frames are at times t_k = t_0 + k / RATE through the span every view covers, and each view's
working frame is its video frame nearest t_k (within half of its frame period), undistorted to the pinhole
camera with the same K, then area-resized to fit WORK_SIZE (K scaled with it). `tia collect`'s own 640x480,
10 Hz, synchronised pinhole recordings pass through unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from tia_drake.perception.episode import RecordedEpisode
from tia_drake.perception.task_frame import PerceptionError, read_video
from tia_drake.recording.lens import distorted, undistort
from tia_drake.recording.sync import motion_energy, start_offset

RATE = 10.0  # Hz: the working frames' (the datasets' step, the policies' replanning)
WORK_SIZE = (640, 480)  # the largest frame perception works at (the segmenter's and tracker's scale)
SYNC_MODES = ("cameras", "auto")  # or a number: view1's start in seconds


@dataclass(frozen=True)
class Footage:
    frames: list[np.ndarray]  # per view [T, h, w, 3] uint8
    Ks: list[np.ndarray]  # per view, the pinhole camera of those frames
    times_s: np.ndarray  # [T] on view0's clock
    source: np.ndarray  # [V, T] the video frame each working frame is
    starts_s: np.ndarray  # [V] each video's first frame on view0's clock
    # per view [T, H, W] grey, the same instants as recorded (lens and size), where they differ from `frames`: the
    # board is found in them (task_frame.py takes the lens), since a far board's squares shrink below what the
    # detector reads when the frame is resized to the working size
    recorded: list[np.ndarray | None] | None = None


def work_camera(K: np.ndarray, width: int, height: int) -> tuple[np.ndarray, tuple[int, int]]:
    """(K, (w, h)) of a frame area-resized to fit WORK_SIZE (unchanged where it fits): pixel centres map as
    u' = s (u + 0.5) - 0.5."""
    s = min(1.0, WORK_SIZE[0] / width, WORK_SIZE[1] / height)
    if s == 1.0:
        return np.asarray(K, float), (width, height)
    size = (int(round(width * s)), int(round(height * s)))
    sx, sy = size[0] / width, size[1] / height
    K = np.asarray(K, float).copy()
    K[0, :] *= sx
    K[1, :] *= sy
    K[0, 2] += 0.5 * sx - 0.5
    K[1, 2] += 0.5 * sy - 0.5
    return K, size


def prepared(image: np.ndarray, K: np.ndarray, distortion, labels: bool = False) -> np.ndarray:
    """One video frame (or a label or mask image of it) as perception's: undistorted, resized to fit WORK_SIZE."""
    if distorted(distortion):
        image = undistort(image, K, distortion, labels=labels)
    _, size = work_camera(K, image.shape[1], image.shape[0])
    if size != (image.shape[1], image.shape[0]):
        image = cv2.resize(image, size, interpolation=cv2.INTER_NEAREST if labels else cv2.INTER_AREA)
    return image


def starts(episode: RecordedEpisode, sync: str | float = "cameras") -> np.ndarray:
    """[V] each view's start on view0's clock: cameras.json's ("cameras"; 0 where it gives none, and then the
    videos must last equally long), the motion's ("auto", recording/sync.py), `sync` seconds for view1, or the
    starts themselves (an array, as an earlier call found them)."""
    views = episode.views
    if isinstance(sync, np.ndarray):
        return sync.astype(float)
    if sync == "auto":
        energy0 = motion_energy(views[0].video)
        return np.array([0.0] + [start_offset(energy0, views[0].frame_rate_hz, motion_energy(v.video),
                                              v.frame_rate_hz)[0] for v in views[1:]])
    if sync != "cameras":
        try:
            offset = float(sync)
        except ValueError:
            raise PerceptionError(f"--sync {sync!r}: expected {', '.join(SYNC_MODES)} or view1's start in seconds "
                                  "on view0's clock") from None
        if not np.isfinite(offset):
            raise PerceptionError(f"--sync {sync}: expected a finite number of seconds")
        return np.array([0.0, offset] + [0.0] * (len(views) - 2))
    given = [v.start_s for v in views]
    if all(g is None for g in given[1:]):
        lengths = [v.frames / v.frame_rate_hz for v in views]
        if max(lengths) - min(lengths) > 1.5 / min(v.frame_rate_hz for v in views):
            spans = ", ".join(f"{v.name} {s:.2f} s" for v, s in zip(views, lengths))
            raise PerceptionError(f"{episode.folder}: the videos differ in length ({spans}) and cameras.json gives "
                                  "no 'start_s': pass --sync auto or --sync SECONDS")
    return np.array([g or 0.0 for g in given])


def timeline(episode: RecordedEpisode, starts_s: np.ndarray, rate: float = RATE) -> tuple[np.ndarray, np.ndarray]:
    """(times [T], source [V, T]): the working frames' times and each view's video frame at them."""
    views = episode.views
    first = max(starts_s)
    last = min(s + (v.frames - 1) / v.frame_rate_hz for s, v in zip(starts_s, views))
    if last < first:
        raise PerceptionError(f"{episode.folder}: the views do not overlap in time (starts {list(starts_s)} s)")
    times = first + np.arange(int(np.floor((last - first) * rate + 1e-6)) + 1) / rate
    source = np.array([np.clip(np.round((times - s) * v.frame_rate_hz), 0, v.frames - 1).astype(int)
                       for s, v in zip(starts_s, views)])
    return times, source


def footage(episode: RecordedEpisode, sync: str | float = "cameras", rate: float = RATE) -> Footage:
    """The episode's working frames (module docstring)."""
    starts_s = starts(episode, sync)
    times, source = timeline(episode, starts_s, rate)
    frames, Ks, recorded = [], [], []
    for view, wanted in zip(episode.views, source):
        keep, grey = {}, {}
        as_recorded = distorted(view.distortion) or work_camera(view.K, view.width, view.height)[1] != (
            view.width, view.height)
        needed = set(wanted.tolist())
        for j, image in enumerate(read_video(view.video)):
            if j in needed:
                keep[j] = prepared(image, view.K, view.distortion)
                if as_recorded:
                    grey[j] = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
        frames.append(np.stack([keep[j] for j in wanted]))
        recorded.append(np.stack([grey[j] for j in wanted]) if as_recorded else None)
        Ks.append(work_camera(view.K, view.width, view.height)[0])
    return Footage(frames, Ks, times, source, starts_s, recorded)
