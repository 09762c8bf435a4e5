"""Training: seeded, resumable, checkpointed atomically, with a metrics CSV and a loss plot.

Every random choice of step k (the batch, the pasted arm silhouettes, the proprio noise, the crops, the
diffusion noise) is drawn from generators seeded by (seed, k), so a run resumed from its last checkpoint
continues exactly as if never stopped;
a killed run loses at most one checkpoint interval. Output folder::

    OUT/checkpoint/   model.safetensors (EMA weights + normaliser), config.json, normalizer.json
    OUT/state/        raw weights, EMA, optimiser state (safetensors) and train_state.json (--resume)
    OUT/metrics.csv   step, train_loss, val_loss, val_action_mm, lr, samples_per_s, wall_s
                      (val_action_mm: mean distance between DDIM-sampled and demonstrated tool positions
                      over the executed steps of held-out samples, the number that predicts task success)
    OUT/loss.png      train and validation loss
"""

from __future__ import annotations

import copy
import csv
import io
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch
from safetensors.torch import save_file
from tqdm import tqdm

from tia_drake.files import replace_folder, temporary_folder, write_atomic
from tia_drake.policy.augmentation import paste_arm_silhouettes
from tia_drake.policy.checkpoint import CheckpointError, load_weights, save_checkpoint
from tia_drake.policy.configuration import PolicyConfig
from tia_drake.policy.dataset import ReplayBuffer, SequenceSampler
from tia_drake.policy.modeling import DiffusionPolicy
from tia_drake.policy.runtime import configure_torch, resolve_device

_FIELDS = ["step", "train_loss", "val_loss", "val_action_mm", "lr", "samples_per_s", "wall_s"]


@dataclass
class TrainResult:
    steps: int
    train_loss: float
    val_loss: float | None
    samples_per_s: float
    out: Path


def learning_rate(config: PolicyConfig, step: int) -> float:
    """Linear warm-up to the peak, then cosine decay to zero at train_steps."""
    if step < config.warmup_steps:
        return config.learning_rate * (step + 1) / config.warmup_steps
    progress = (step - config.warmup_steps) / max(1, config.train_steps - config.warmup_steps)
    return config.learning_rate * 0.5 * (1.0 + math.cos(math.pi * min(1.0, progress)))


def split_episodes(num_episodes: int, config: PolicyConfig) -> tuple[list[int], list[int]]:
    order = np.random.default_rng([config.seed, 11]).permutation(num_episodes)
    n_val = int(round(config.val_fraction * num_episodes)) if num_episodes >= 2 else 0
    n_val = min(max(n_val, 1 if config.val_fraction > 0 and num_episodes >= 2 else 0), num_episodes - 1)
    return sorted(order[n_val:].tolist()), sorted(order[:n_val].tolist())


def _batch(sampler: SequenceSampler, ks, config: PolicyConfig | None = None, step: int = 0,
           device: torch.device | None = None) -> dict[str, torch.Tensor]:
    """The windows `ks` as tensors (on `device`); given the config, training step `step`'s arm silhouettes pasted
    in and noise on the observed tool positions (both seeded by (seed, step))."""
    batch = sampler.sample(ks)
    if config is not None and config.arm_mask_probability > 0:
        rng = np.random.default_rng([config.seed, step, 5])
        batch["image"] = paste_arm_silhouettes(batch["image"], rng, config.arm_mask_probability, config.arm_mask_max)
    if config is not None and config.proprio_noise_m > 0:
        rng = np.random.default_rng([config.seed, step, 6])
        pose = batch["tool_pose"].copy()
        pose[..., :3] += rng.normal(0.0, config.proprio_noise_m, pose[..., :3].shape).astype(pose.dtype)
        batch["tool_pose"] = pose
    return {k: torch.from_numpy(np.ascontiguousarray(v)).to(device or "cpu") for k, v in batch.items()}


def _save_state(folder: Path, step: int, model, ema, optimizer) -> None:
    tmp = temporary_folder(folder)
    save_file({k: v.cpu().contiguous() for k, v in model.state_dict().items()}, str(tmp / "model.safetensors"))
    save_file({k: v.cpu().contiguous() for k, v in ema.state_dict().items()}, str(tmp / "ema.safetensors"))
    opt = optimizer.state_dict()
    tensors = {f"{i}.{name}": torch.as_tensor(value).cpu().contiguous()
               for i, s in opt["state"].items() for name, value in s.items()}
    save_file(tensors, str(tmp / "optimizer.safetensors"))
    (tmp / "train_state.json").write_text(json.dumps({"step": step, "param_groups": opt["param_groups"]}) + "\n")
    replace_folder(tmp, folder)


