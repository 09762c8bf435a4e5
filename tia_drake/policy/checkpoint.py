"""Checkpoints: ``model.safetensors`` (weights + normaliser buffers), ``config.json``, ``normalizer.json``.

Never pickle. Each file is written to a temporary name and renamed, and the three are
written into a temporary folder that is renamed into place, so a crash leaves either the old
checkpoint or the new one. Loading checks that the weights fit the config and names what
does not.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

from tia_drake.config import ConfigError
from tia_drake.errors import TiaError
from tia_drake.files import replace_folder, temporary_folder
from tia_drake.policy.configuration import PolicyConfig
from tia_drake.policy.modeling import DiffusionPolicy

FILES = ("model.safetensors", "config.json", "normalizer.json")


class CheckpointError(TiaError, ValueError):
    """A checkpoint or training state that is missing or does not match."""


def _state(model: DiffusionPolicy, half: bool = False) -> dict[str, torch.Tensor]:
    """The state dict on the CPU; with `half`, the network's weights as float16 (the normaliser's buffers stay
    float32: a position bound in metres in float16 is off by up to a quarter of a millimetre)."""
    weights = {name for name, _ in model.named_parameters()}
    return {k: (v.half() if half and k in weights else v).detach().cpu().contiguous().clone()
            for k, v in model.state_dict().items()}


def save_checkpoint(folder: str | Path, model: DiffusionPolicy, metadata: dict | None = None,
                    half: bool = False) -> Path:
    """Writes the model's checkpoint folder atomically (replacing an older one); `half` stores the weights as
    float16 (a shipped checkpoint: half the size; loading casts them back to float32)."""
    folder = Path(folder)
    tmp = temporary_folder(folder)
    try:
        save_file(_state(model, half), str(tmp / "model.safetensors"),
                  metadata={"format": "tia_drake.diffusion_policy"})
        (tmp / "config.json").write_text(model.config.to_json() + "\n")
        normalizer = {"position_low": model.position_low.tolist(), "position_high": model.position_high.tolist(),
                      "rotation_6d": "identity", **(metadata or {})}
        (tmp / "normalizer.json").write_text(json.dumps(normalizer, indent=1) + "\n")
        for f in tmp.iterdir():
            os.chmod(f, 0o644)
        replace_folder(tmp, folder)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return folder


def load_weights(path: Path) -> dict[str, torch.Tensor]:
    if not path.is_file():
        raise CheckpointError(f"{path}: file not found (expected safetensors weights)")
    try:
        return load_file(str(path))
    except (SafetensorError, OSError, ValueError) as e:
        raise CheckpointError(f"{path}: not a readable safetensors file ({e}); truncated or corrupt?") from None


def load_policy(folder: str | Path) -> DiffusionPolicy:
    """A DiffusionPolicy in eval mode from a checkpoint folder, or one CheckpointError naming the problem."""
    folder = Path(folder)
    if not folder.is_dir():
        raise CheckpointError(f"{folder}: checkpoint folder not found (expected {', '.join(FILES)})")
    try:
        config = PolicyConfig.load(folder / "config.json")
    except ConfigError as e:
        raise CheckpointError(str(e)) from None
    weights = load_weights(folder / "model.safetensors")
    model = DiffusionPolicy(config)
    expected = model.state_dict()
    missing = sorted(set(expected) - set(weights))
    unexpected = sorted(set(weights) - set(expected))
    wrong = [k for k in expected if k in weights and weights[k].shape != expected[k].shape]
    if missing or unexpected or wrong:
        detail = (f"missing {missing[:3]}" if missing else f"unexpected {unexpected[:3]}" if unexpected else
                  f"{wrong[0]} is {tuple(weights[wrong[0]].shape)}, the config makes {tuple(expected[wrong[0]].shape)}")
        raise CheckpointError(f"{folder}: model.safetensors does not match config.json ({detail})")
    model.load_state_dict(weights)
    model.eval()
    return model
