"""An export read back by lerobot's own LeRobotDataset, compared with the zarr frame by frame.

Not part of the suite: lerobot's loader imports torchvision, which does not import beside this project's torch
(README). Run it with a Python that has `lerobot-dataset` (or lerobot), torchcodec and zarr (with FFmpeg's libraries):

    python tests/recording/check_with_lerobot.py DATASET.zarr EXPORT_DIR

Such a Python, as made on this project's machine (2026-12-24; torch 2.14.1 is the CUDA build, used on the CPU):

    apt-get install ffmpeg
    python3 -m venv /tmp/lrvenv
    /tmp/lrvenv/bin/pip install torch==2.14.1 torchvision==0.29.1
    /tmp/lrvenv/bin/pip install lerobot-dataset==0.4.4 zarr==3.1.6 torchcodec

It prints the frames compared and the largest differences, and exits 1 on any mismatch.
"""

import sys
from pathlib import Path

import numpy as np
import zarr

BACKEND = "torchcodec"  # lerobot's default; its pyav path reads through torchvision.io.VideoReader, gone in 0.29

try:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
except ImportError:
    from ledataset.datasets.lerobot_dataset import LeRobotDataset  # lerobot-dataset, the standalone loader


def main(dataset: str, export: str) -> int:
    root = zarr.open_group(dataset, mode="r")
    image, action = np.asarray(root["data/image"][:]), np.asarray(root["data/action"][:], np.float32)
    state = np.asarray(root["data/tool_pose"][:], np.float32)
    loaded = LeRobotDataset(f"local/{Path(export).name}", root=export, video_backend=BACKEND)
    print(f"{export}: {loaded.num_episodes} episodes, {loaded.num_frames} frames (zarr: {len(action)}), "
          f"fps {loaded.fps}, tasks {loaded.meta.tasks.index.tolist()}, features {sorted(loaded.features)}")
    if loaded.num_frames != len(action):
        return 1
    worst = {"action": 0.0, "observation.state": 0.0, "observation.image": 0}
    for k in range(len(loaded)):
        item = loaded[k]
        worst["action"] = max(worst["action"], float(np.abs(item["action"].numpy() - action[k]).max()))
        worst["observation.state"] = max(worst["observation.state"],
                                         float(np.abs(item["observation.state"].numpy() - state[k]).max()))
        pixels = np.round(item["observation.image"].numpy().transpose(1, 2, 0) * 255.0).astype(int)  # CHW in [0, 1]
        worst["observation.image"] = max(worst["observation.image"], int(np.abs(pixels - image[k]).max()))
    print(f"largest differences over {len(loaded)} frames: {worst}")
    return 0 if all(v == 0 for v in worst.values()) else 1


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))
