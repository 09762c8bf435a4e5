"""Records the hand segmenter's training set: recordings of seeds the scored demos never use.

Per task: 3 demonstrations from seed 1000 (looks as they fall), then single demonstrations at the
first seeds from 3000 on whose sleeve is each of the six sleeve colours twice (the hammer, whose 40
scored episodes showed the misses, four times): a segmenter trained on a few looks of each colour
missed green and brown sleeves whole and took white ones for the sky and the board's squares; and 2
with the scanned hammer from seed 3500 when the scan is there. Then train on all of them:

    python models/perception/record_training_set.py --out demos/segmenter_train
    tia train-segmenter demos/segmenter_train/* --out models/perception/hand_net --steps 2000 --every 4 \
        --init models/perception/hand_net  # a fine-tune of the first model (6000 steps on 55 of them)

Run from the repository root.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from tia_drake.human.hand import SLEEVES, HandLook
from tia_drake.human.record import collect
from tia_drake.human.scanned_tool import align_scan

PER_COLOUR = {"hammer": 4}  # demonstrations per sleeve colour; 2 for the other tasks
TASKS = ("hammer", "soccer", "scoop", "flip_egg", "flip_bun", "flip_patty", "wine")  # this order picks the seeds
SCAN = Path(__file__).resolve().parents[2].parent / "shared" / "reference" / "hammer_scan"


def sleeve_index(seed: int) -> int:
    sleeve = np.array(HandLook.from_seed(seed).sleeve)
    return int(np.argmin([np.linalg.norm(sleeve - np.array(c)) for c in SLEEVES]))


def chosen_seeds(tasks: list[str], first: int = 3000) -> list[tuple[str, int]]:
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
    args = parser.parse_args()
    k, n = (int(x) for x in args.part.split("/"))
    jobs = [(task, 3, args.out / task, 1000, None) for task in TASKS]
    jobs += [(task, 1, args.out / f"{task}_{seed}", seed, None) for task, seed in chosen_seeds(list(TASKS))]
    if (SCAN / "textured_mesh.obj").is_file():
        jobs.append(("hammer", 2, args.out / "hammer_scan_3500", 3500, "scan"))
    else:
        print(f"{SCAN}: not found; the scanned-hammer recordings are left out")
    for task, episodes, out, seed, visual in jobs[k::n]:
        if out.is_dir() and len(list(out.glob("episode_*"))) == episodes:
            continue  # recorded by an earlier run
        if visual == "scan":
            visual = align_scan("hammer", SCAN / "textured_mesh.obj", SCAN / "image2.jpg")
        collect(task, episodes, out, seed=seed, playback=False, tool_visual=visual, overwrite=True)


if __name__ == "__main__":
    main()