def _load_state(folder: Path, model, ema, optimizer) -> int:
    try:
        meta = json.loads((folder / "train_state.json").read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise CheckpointError(f"{folder}/train_state.json: cannot resume ({e})") from None
    model.load_state_dict(load_weights(folder / "model.safetensors"))
    ema.load_state_dict(load_weights(folder / "ema.safetensors"))
    tensors = load_weights(folder / "optimizer.safetensors")
    state: dict[int, dict] = {}
    for key, value in tensors.items():
        i, name = key.split(".", 1)
        state.setdefault(int(i), {})[name] = value
    optimizer.load_state_dict({"state": state, "param_groups": meta["param_groups"]})
    return int(meta["step"])


def _loss_plot(rows: list[dict]) -> bytes:
    w, h, m = 640, 360, 50
    img = np.full((h, w, 3), 255, np.uint8)
    cv2.rectangle(img, (m, 10), (w - 10, h - m), (0, 0, 0), 1)
    series = [("train_loss", (200, 90, 30)), ("val_loss", (30, 120, 240))]
    values = [float(r[k]) for r in rows for k, _ in series if r.get(k) not in ("", None)]
    if rows and values:
        lo, hi = np.log10(max(min(values), 1e-6)), np.log10(max(values))
        hi = hi if hi > lo else lo + 1.0
        steps = [int(r["step"]) for r in rows]
        for key, colour in series:
            pts = [(m + (w - 10 - m) * s / max(steps[-1], 1),
                    10 + (h - m - 10) * (hi - np.log10(float(r[key]))) / (hi - lo))
                   for s, r in zip(steps, rows) if r.get(key) not in ("", None)]
            if len(pts) > 1:
                cv2.polylines(img, [np.array(pts, np.int32)], False, colour, 2)
        cv2.putText(img, f"loss (log) {10**hi:.3g}", (m + 5, 28), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1)
        cv2.putText(img, f"{10**lo:.3g}", (m + 5, h - m - 5), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1)
        cv2.putText(img, f"step {steps[-1]}", (w - 110, h - m + 20), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1)
    cv2.putText(img, "train", (m, h - 15), cv2.FONT_HERSHEY_SIMPLEX, 0.5, series[0][1], 1)
    cv2.putText(img, "validation", (m + 70, h - 15), cv2.FONT_HERSHEY_SIMPLEX, 0.5, series[1][1], 1)
    ok, png = cv2.imencode(".png", img)
    return png.tobytes()


def _read_metrics(path: Path, up_to: int) -> list[dict]:
    if not path.is_file():
        return []
    with path.open() as f:
        return [r for r in csv.DictReader(f) if int(r["step"]) <= up_to]


def _write_metrics(path: Path, rows: list[dict]) -> None:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=_FIELDS)
    writer.writeheader()
    writer.writerows(rows)
    write_atomic(path, buffer.getvalue().encode())


