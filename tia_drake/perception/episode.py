"""One recorded demonstration as perception sees it: two videos and their intrinsics, checked.

Reads what `tia collect` (or a real rig) writes — ``view*.mp4`` and ``cameras.json`` (image size,
K, distortion; no extrinsics) — and nothing else: ground truth stays out of perception. Every
inconsistency is one clear error naming the file and what was expected.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tia_drake.perception.task_frame import PerceptionError, read_video


@dataclass(frozen=True)
class View:
    name: str
    video: Path
    width: int
    height: int
    K: np.ndarray  # 3x3, OpenCV convention
    distortion: np.ndarray  # OpenCV's 5 coefficients


@dataclass(frozen=True)
class RecordedEpisode:
    folder: Path
    views: list[View]
    frames: int  # per view (all views have the same number)


def _count_frames(view: View) -> int:
    count = 0
    for frame in read_video(view.video):
        if count == 0 and frame.shape[:2] != (view.height, view.width):
            raise PerceptionError(f"{view.video}: frames are {frame.shape[1]}x{frame.shape[0]}, but cameras.json says "
                                  f"{view.width}x{view.height}")
        count += 1
    return count


def open_episode(folder: str | Path) -> RecordedEpisode:
    folder = Path(folder)
    path = folder / "cameras.json"
    try:
        cameras = json.loads(path.read_text())
        views = [View(v["name"], folder / f"{v['name']}.mp4", int(v["width"]), int(v["height"]),
                      np.array(v["K"], float).reshape(3, 3), np.array(v.get("distortion", [0.0] * 5), float))
                 for v in cameras["views"]]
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
    counts = {view.name: _count_frames(view) for view in views}
    if len(set(counts.values())) > 1:
        raise PerceptionError(f"{folder}: the videos differ in length ({counts} frames); expected one frame per "
                              f"instant in every view")
    return RecordedEpisode(folder, views, next(iter(counts.values())))
