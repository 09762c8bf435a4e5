"""The tool tracker alone on recorded episodes: error against ground truth, global searches and seconds.

The task frame and the hand masks of each episode are cached in --cache (per segmenter), so tracker
variants can be compared on the same inputs; TrackerConfig fields are set with --config '{"sweep_gain": 0}'.
Prints one line per episode and the errors pooled over every frame (median and 95th percentile).

    python benchmarks/tracker_accuracy.py demos/hammer --episodes 8 [--config JSON] [--segmenter DIR]
"""

import argparse
import json
import time
from pathlib import Path

import numpy as np

from tia_drake.perception.episode import open_episode
from tia_drake.perception.pipeline import (
    SEGMENTER,
    episode_folders,
    hand_masks,
    make_segmenter,
    read_frames,
    tool_source,
)
from tia_drake.perception.poses import pose_error
from tia_drake.perception.segmentation import Appearance
from tia_drake.perception.task_frame import track_frames
from tia_drake.perception.tool_model import load_tool_model
from tia_drake.perception.tool_tracking import LOST, ToolTracker, TrackerConfig


def inputs(folder: Path, segmenter: str, cache: Path):
    """(episode, frames, X_TaskCamera [V, T, 4, 4], hand masks per view), the last two cached."""
    episode = open_episode(folder)
    frames = read_frames(episode)
    path = cache / f"{folder.parent.name}_{folder.name}_{Path(segmenter).name}.npz"
    if path.exists():
        with np.load(path) as saved:
            return episode, frames, saved["X"], list(saved["hands"])
    X = np.stack([track_frames(f, v.K, v.distortion).X_TaskCamera for f, v in zip(frames, episode.views)])
    found = make_segmenter(segmenter, Appearance.from_meta(folder / "meta.json"))
    hands = [hand_masks(found, f) for f in frames]
    cache.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, X=X, hands=np.stack(hands))
    return episode, frames, X, hands


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("demos")
    parser.add_argument("--episodes", type=int, default=8)
    parser.add_argument("--config", default="{}", help="TrackerConfig fields as JSON")
    parser.add_argument("--segmenter", default=str(SEGMENTER))
    parser.add_argument("--cache", type=Path, default=Path("runs/tracker_cache"))
    args = parser.parse_args()
    config = TrackerConfig(**json.loads(args.config))
    errors, searches, seconds, lost, relocations = [], 0, 0.0, 0, 0
    for folder in episode_folders(args.demos)[: args.episodes]:
        episode, frames, X, hands = inputs(folder, args.segmenter, args.cache)
        model, texture = tool_source(folder, None)
        tracker = ToolTracker(load_tool_model(model, texture=texture), config)
        start = time.perf_counter()
        track = tracker.track(frames, [v.K for v in episode.views], X, hands)
        spent = time.perf_counter() - start
        with np.load(folder / "ground_truth.npz") as truth:
            true = truth["X_TaskTool"] @ truth["X_ToolVisual"] if "X_ToolVisual" in truth else truth["X_TaskTool"]
        found = np.nonzero(track.status != LOST)[0]
        e = np.array([pose_error(track.X_TaskTool[t], true[t], tracker.model.symmetries) for t in found])
        e = e.reshape(-1, 2) * [1000.0, 1.0]
        errors.append(e)
        searches, seconds, lost = searches + track.searches, seconds + spent, lost + len(track.status) - len(found)
        relocations += track.relocations
        print(f"{folder.name}: {spent:6.1f} s ({1000 * spent / len(track.status):4.0f} ms/pair), "
              f"{track.searches:2d} searches, {track.relocations:2d} relocated, {len(track.status) - len(found)} lost, "
              f"median {np.median(e[:, 0]):.2f} mm {np.median(e[:, 1]):.2f} deg, "
              f"p95 {np.percentile(e[:, 0], 95):.1f} mm {np.percentile(e[:, 1], 95):.1f} deg", flush=True)
    e = np.concatenate(errors)
    print(f"all {len(e)} frames: median {np.median(e[:, 0]):.2f} mm {np.median(e[:, 1]):.2f} deg, p95 "
          f"{np.percentile(e[:, 0], 95):.1f} mm {np.percentile(e[:, 1], 95):.1f} deg; {lost} lost, {searches} global "
          f"searches, {relocations} relocated; tracker {seconds:.0f} s")


if __name__ == "__main__":
    main()