@torch.no_grad()
def _validation(ema, sampler: SequenceSampler | None, config: PolicyConfig,
                device: torch.device) -> tuple[float | None, float | None]:
    """(validation loss, mean executed-step position error in mm) on a fixed set of held-out samples."""
    if sampler is None:
        return None, None
    ema.eval()
    ks = np.random.default_rng([config.seed, 99]).integers(len(sampler), size=min(4 * config.batch_size, 512))
    losses = []
    for chunk in np.array_split(ks, max(1, len(ks) // config.batch_size)):
        g = torch.Generator().manual_seed(config.seed + 99)
        losses.append(float(ema.compute_loss(_batch(sampler, chunk, device=device), g)))
    batch = _batch(sampler, ks[:64])
    predicted = ema.predict_action(batch["image"], batch["tool_pose"], torch.Generator().manual_seed(config.seed + 98))
    executed = slice(config.n_obs_steps - 1, config.n_obs_steps - 1 + config.n_action_steps)
    error = (predicted[:, executed, :3] - batch["action"][:, executed, :3]).norm(dim=-1)
    return float(np.mean(losses)), 1000.0 * float(error.mean())


def train(dataset: str | Path, out: str | Path, config: PolicyConfig, resume: bool = False,
          progress: bool = True, stop_after: int | None = None, device: str = "cpu") -> TrainResult:
    """Trains on `dataset` into `out` on `device` (cpu | cuda | auto). `stop_after` ends early at that step (tests
    use it to stop a run at a checkpoint)."""

    out = Path(out)
    where = resolve_device(device)
    configure_torch(config.torch_threads)
    torch.manual_seed(config.seed)
    buffer = ReplayBuffer(dataset, config.image_size)
    buffer.check_rate(config.step_dt)
    train_eps, val_eps = split_episodes(buffer.num_episodes, config)
    sampler = SequenceSampler(buffer, train_eps, config.horizon, config.n_obs_steps, config.n_action_steps)
    val_sampler = (SequenceSampler(buffer, val_eps, config.horizon, config.n_obs_steps, config.n_action_steps)
                   if val_eps else None)
    model = DiffusionPolicy(config)
    model.set_normalizer(*buffer.position_bounds(train_eps))
    model.to(where)
    ema = copy.deepcopy(model)
    for p in ema.parameters():
        p.requires_grad_(False)
    # fused: one kernel for every parameter, a quarter of the per-tensor loop's time on two cores
    optimizer = torch.optim.AdamW(model.parameters(), lr=config.learning_rate, betas=(0.95, 0.999),
                                  weight_decay=config.weight_decay, fused=True)
    out.mkdir(parents=True, exist_ok=True)
    step = 0
    if resume:
        if not (out / "state").is_dir():
            raise CheckpointError(f"{out}/state: nothing to resume (no training state written there yet)")
        step = _load_state(out / "state", model, ema, optimizer)
    elif (out / "state").exists() or (out / "checkpoint").exists():
        raise CheckpointError(f"{out}: already holds a training run; pass --resume to continue it "
                              "or pick another --out")
    rows = _read_metrics(out / "metrics.csv", step)
    metadata = {"dataset": str(dataset), "train_episodes": train_eps, "val_episodes": val_eps,
                "dataset_attrs": buffer.attrs}
    bar = tqdm(total=config.train_steps, initial=step, unit="step", disable=not progress, mininterval=1.0)
    wall_start, samples, loss_sum, loss_count = time.perf_counter(), 0, 0.0, 0
    last = stop_after if stop_after is not None else config.train_steps
    weights = _sampling_weights(sampler, config)
    ema_params, model_params = list(ema.parameters()), [p.detach() for p in model.parameters()]
    model.train()
    while step < min(last, config.train_steps):
        rng = np.random.default_rng([config.seed, step])
        ks = (rng.integers(len(sampler), size=config.batch_size) if weights is None
              else rng.choice(len(sampler), size=config.batch_size, p=weights))
        g = torch.Generator().manual_seed(config.seed * 1_000_003 + step)
        lr = learning_rate(config, step)
        for group in optimizer.param_groups:
            group["lr"] = lr
        loss = model.compute_loss(_batch(sampler, ks, config, step, where), g)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        decay = min(config.ema_decay, (1.0 + step) / (10.0 + step))
        with torch.no_grad():
            torch._foreach_lerp_(ema_params, model_params, 1.0 - decay)
            for be, bm in zip(ema.buffers(), model.buffers()):
                be.copy_(bm)
        step += 1
        samples += config.batch_size
        loss_sum, loss_count = loss_sum + float(loss.detach()), loss_count + 1
        bar.update()
        bar.set_postfix(loss=f"{float(loss.detach()):.4f}", lr=f"{lr:.1e}")
        if step % config.checkpoint_every == 0 or step == config.train_steps:
            wall = time.perf_counter() - wall_start
            val, val_mm = _validation(ema, val_sampler, config, where)
            rows.append({"step": step, "train_loss": f"{loss_sum / loss_count:.6g}",
                         "val_loss": "" if val is None else f"{val:.6g}",
                         "val_action_mm": "" if val_mm is None else f"{val_mm:.4g}", "lr": f"{lr:.6g}",
                         "samples_per_s": f"{samples / wall:.4g}", "wall_s": f"{wall:.4g}"})
            loss_sum, loss_count = 0.0, 0
            save_checkpoint(out / "checkpoint", ema, {**metadata, "step": step})
            _save_state(out / "state", step, model, ema, optimizer)
            _write_metrics(out / "metrics.csv", rows)
            write_atomic(out / "loss.png", _loss_plot(rows))
    bar.close()
    wall = time.perf_counter() - wall_start
    final = rows[-1] if rows else {}
    return TrainResult(step, float(final.get("train_loss") or "nan"),
                       float(final["val_loss"]) if final.get("val_loss") else None,
                       samples / wall if wall > 0 else 0.0, out)


def _sampling_weights(sampler: SequenceSampler, config: PolicyConfig) -> np.ndarray | None:
    """The windows' sampling probabilities (None: uniform, the draw the recipe has always made): start windows
    weighted `start_weight`, windows with a poorly fitted step (`min_fit_iou`) left out."""
    if config.min_fit_iou == 0.0:
        return None if config.start_weight == 1.0 else sampler.start_weights(config.start_weight, config.n_action_steps)
    w = sampler.start_weights(config.start_weight, config.n_action_steps) * sampler.fit_weights(config.min_fit_iou)
    return w / w.sum()
