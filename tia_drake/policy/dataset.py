"""The zarr replay buffer (its layout below is Diffusion Policy's), the sequence sampler and the normaliser statistics.

Layout (Diffusion Policy's replay buffer): ``data/image`` [N, H, W, 3] uint8, ``data/tool_pose``
[N, 9], ``data/action`` [N, 9] (X_TaskTool as xyz + rotation_6d, task frame), ``meta/episode_ends``
[E] (exclusive end index of each episode), and from perception ``data/fit_iou`` [N] (how well the tracked
tool fitted the two views at the step and the next: a step under a recipe's min_fit_iou is a poor label,
left out of training); group attributes say where the steps came from
(source, task, robot, camera, rate). Written to a temporary folder and renamed into place, so a
reader never sees half a dataset.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import zarr

from tia_drake.errors import TiaError
from tia_drake.files import replace_folder, temporary_folder

KEYS = ("image", "tool_pose", "action")


class DatasetError(TiaError, ValueError):
    """A dataset that is missing, corrupt or of the wrong shape."""


@dataclass
class Episode:
    image: np.ndarray  # [L, H, W, 3] uint8
    tool_pose: np.ndarray  # [L, 9]
    action: np.ndarray  # [L, 9]
    fit_iou: np.ndarray | None = None  # [L] the tool fit's IoU, the worse of the step's and the next's


def write_dataset(path: str | Path, episodes: list[Episode], attrs: dict) -> None:
    """Writes `episodes` as a replay buffer at `path` (atomically: temp folder, then rename)."""

    path = Path(path)
    if not episodes:
        raise DatasetError(f"{path}: no episodes to write")
    tmp = temporary_folder(path)
    try:
        root = zarr.open_group(str(tmp), mode="w")
        for key in KEYS:
            data = np.concatenate([getattr(e, key) for e in episodes])
            chunks = (min(len(data), 64),) + data.shape[1:]
            root.create_array(f"data/{key}", data=data, chunks=chunks)
        if all(e.fit_iou is not None for e in episodes):
            root.create_array("data/fit_iou", data=np.concatenate([e.fit_iou for e in episodes]).astype(np.float32))
        ends = np.cumsum([len(e.action) for e in episodes]).astype(np.int64)
        root.create_array("meta/episode_ends", data=ends)
        root.attrs.update(attrs)
        replace_folder(tmp, path)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


class ReplayBuffer:
    """The whole dataset in memory (small here), checked on load."""

    def __init__(self, path: str | Path, image_size: int | None = None):
        path = Path(path)
        if not path.exists():
            raise DatasetError(f"{path}: dataset not found (expected a dataset.zarr folder)")
        try:
            root = zarr.open_group(str(path), mode="r")
        except Exception as e:
            raise DatasetError(f"{path}: not a zarr replay buffer ({type(e).__name__})") from None
        for key in [f"data/{k}" for k in KEYS] + ["meta/episode_ends"]:
            if key not in root:
                raise DatasetError(f"{path}: missing {key} (expected data/image, data/tool_pose, data/action, "
                                   f"meta/episode_ends)")
        self.image = np.asarray(root["data/image"][:])
        self.tool_pose = np.asarray(root["data/tool_pose"][:], dtype=np.float32)
        self.action = np.asarray(root["data/action"][:], dtype=np.float32)
        self.episode_ends = np.asarray(root["meta/episode_ends"][:], dtype=np.int64)
        self.attrs = dict(root.attrs)
        self.fit_iou = np.asarray(root["data/fit_iou"][:], dtype=np.float32) if "data/fit_iou" in root else None
        n = len(self.action)
        if self.fit_iou is not None and self.fit_iou.shape != (n,):
            raise DatasetError(f"{path}: data/fit_iou has shape {self.fit_iou.shape}; expected [{n}]")
        if len(self.episode_ends) == 0 or n == 0:
            raise DatasetError(f"{path}: the dataset has zero episodes")
        if self.image.ndim != 4 or self.image.shape[3] != 3 or self.image.dtype != np.uint8:
            raise DatasetError(f"{path}: data/image has shape {self.image.shape} {self.image.dtype}; "
                               f"expected [N, H, W, 3] uint8")
        if image_size is not None and self.image.shape[1:3] != (image_size, image_size):
            raise DatasetError(f"{path}: images are {self.image.shape[1]}x{self.image.shape[2]}; "
                               f"the policy expects {image_size}x{image_size}")
        if self.tool_pose.shape != (n, 9) or self.action.shape != (n, 9) or len(self.image) != n:
            raise DatasetError(f"{path}: data arrays disagree: image {self.image.shape}, tool_pose "
                               f"{self.tool_pose.shape}, action {self.action.shape}; expected N rows of 9")
        if np.any(np.diff(self.episode_ends) <= 0) or self.episode_ends[-1] != n:
            raise DatasetError(f"{path}: meta/episode_ends must increase and end at N = {n}")
        self.path = path

    def check_rate(self, step_dt: float) -> None:
        """Raises DatasetError where the buffer's steps (attrs rate_hz; a buffer without it is taken as it is) are
        not `step_dt` apart: a policy trained on 30 Hz steps as 10 Hz ones would move three times too slowly."""
        rate = self.attrs.get("rate_hz")
        if rate is not None and abs(float(rate) * step_dt - 1.0) > 1e-6:
            raise DatasetError(f"{self.path}: steps at {float(rate):g} Hz; the recipe's step_dt {step_dt:g} s expects "
                               f"{1.0 / step_dt:g} Hz (`tia process --rate {1.0 / step_dt:g}`, or a recipe with "
                               f"step_dt {1.0 / float(rate):.6g})")

    @property
    def num_episodes(self) -> int:
        return len(self.episode_ends)

    def episode_slices(self) -> list[slice]:
        starts = np.concatenate([[0], self.episode_ends[:-1]])
        return [slice(int(a), int(b)) for a, b in zip(starts, self.episode_ends)]

    def position_bounds(self, episodes: list[int] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Min and max xyz over the actions and tool poses (the normaliser's box)."""
        slices = self.episode_slices()
        rows = np.concatenate([np.arange(slices[e].start, slices[e].stop)
                               for e in (episodes if episodes is not None else range(self.num_episodes))])
        p = np.concatenate([self.action[rows, :3], self.tool_pose[rows, :3]])
        return p.min(axis=0), p.max(axis=0)


