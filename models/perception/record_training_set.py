"""Records the hand segmenter's training set: recordings of seeds the scored demos never use.

Per task: 3 demonstrations from seed 1000 (looks as they fall), then 6 single demonstrations at the
first seeds from 3000 on whose sleeve is white twice, brown twice and two of the other four colours
(white and brown are the looks a colour-prompted segmenter confuses with the sky, the board's white
squares and the wooden nail board); and 2 with the scanned hammer from seed 3500 when the scan is
there. Then train on all of them:

    python models/perception/record_training_set.py --out demos/segmenter_train
    tia train-segmenter demos/segmenter_train/* --out models/perception/hand_net --steps 6000

Run from the repository root.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from tia_drake.human.hand import SLEEVES, HandLook
from tia_drake.human.record import collect
from tia_drake.human.scanned_tool import align_scan

WHITE, BROWN = 4, 5
TASKS = ("hammer", "soccer", "scoop", "flip_egg", "flip_bun", "flip_patty", "wine")  # this order picks the seeds
SCAN = Path(__file__).resolve().parents[2].parent / "shared" / "reference" / "hammer_scan"


def sleeve_index(seed: int) -> int:
    sleeve = np.array(HandLook.from_seed(seed).sleeve)
    return int(np.argmin([np.linalg.norm(sleeve - np.array(c)) for c in SLEEVES]))


def chosen_seeds(tasks: list[str], first: int = 3000) -> list[tuple[str, int]]:
    """(task, seed) pairs: per task the first unused seeds with the wanted sleeves."""
    out, seed = [], first
    for i, task in enumerate(tasks):
        others = [k for k in range(len(SLEEVES)) if k not in (WHITE, BROWN)]
        need = [WHITE, BROWN, WHITE, BROWN, others[i % len(others)], others[(i + 1) % len(others)]]
        while need:
            if sleeve_index(seed) in need:
                need.remove(sleeve_index(seed))
                out.append((task, seed))
            seed += 1
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=Path("demos/segmenter_train"))
    args = parser.parse_args()
    for task in TASKS:
        collect(task, 3, args.out / task, seed=1000, playback=False)
    for task, seed in chosen_seeds(list(TASKS)):
        collect(task, 1, args.out / f"{task}_{seed}", seed=seed, playback=False)
    if (SCAN / "textured_mesh.obj").is_file():
        scan = align_scan("hammer", SCAN / "textured_mesh.obj", SCAN / "image2.jpg")
        collect("hammer", 2, args.out / "hammer_scan_3500", seed=3500, playback=False, tool_visual=scan)
    else:
        print(f"{SCAN}: not found; the scanned-hammer recordings are left out")


if __name__ == "__main__":
    main()
