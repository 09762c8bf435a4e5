"""A learned hand-and-arm segmenter: a small U-Net behind the same SegmentationBackend protocol.

Its input is the frame and cues the colour model already has: how near each pixel's chromaticity
is to the prompted skin and to the sleeve (shading changes brightness, not chromaticity), how far it
is from the view's hand-free background, and how much it changes from a frame 0.2 s before or after
(a hand that stays in one place all video long is in the median background, but it does not stay
still) — so it learns the shape of a hand and an arm and where the cues lie, not one person's
colours. Trained by
`tia train-segmenter` on recordings with ground-truth masks (other seeds than those it is scored
on); stored as ``model.safetensors`` + ``config.json`` (never pickle).
"""

from __future__ import annotations

import functools
import hashlib
import io
import json
import os
import warnings
from dataclasses import asdict, dataclass
from pathlib import Path

import cv2
import numpy as np
import onnxruntime
import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file
from torch import nn

from tia_drake.files import replace_folder, temporary_folder, write_atomic
from tia_drake.perception.image_kernels import channel_difference, chroma_likeness
from tia_drake.perception.segmentation import (
    MOVING_LEVELS,
    Appearance,
    ColourSegmenter,
    attached_to_arm,
    background,
    lookup,
    moving_parts,
)
from tia_drake.perception.task_frame import PerceptionError

CHANNELS = 7  # RGB, skin and sleeve likeness, changed against the background, changed over time
NEAR_CHROMA = 0.08  # chromaticity distance at which a likeness reaches 0
TIME_STEP = 2  # frames between the compared frames of the change-over-time cue
CHANGE_GAIN = 4  # a difference of 64 grey levels saturates a change cue
PROMPT = 6  # the skin and sleeve albedo, given to every pixel
# the training recordings' seeds start here: above every seed a scored demo (0 up), an evaluation (0 up)
# or a pipeline's demonstrations (1000 up, with room for discards) uses
TRAINING_SEED = 5000


@dataclass(frozen=True)
class HandNetConfig:
    widths: tuple[int, ...] = (16, 32, 64, 96)  # of the U-Net, which runs at half the input's resolution
    scale: int = 1  # the frame is area-shrunk by this factor for the network; its logits are upsampled back

    @staticmethod
    def load(path: Path) -> "HandNetConfig":
        try:
            data = json.loads(path.read_text())
            return HandNetConfig(tuple(int(w) for w in data["widths"]), int(data.get("scale", 1)))
        except FileNotFoundError:
            raise PerceptionError(f"{path}: not found (expected the segmenter's config.json)") from None
        except (ValueError, KeyError, TypeError) as e:
            raise PerceptionError(f"{path}: malformed segmenter config ({e}); "
                                  "expected {'widths': [16, 32, ...]}") from None


def _block(cin: int, cout: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, 3, padding=1), nn.GroupNorm(4, cout), nn.ReLU(inplace=True),
                         nn.Conv2d(cout, cout, 3, padding=1), nn.GroupNorm(4, cout), nn.ReLU(inplace=True))


class HandNet(nn.Module):
    """[B, CHANNELS, H, W] (H, W multiples of 16) -> [B, 1, H, W] logits: a U-Net on the half-resolution input,
    its logits upsampled and refined at full resolution together with the full-resolution input (the
    mask's edge to the pixel at a quarter of the cost)."""

    def __init__(self, config: HandNetConfig = HandNetConfig()):
        super().__init__()
        self.config = config
        w = config.widths
        self.down = nn.ModuleList([_block(CHANNELS + PROMPT, w[0])]
                                  + [_block(w[i], w[i + 1]) for i in range(len(w) - 1)])
        self.up = nn.ModuleList([nn.ConvTranspose2d(w[i + 1], w[i], 2, stride=2) for i in range(len(w) - 1)])
        self.merge = nn.ModuleList([_block(2 * w[i], w[i]) for i in range(len(w) - 1)])
        self.head = nn.Conv2d(w[0], 1, 1)
        self.refine = nn.Sequential(nn.Conv2d(CHANNELS + PROMPT + 1, 8, 3, padding=1), nn.ReLU(inplace=True),
                                    nn.Conv2d(8, 1, 1))

    def forward(self, full: torch.Tensor, prompt: torch.Tensor) -> torch.Tensor:
        """full: [B, CHANNELS, H, W] cues in [0, 1]; prompt: [B, 6] skin and sleeve RGB in [0, 1]."""
        full = torch.cat([full, prompt[:, :, None, None].expand(-1, -1, *full.shape[2:])], dim=1)
        coarse = nn.functional.interpolate(self._unet(nn.functional.avg_pool2d(full, 2)), scale_factor=2,
                                           mode="bilinear", align_corners=False)
        return coarse + self.refine(torch.cat([full, coarse], dim=1))

    def _unet(self, x: torch.Tensor) -> torch.Tensor:
        skips = []
        for i, block in enumerate(self.down):
            x = block(x if i == 0 else nn.functional.max_pool2d(x, 2))
            skips.append(x)
        x = skips.pop()
        for i in reversed(range(len(self.up))):
            x = self.merge[i](torch.cat([self.up[i](x), skips.pop()], dim=1))
        return self.head(x)