class SequenceSampler:
    """Windows of `horizon` steps, padded at episode edges by repeating the first / last step.

    Window k of an episode [s, e) starts at s + k - pad_before for k = 0 .. L - horizon +
    pad_before + pad_after, with pad_before = n_obs_steps - 1 and pad_after = n_action_steps - 1
    (Diffusion Policy's sampler), so every step is seen as "now" and the end is reachable.
    """

    def __init__(self, buffer: ReplayBuffer, episodes: list[int], horizon: int, n_obs_steps: int,
                 n_action_steps: int):
        self.buffer, self.horizon, self.n_obs_steps = buffer, horizon, n_obs_steps
        pad_before, pad_after = n_obs_steps - 1, n_action_steps - 1
        slices = buffer.episode_slices()
        windows = []
        for e in episodes:
            s, stop = slices[e].start, slices[e].stop
            for start in range(s - pad_before, stop - horizon + pad_after + 1):
                windows.append((start, s, stop))
        if not windows:
            raise DatasetError("no training windows: episodes are shorter than the horizon allows")
        self.windows = np.array(windows, dtype=np.int64)

    def __len__(self) -> int:
        return len(self.windows)

    def start_weights(self, weight: float, first_steps: int) -> np.ndarray:
        """Sampling probabilities: `weight` for windows whose "now" is among their episode's first `first_steps`
        steps, 1 for the others, normalised."""
        now = self.windows[:, 0] + self.n_obs_steps - 1
        w = np.where(now - self.windows[:, 1] < first_steps, weight, 1.0)
        return w / w.sum()

    def fit_weights(self, min_fit_iou: float) -> np.ndarray:
        """Sampling weights: 0 for windows with a step whose fit_iou is under `min_fit_iou` (a poorly fitted
        label), 1 for the others; all 1 for a dataset without fit_iou."""
        if self.buffer.fit_iou is None or min_fit_iou <= 0.0:
            return np.ones(len(self.windows))
        good = np.array([(self.buffer.fit_iou[self.indices(k)] >= min_fit_iou).all() for k in range(len(self))])
        if not good.any():
            raise DatasetError(f"no training windows: every window has a step fitted under IoU {min_fit_iou}")
        return good.astype(float)

    def indices(self, k: int) -> np.ndarray:
        start, s, stop = self.windows[k]
        return np.clip(np.arange(start, start + self.horizon), s, stop - 1)

    def sample(self, ks) -> dict[str, np.ndarray]:
        """Batch of windows: image [B, To, H, W, 3], tool_pose [B, To, 9], action [B, T, 9]."""
        idx = np.stack([self.indices(int(k)) for k in ks])
        obs = idx[:, :self.n_obs_steps]
        return {"image": self.buffer.image[obs], "tool_pose": self.buffer.tool_pose[obs],
                "action": self.buffer.action[idx]}
