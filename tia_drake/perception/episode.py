"""One recorded demonstration as perception sees it: two videos and their intrinsics, checked.

Reads what `tia collect` (or a real rig, docs/recording.md) writes — ``view*.mp4`` and ``cameras.json`` (image
size, K, distortion, and optionally a view's frame rate and its start on view0's clock; no extrinsics) — and
nothing else: ground truth stays out of perception. Every inconsistency is one clear error naming the file and
what was expected. The views may differ in size, rate and length; footage.py brings them to one timeline.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numpy as np

from tia_drake.perception.task_frame import PerceptionError, read_video
from tia_drake.recording.lens import LensError, check_distortion


@dataclass(frozen=True)
class View:
    name: str
    video: Path
    width: int
    height: int
    K: np.ndarray  # 3x3, OpenCV convention
    distortion: np.ndarray  # OpenCV's coefficients (4, 5, 8, 12 or 14)
    frames: int = 0  # in the video
    frame_rate_hz: float = 10.0  # cameras.json's, else the video's own
    start_s: float | None = None  # its first frame on view0's clock, where cameras.json says (else unknown)


@dataclass(frozen=True)
class RecordedEpisode:
    folder: Path
    views: list[View]
    frames: int  # of view0


def _count_frames(view: View) -> int:
    """The view's video's frames, the first one's size checked; the rest only grabbed (not converted to colour,
    6x cheaper than reading them)."""
    frames = read_video(view.video)  # a missing, unreadable or empty video fails here, in its own words
    frame = next(frames)
    frames.close()
    if frame.shape[:2] != (view.height, view.width):
        raise PerceptionError(f"{view.video}: frames are {frame.shape[1]}x{frame.shape[0]}, but cameras.json says "
                              f"{view.width}x{view.height}")
    video, count = cv2.VideoCapture(str(view.video)), 0
    while video.grab():
        count += 1
    video.release()
    return count


def _rate(view: View) -> float:
    """The view's frame rate: cameras.json's, else its video container's."""
    if view.frame_rate_hz:
        return view.frame_rate_hz
    video = cv2.VideoCapture(str(view.video))
    rate = float(video.get(cv2.CAP_PROP_FPS))
    video.release()
    return rate


def _view(folder: Path, v: dict) -> View:
    start = v.get("start_s")
    rate = v.get("frame_rate_hz")
    return View(v["name"], folder / f"{v['name']}.mp4", int(v["width"]), int(v["height"]),
                np.array(v["K"], float).reshape(3, 3),
                check_distortion(v.get("distortion", [0.0] * 5), f"{folder / 'cameras.json'} view {v['name']!r}"),
                0, 0.0 if rate is None else float(rate), None if start is None else float(start))


def frame_rates(folder: str | Path) -> list[float]:
    """Each view's frame rate (cameras.json's, else its video container's), without decoding the videos."""
    return [_rate(view) for view in _views(Path(folder))]


def open_episode(folder: str | Path) -> RecordedEpisode:
    folder = Path(folder)
    views = _views(folder)
    for k, view in enumerate(views):
        count, rate = _count_frames(view), _rate(view)
        if not (np.isfinite(rate) and 0.5 <= rate <= 1000.0):
            raise PerceptionError(f"{view.video}: frame rate {rate} Hz; expected 0.5-1000 (give the view's "
                                  f"'frame_rate_hz' in cameras.json)")
        if not all(np.isfinite(view.K.ravel())) or view.K[0, 0] <= 0 or view.K[1, 1] <= 0:
            raise PerceptionError(f"{folder / 'cameras.json'}: view {view.name!r} K {view.K.tolist()} is not a "
                                  "camera matrix")
        views[k] = replace(view, frames=count, frame_rate_hz=rate)
    return RecordedEpisode(folder, views, views[0].frames)


def _views(folder: Path) -> list[View]:
    """cameras.json's views, each with a video file (not opened yet)."""
    path = folder / "cameras.json"
    try:
        cameras = json.loads(path.read_text())
        views = [_view(folder, v) for v in cameras["views"]]
    except LensError:
        raise
    except FileNotFoundError:
        raise PerceptionError(f"{path}: not found (expected the views' image sizes and intrinsics)") from None
    except (ValueError, KeyError, TypeError) as e:
        expected = "{'views': [{name, width, height, K, distortion}, ...]}"
        raise PerceptionError(f"{path}: malformed ({e}); expected {expected}") from None
    if len(views) < 2:
        raise PerceptionError(f"{path}: {len(views)} view(s); two-view reconstruction needs two")
    for view in views:
        if not view.video.is_file():
            raise PerceptionError(f"{view.video}: video not found (cameras.json names view {view.name!r})")
    return views