def likenesses(frame: np.ndarray, albedos) -> np.ndarray:
    """[K, H, W] uint8 per albedo: 255 where the pixel's chromaticity (colour over r + g + b) is the albedo's,
    falling linearly to 0 at NEAR_CHROMA (image_kernels.chroma_likeness)."""
    a = np.asarray(albedos, np.float32)
    normalised = np.stack([v / np.float32(max(float(v.sum()), 1e-3)) for v in a]).astype(np.float32)
    return chroma_likeness(np.ascontiguousarray(frame), normalised, NEAR_CHROMA)


def _change(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d = channel_difference(a, b).astype(np.int32)
    return np.minimum(CHANGE_GAIN * d, 255).astype(np.uint8)


def cues(frames: np.ndarray, appearance: Appearance, every: int = 1) -> np.ndarray:
    """[T, H, W, 7] uint8 network input of one view (CHANNELS); of every `every`-th frame only where told
    (the background is still the whole video's)."""
    colour = ColourSegmenter(appearance)
    prompt = np.stack([lookup(colour.table, f) for f in frames])
    still = background(frames, prompt)
    chosen = range(0, len(frames), every)
    out = np.empty((len(chosen), *frames.shape[1:3], CHANNELS), np.uint8)
    out[..., :3] = frames[::every]
    last = len(frames) - 1
    for i, t in enumerate(chosen):
        f = frames[t]
        out[i, ..., 3], out[i, ..., 4] = likenesses(f, [appearance.skin, appearance.sleeve])
        out[i, ..., 5] = _change(f, still)
        before, after = frames[max(t - TIME_STEP, 0)], frames[min(t + TIME_STEP, last)]
        out[i, ..., 6] = np.maximum(_change(f, before), _change(f, after))
    return out


def shrunk(frames: np.ndarray, scale: int) -> np.ndarray:
    """[T, H / scale, W / scale, ...] of [T, H, W, ...] frames or masks, area-averaged (the frames as given
    for a scale of 1)."""
    if scale == 1:
        return frames
    h, w = frames.shape[1] // scale, frames.shape[2] // scale
    return np.stack([cv2.resize(f, (w, h), interpolation=cv2.INTER_AREA) for f in frames])


def to_tensor(x: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(np.ascontiguousarray(x)).permute(0, 3, 1, 2).float() / 255.0


def prompt_vector(appearance: Appearance) -> np.ndarray:
    return np.array([*appearance.skin, *appearance.sleeve], np.float32)


def save_hand_net(folder: str | Path, model: HandNet, metadata: dict) -> None:
    folder = Path(folder)
    tmp = temporary_folder(folder)
    state = {k: v.detach().contiguous().clone() for k, v in model.state_dict().items()}
    save_file(state, str(tmp / "model.safetensors"), metadata={"format": "tia_drake.hand_net"})
    (tmp / "config.json").write_text(json.dumps({**asdict(model.config), **metadata}, indent=1) + "\n")
    for f in tmp.iterdir():
        os.chmod(f, 0o644)
    replace_folder(tmp, folder)


def load_hand_net(folder: str | Path) -> HandNet:
    folder = Path(folder)
    if not folder.is_dir():
        raise PerceptionError(f"{folder}: segmenter folder not found (expected model.safetensors and config.json)")
    model = HandNet(HandNetConfig.load(folder / "config.json"))
    try:
        weights = load_file(str(folder / "model.safetensors"))
    except (SafetensorError, OSError, ValueError, FileNotFoundError) as e:
        raise PerceptionError(f"{folder / 'model.safetensors'}: not readable safetensors weights ({e})") from None
    try:
        model.load_state_dict(weights)
    except RuntimeError as e:
        raise PerceptionError(f"{folder}: the weights do not fit config.json ({str(e).splitlines()[0]})") from None
    return model.eval()


def export_hand_net(model: HandNet) -> bytes:
    """The network as ONNX bytes, any batch and size (multiples of 16)."""
    f = io.BytesIO()
    example = (torch.zeros(1, CHANNELS, 64, 64), torch.zeros(1, PROMPT))
    axes = {"full": {0: "batch", 2: "height", 3: "width"}, "prompt": {0: "batch"},
            "logits": {0: "batch", 2: "height", 3: "width"}}
    with torch.no_grad(), warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the TorchScript exporter's deprecation, as policy/onnx_sampler.py's
        torch.onnx.export(model.eval(), example, f, dynamo=False, input_names=["full", "prompt"],
                          output_names=["logits"], dynamic_axes=axes, opset_version=18)
    return f.getvalue()


def weights_digest(folder: str | Path) -> str:
    """The sha256 of a segmenter's weights: what its exported network and session are cached by."""
    return hashlib.sha256((Path(folder) / "model.safetensors").read_bytes()).hexdigest()


def export_cache() -> Path:
    """Where exported segmenters are kept between runs: $TIA_DRAKE_CACHE, else ~/.cache/tia_drake (XDG)."""
    if os.environ.get("TIA_DRAKE_CACHE"):
        return Path(os.environ["TIA_DRAKE_CACHE"])
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "tia_drake"


def exported_path(weights_sha: str) -> Path:
    """Where the ONNX export of the segmenter with these weights is kept (by their digest and torch's version)."""
    return export_cache() / f"hand_net-{weights_sha[:20]}-torch{torch.__version__}.onnx"


@functools.lru_cache(maxsize=4)
def _session(folder: str, weights_sha: str, threads: int) -> onnxruntime.InferenceSession:
    """One onnxruntime session per segmenter and process (every episode's segmenter shares it), from the export
    kept between runs (exporting takes about 1.5 s); a missing, torn or corrupt copy is exported again."""
    options = onnxruntime.SessionOptions()
    options.intra_op_num_threads = threads
    options.inter_op_num_threads = 1
    options.log_severity_level = 3
    path = exported_path(weights_sha)
    try:
        return onnxruntime.InferenceSession(path.read_bytes(), options, providers=["CPUExecutionProvider"])
    except Exception:  # noqa: BLE001 - onnxruntime's errors derive from Exception alone; any unreadable copy is redone
        pass
    data = export_hand_net(load_hand_net(folder))
    try:
        write_atomic(path, data)
    except OSError:
        pass  # a read-only home: each run exports (slower, the same network)
    return onnxruntime.InferenceSession(data, options, providers=["CPUExecutionProvider"])


class LearnedSegmenter:
    """SegmentationBackend of a trained HandNet, prompted like the colour model, run by onnxruntime (1.6x
    torch's speed on these small convolutions; docs/decisions.md). Of the network's mask, the regions of which
    under `moving_fraction` differs from the background are left out (a wooden board the colour of the
    person's skin)."""

    def __init__(self, folder: str | Path, appearance: Appearance, batch: int = 4, moving_fraction: float = 0.3,
                 runtime: str = "onnx"):
        self.model, self.appearance, self.batch = load_hand_net(folder), appearance, batch
        self.moving_fraction = moving_fraction
        self.session = None  # runtime "torch": the module itself (benchmarks/hand_mask_speed.py compares them)
        if runtime == "onnx":
            self.session = _session(str(Path(folder).resolve()), weights_digest(folder), torch.get_num_threads())
        elif runtime != "torch":
            raise PerceptionError(f"segmenter runtime {runtime!r}: expected onnx or torch")

    def _logits(self, chunk: np.ndarray, prompt: np.ndarray) -> torch.Tensor:
        if self.session is None:
            return self.model(to_tensor(chunk), torch.from_numpy(prompt))
        return torch.from_numpy(self.session.run(None, {"full": to_tensor(chunk).numpy(), "prompt": prompt})[0])

    @torch.no_grad()
    def hand_masks(self, frames: np.ndarray) -> np.ndarray:
        """[T, H, W] bool of frames [T, H, W, 3]: the network at its config's scale, its logits upsampled to
        the frames' size."""
        x = cues(shrunk(frames, self.model.config.scale), self.appearance)
        h, w = x.shape[1:3]
        ph, pw = (-h) % 16, (-w) % 16
        out = []
        prompt = prompt_vector(self.appearance)[None]
        for i in range(0, len(x), self.batch):
            chunk = np.pad(x[i:i + self.batch], ((0, 0), (0, ph), (0, pw), (0, 0)), mode="edge")
            logits = self._logits(chunk, np.repeat(prompt, len(chunk), axis=0))[:, :, :h, :w]
            if (h, w) != frames.shape[1:3]:
                logits = nn.functional.interpolate(logits, size=frames.shape[1:3], mode="bilinear", align_corners=False)
            out.append((logits[:, 0] > 0).numpy())
        changed = x[..., 5] > CHANGE_GAIN * MOVING_LEVELS
        size = frames.shape[2], frames.shape[1]
        return np.stack([attached_to_arm(moving_parts(m, cv2.resize(c.astype(np.uint8), size,
                                                                    interpolation=cv2.INTER_NEAREST) > 0,
                                                      self.moving_fraction))
                         for m, c in zip(np.concatenate(out), changed)])
