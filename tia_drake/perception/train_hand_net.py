"""`tia train-segmenter DEMOS... --out FOLDER`: trains the HandNet on recordings with ground truth.

Every `every`-th frame of both views of each episode: the network input (hand_net.cues, from the
video, cameras and meta.json's colour prompt) and the ground-truth hand mask. Random crops, half of
them centred on the hand, horizontal flips; binary cross-entropy plus Dice; AdamW. With `beside_tool`, the
hand's pixels within `BESIDE_TOOL_PX` of the tool are the hand where any of them is and weigh `beside_tool` in
the cross-entropy: the tracker takes a hand pixel missed there for the tool's evidence, which pulls its fit,
while a pixel taken for the hand only hides the tool. A seed fixes
the crops, the split and the initial weights. The last episodes (`val_fraction`) are held out and
the full-frame IoU on them printed at the end and saved in config.json. `init`, a trained segmenter's
folder, starts from its weights (a fine-tune on more looks) instead of a seeded initialisation.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import torch
from tqdm import tqdm

from tia_drake.perception.hand_net import (
    HandNet,
    HandNetConfig,
    cues,
    load_hand_net,
    prompt_vector,
    save_hand_net,
    shrunk,
    to_tensor,
)
from tia_drake.perception.pipeline import episode_folders
from tia_drake.perception.segmentation import Appearance
from tia_drake.perception.task_frame import PerceptionError, read_video

BESIDE_TOOL_PX = 8  # full-resolution pixels: a hand pixel this near the tool is where the grip meets it


def load_examples(folder: Path, every: int, scale: int = 1, grip_any: bool = False) -> list[tuple[np.ndarray, ...]]:
    """(cues [T, H, W, CHANNELS], hand masks [T, H, W], prompt [6], beside the tool [T, H, W] bool: hand pixels
    within BESIDE_TOOL_PX of the tool) per view of one recording, at 1 / `scale` of its resolution (a mask pixel
    is the hand where most of it is, or, beside the tool with `grip_any`, any of it)."""
    path = folder / "ground_truth.npz"
    if not path.is_file():
        raise PerceptionError(f"{path}: not found (training needs recordings with ground-truth masks)")
    with np.load(path, allow_pickle=False) as truth:
        masks = truth["hand_mask"]
        tools = truth["tool_mask"] if "tool_mask" in truth else np.zeros_like(masks)
    appearance = Appearance.from_meta(folder / "meta.json")
    reach = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * BESIDE_TOOL_PX + 1,) * 2)
    out = []
    for v in range(masks.shape[0]):
        frames = np.stack(list(read_video(folder / f"view{v}.mp4")))
        share = shrunk(masks[v, ::every].astype(np.float32), scale)
        near = np.stack([cv2.dilate(t.astype(np.uint8), reach) for t in tools[v, ::every]]).astype(np.float32)
        beside = (share > 0.0) & (shrunk(near, scale) > 0.0)
        # a finger over the handle is thinner than a pixel of the shrunk frame
        hand = (share > 0.5) | (beside if grip_any else False)
        out.append((cues(shrunk(frames, scale), appearance, every), hand, prompt_vector(appearance), beside & hand))
    return out


def _batch(examples, rng, size: int, crop: int):
    """Network inputs, hand masks, prompts and the beside-the-tool masks of `size` random crops."""
    xs, ys, ps, bs = [], [], [], []
    for _ in range(size):
        x, y, prompt, beside = examples[rng.integers(len(examples))]
        ps.append(prompt)
        t = rng.integers(len(x))
        h, w = y.shape[1:]
        ys_, xs_ = np.nonzero(y[t])
        if len(xs_) and rng.random() < 0.5:  # centred on a hand pixel
            k = rng.integers(len(xs_))
            cy, cx = ys_[k], xs_[k]
        else:
            cy, cx = rng.integers(h), rng.integers(w)
        y0 = int(np.clip(cy - crop // 2, 0, h - crop))
        x0 = int(np.clip(cx - crop // 2, 0, w - crop))
        box = (slice(y0, y0 + crop), slice(x0, x0 + crop))
        xi, yi, bi = x[t][box], y[t][box], beside[t][box]
        if rng.random() < 0.5:
            xi, yi, bi = xi[:, ::-1], yi[:, ::-1], bi[:, ::-1]
        xs.append(xi)
        ys.append(yi)
        bs.append(bi)
    return to_tensor(np.stack(xs)), _as_float(ys), torch.from_numpy(np.stack(ps)), _as_float(bs)


def _as_float(masks: list[np.ndarray]) -> torch.Tensor:
    return torch.from_numpy(np.stack(masks).astype(np.float32))[:, None]


@torch.no_grad()
def iou(model: HandNet, examples) -> float:
    inter = union = 0
    for x, y, prompt, _ in examples:
        for i in range(0, len(x), 4):
            chunk = x[i:i + 4]
            h, w = chunk.shape[1:3]
            pad = np.pad(chunk, ((0, 0), (0, (-h) % 16), (0, (-w) % 16), (0, 0)), mode="edge")
            p = torch.from_numpy(prompt)[None].expand(len(chunk), -1)
            found = (model(to_tensor(pad), p)[:, 0, :h, :w] > 0).numpy()
            inter += (found & y[i:i + 4]).sum()
            union += (found | y[i:i + 4]).sum()
    return float(inter / max(union, 1))


def train(demos: list[str | Path], out: str | Path, steps: int = 1500, batch: int = 8, crop: int = 192,
          every: int = 2, val_fraction: float = 0.15, seed: int = 0, lr: float = 2e-3, quiet: bool = False,
          init: str | Path | None = None, scale: int = 1, beside_tool: float | None = None) -> dict:
    if beside_tool is not None and not (np.isfinite(beside_tool) and beside_tool >= 0.0):
        raise PerceptionError(f"--beside-tool {beside_tool}: expected a finite cross-entropy weight >= 0")
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    folders = [f for d in demos for f in episode_folders(d)]
    order = rng.permutation(len(folders))
    n_val = max(1, int(round(val_fraction * len(folders)))) if len(folders) > 1 else 0
    val_folders = [folders[i] for i in order[:n_val]]
    train_folders = [folders[i] for i in order[n_val:]]
    grip_any = beside_tool is not None
    examples = [e for f in tqdm(train_folders, desc="load", disable=quiet) for e in load_examples(f, every, scale,
                                                                                                   grip_any)]
    held_out = [e for f in val_folders for e in load_examples(f, every, scale)]
    model = HandNet(HandNetConfig(scale=scale)) if init is None else load_hand_net(init).train()
    model.config = replace(model.config, scale=scale)  # a fine-tune may change the scale it runs at
    crop = min(crop, min(examples[0][0].shape[1:3]) // 16 * 16)  # network pixels, within the (shrunk) frame
    optimiser = torch.optim.AdamW(model.parameters(), lr=lr, weight_decay=1e-4)
    schedule = torch.optim.lr_scheduler.OneCycleLR(optimiser, max_lr=lr, total_steps=steps, pct_start=0.1)
    start = time.time()
    bar = tqdm(range(steps), desc="train segmenter", disable=quiet)
    for _ in bar:
        x, y, prompt, beside = _batch(examples, rng, batch, crop)
        logits = model(x, prompt)
        p = torch.sigmoid(logits)
        dice = 1 - (2 * (p * y).sum() + 1) / (p.sum() + y.sum() + 1)
        weight = None if beside_tool is None else 1.0 + (beside_tool - 1.0) * beside
        loss = torch.nn.functional.binary_cross_entropy_with_logits(logits, y, weight=weight) + dice
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
        schedule.step()
        bar.set_postfix(loss=f"{loss.item():.3f}")
    model.eval()
    summary = {"train_episodes": [str(f) for f in train_folders], "val_episodes": [str(f) for f in val_folders],
               "train_seeds": sorted(_seed(f) for f in folders),
               "steps": steps, "every": every, "seed": seed, "init": None if init is None else _describe(init),
               "beside_tool": beside_tool, "beside_tool_px": BESIDE_TOOL_PX,
               "train_seconds": round(time.time() - start, 1),
               "val_iou": iou(model, held_out) if held_out else None}
    save_hand_net(out, model, summary)
    return summary


def _seed(folder: Path) -> int:
    """The seed meta.json says the recording was made with."""

    try:
        return int(json.loads((folder / "meta.json").read_text())["seed"])
    except (FileNotFoundError, ValueError, KeyError, TypeError):
        raise PerceptionError(f"{folder / 'meta.json'}: no 'seed' (expected a recording from `tia collect`)") from None


def _describe(folder: str | Path) -> dict:
    """What a fine-tune started from: the folder, its weights' hash and its own training record."""

    folder = Path(folder)
    config = json.loads((folder / "config.json").read_text())
    weights = hashlib.sha256((folder / "model.safetensors").read_bytes()).hexdigest()[:16]
    return {"folder": str(folder), "sha256": weights,
            **{k: config.get(k) for k in ("steps", "seed", "val_iou", "init")},
            "train_episodes": len(config.get("train_episodes", []))}
