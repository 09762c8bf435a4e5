"""Records the hand segmenter's training set: recordings of seeds the scored demos never use.

Per task: 3 demonstrations from seed TRAINING_SEED (looks as they fall), then single demonstrations at
the first seeds from TRAINING_SEED + 1000 on whose sleeve is each of the six sleeve colours twice (the
hammer four times): a segmenter trained on a few looks of each colour missed green and brown sleeves whole
and took white ones for the sky and the board's squares; and 2 with the scanned hammer (`--scan`, the
folder of its textured_mesh.obj and image2.jpg) from seed TRAINING_SEED + 1500. Then train on all of them:

    python models/perception/record_training_set.py --out demos/segmenter_train [--scan DIR]
    tia train-segmenter demos/segmenter_train/* --out models/perception/hand_net --steps 2000 --every 4 \
        --init models/perception/hand_net

Run from the repository root.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from tia_drake.human.hand import SLEEVES, HandLook
from tia_drake.human.record import collect
from tia_drake.human.scanned_tool import align_scan
from tia_drake.perception.hand_net import TRAINING_SEED

PER_COLOUR = {"hammer": 4}  # demonstrations per sleeve colour; 2 for the other tasks
TASKS = ("hammer", "soccer", "scoop", "flip_egg", "flip_bun", "flip_patty", "wine")  # this order picks the seeds


def sleeve_index(seed: int) -> int:
    sleeve = np.array(HandLook.from_seed(seed).sleeve)
    return int(np.argmin([np.linalg.norm(sleeve - np.array(c)) for c in SLEEVES]))


def chosen_seeds(tasks: list[str], first: int = TRAINING_SEED + 1000) -> list[tuple[str, int]]:
    """(task, seed) pairs: per task the first unused seeds with the wanted sleeves."""
    out, seed = [], first
    for task in tasks:
        need = list(range(len(SLEEVES))) * PER_COLOUR.get(task, 2)
        while need:
            if sleeve_index(seed) in need:
                need.remove(sleeve_index(seed))
                out.append((task, seed))
            seed += 1
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=Path("demos/segmenter_train"))
    parser.add_argument("--part", default="0/1", help="K/N: record every N-th recording from the K-th (N processes)")
    parser.add_argument("--scan", type=Path, help="folder of the scanned hammer (textured_mesh.obj, image2.jpg)")
    args = parser.parse_args()
    k, n = (int(x) for x in args.part.split("/"))
    jobs = [(task, 3, args.out / task, TRAINING_SEED, None) for task in TASKS]
    jobs += [(task, 1, args.out / f"{task}_{seed}", seed, None) for task, seed in chosen_seeds(list(TASKS))]
    if args.scan is not None:
        jobs.append(("hammer", 2, args.out / f"hammer_scan_{TRAINING_SEED + 1500}", TRAINING_SEED + 1500, "scan"))
    for task, episodes, out, seed, visual in jobs[k::n]:
        if out.is_dir() and len(list(out.glob("episode_*"))) == episodes:
            continue  # recorded by an earlier run
        if visual == "scan":
            visual = align_scan("hammer", args.scan / "textured_mesh.obj", args.scan / "image2.jpg")
        collect(task, episodes, out, seed=seed, playback=False, tool_visual=visual, overwrite=True)


if __name__ == "__main__":
    main()
