"""Keyframes of recorded human demonstrations: both views of each task's first episode at the
start, the middle and the end, read back from the mp4 files (what perception will see).

    python docs/make_human_views.py demos/hammer demos/wine ... --out docs/human_views.png
"""

import argparse
import json
from pathlib import Path

import cv2
import numpy as np

from tia_drake.files import write_atomic


def _frame(path: Path, index: int) -> np.ndarray:
    video = cv2.VideoCapture(str(path))
    video.set(cv2.CAP_PROP_POS_FRAMES, index)
    ok, frame = video.read()
    if not ok:
        raise SystemExit(f"{path}: cannot read frame {index}")
    return cv2.resize(frame, (320, 240), interpolation=cv2.INTER_AREA)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("demos", nargs="+", help="folders written by `tia collect`")
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    rows = []
    for folder in map(Path, args.demos):
        episode = folder / "episode_0000"
        meta = json.loads((episode / "meta.json").read_text())
        picks = [0, meta["frames"] // 2, meta["frames"] - 1]
        tiles = []
        for view in meta["views"]:
            for j in picks:
                tile = _frame(episode / f"{view}.mp4", j)
                label = f"{meta['task']} {view} {meta['timestamps_s'][j]:.1f} s"
                tiles.append(cv2.putText(tile, label, (6, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 2))
        rows.append(np.hstack(tiles))
    ok, png = cv2.imencode(".png", np.vstack(rows))
    write_atomic(Path(args.out), png.tobytes())
    print(f"wrote {args.out}: {len(rows)} tasks x 2 views x 3 keyframes")


if __name__ == "__main__":
    main()
