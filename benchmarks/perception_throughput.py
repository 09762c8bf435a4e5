"""Perception throughput: frame pairs (two 640x480 views) per second through each stage of `tia process`.

Runs the stages of tia_drake.perception.pipeline.perceive one by one on recorded episodes and
prints, per stage, milliseconds per frame pair (median over episodes) and one process's frame pairs per
second, on one thread of torch, onnxruntime and OpenCV each (as every worker of `tia process --jobs N`) and the
tool tracker's fits on its `TrackerConfig.fit_threads` threads (as in the workers too);
then the whole `tia process` (perception and the dataset written, no cache) over the first
`--process-episodes` episodes with `--jobs` worker processes, its frame pairs per second of wall time, against
the goal of 10 (more episodes than workers, so that one slow episode does not leave a core idle).

    python benchmarks/perception_throughput.py demos/hammer [--episodes 3] [--process-episodes 8] [--jobs 2]
"""

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import torch

from tia_drake.perception.episode import open_episode
from tia_drake.perception.pipeline import (
    SEGMENTER,
    episode_folders,
    hand_masks,
    make_segmenter,
    process,
    read_frames,
    tool_source,
)
from tia_drake.perception.segmentation import Appearance
from tia_drake.perception.task_frame import track_frames
from tia_drake.perception.tool_model import load_tool_model
from tia_drake.perception.tool_tracking import ToolTracker, TrackerConfig

GOAL = 10.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("demos")
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--segmenter", default=str(SEGMENTER))
    parser.add_argument("--jobs", type=int, default=2, help="worker processes of the whole `tia process` (0: skip)")
    parser.add_argument("--process-episodes", type=int, default=8, help="episodes of the whole `tia process`")
    args = parser.parse_args()
    torch.set_num_threads(1)  # what each worker of the whole process below sets (pipeline._episode_job)
    cv2.setNumThreads(1)
    stages: dict[str, list[float]] = {"decode": [], "task frame": [], "hand masks": [], "tool pose": []}
    searches, relocations, frames_tracked = 0, 0, 0
    folders = episode_folders(args.demos)[: args.episodes]
    for folder in folders:
        start = time.perf_counter()
        episode = open_episode(folder)
        frames = read_frames(episode)
        pairs = len(frames[0])
        marks = [time.perf_counter()]
        tracks = [track_frames(f, v.K, v.distortion) for f, v in zip(frames, episode.views)]
        marks.append(time.perf_counter())
        segmenter = make_segmenter(args.segmenter, Appearance.from_meta(folder / "meta.json"))
        hands = [hand_masks(segmenter, f) for f in frames]
        marks.append(time.perf_counter())
        model, texture = tool_source(folder, None)
        tracker = ToolTracker(load_tool_model(model, texture=texture))
        track = tracker.track(frames, [v.K for v in episode.views], np.stack([t.X_TaskCamera for t in tracks]), hands)
        marks.append(time.perf_counter())
        searches, frames_tracked = searches + track.searches, frames_tracked + pairs
        relocations += track.relocations
        for name, a, b in zip(stages, [start] + marks[:-1], marks):
            stages[name].append(1000.0 * (b - a) / pairs)
    total = 0.0
    print(f"{'stage':12} {'ms / frame pair':>16}   (the tracker's fits on {TrackerConfig().fit_threads} threads)")
    for name, values in stages.items():
        total += statistics.median(values)
        print(f"{name:12} {statistics.median(values):16.1f}")
    rate = 1000.0 / total
    print(f"{'all':12} {total:16.1f}   -> {rate:.2f} frame pairs/s in one process")
    print(f"global searches: {100.0 * searches / max(frames_tracked, 1):.1f} per 100 frames "
          f"({searches} in {frames_tracked}; {relocations} lost fits relocated without one)")
    if args.jobs > 0:
        chosen = episode_folders(args.demos)[: args.process_episodes]
        pairs = sum(open_episode(f).frames for f in chosen)
        wall = whole_process(chosen, args.segmenter, args.jobs)
        print(f"tia process --jobs {args.jobs}: {wall:.1f} s wall for {len(chosen)} episodes, {pairs} pairs "
              f"-> {pairs / wall:.2f} frame pairs/s (goal {GOAL:g}; ratio {pairs / wall / GOAL:.3f})")


def whole_process(folders: list[Path], segmenter: str, jobs: int) -> float:
    """Seconds of wall time for pipeline.process (what `tia process` runs) over `folders`, from no cache."""
    with tempfile.TemporaryDirectory() as scratch:
        demos = Path(scratch) / "demos"
        demos.mkdir()
        for folder in folders:
            (demos / folder.name).symlink_to(folder.resolve(), target_is_directory=True)
        start = time.perf_counter()
        process(demos, Path(scratch) / "out.zarr", segmenter=segmenter, quiet=True, jobs=jobs)
        return time.perf_counter() - start


if __name__ == "__main__":
    main()
