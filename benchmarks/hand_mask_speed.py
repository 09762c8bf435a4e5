"""Hand masks per frame pair: the segmenter's network in torch against onnxruntime, in one run, one thread.

Runs pipeline.hand_masks (the network, its region tests and the still-region test) on recorded episodes with
each runtime in turn, `--rounds` times alternating, and prints the median ms per frame pair of each, their ratio,
and how many mask pixels the two disagree on (the goal: at most 30 ms a pair; issue 34).

    python benchmarks/hand_mask_speed.py demos/hammer [--episodes 3] [--rounds 3] [--threads 1]
"""

import argparse
import statistics
import time

import numpy as np
import torch

from tia_drake.perception.episode import open_episode
from tia_drake.perception.hand_net import LearnedSegmenter
from tia_drake.perception.pipeline import SEGMENTER, episode_folders, hand_masks, read_frames
from tia_drake.perception.segmentation import Appearance

GOAL_MS = 30.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("demos")
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--threads", type=int, default=1, help="torch and onnxruntime threads (tia process: 1)")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    data = []
    for folder in episode_folders(args.demos)[: args.episodes]:
        data.append((Appearance.from_meta(folder / "meta.json"), read_frames(open_episode(folder))))
    pairs = sum(len(frames[0]) for _, frames in data)
    times: dict[str, list[float]] = {"torch": [], "onnx": []}
    masks: dict[str, list[np.ndarray]] = {}
    for runtime in times:  # warm: the session's export and the first calls
        hand_masks(LearnedSegmenter(SEGMENTER, data[0][0], runtime=runtime), data[0][1][0][:8])
    with torch.no_grad():
        for _ in range(args.rounds):
            for runtime in times:
                start = time.perf_counter()
                out = [hand_masks(LearnedSegmenter(SEGMENTER, look, runtime=runtime), view)
                       for look, frames in data for view in frames]
                times[runtime].append(1000.0 * (time.perf_counter() - start) / pairs)
                masks[runtime] = out
    disagree = sum(int((a != b).sum()) for a, b in zip(masks["torch"], masks["onnx"]))
    total = sum(a.size for a in masks["torch"])
    for runtime, values in times.items():
        print(f"{runtime:6} {statistics.median(values):6.1f} ms / frame pair (median of {args.rounds} rounds, "
              f"{pairs} pairs, {args.threads} thread(s))")
    ratio = statistics.median(times["onnx"]) / statistics.median(times["torch"])
    print(f"onnx / torch {ratio:.3f}; goal {GOAL_MS:g} ms; masks differ in {disagree} of {total} pixels")


if __name__ == "__main__":
    main()
