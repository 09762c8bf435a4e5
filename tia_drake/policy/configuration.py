"""The diffusion policy's one typed config: model size, observation/action horizons, noise schedule, training.

Defaults follow Chi et al.'s CNN diffusion policy (horizon 16, 2 observation steps, 8 action
steps executed, DDPM training with 100 ``squaredcos_cap_v2`` steps, DDIM inference, EMA, AdamW
with cosine warm-up), sized for a 2-core CPU: a compact image encoder and a 1-D U-Net with
down dims 64/128/256. Saved as ``config.json`` beside every checkpoint; loading rejects a file
that names an unknown field or an inconsistent value, naming it.
"""

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path

from tia_drake.config import ConfigError, check_finite, load_config


@dataclass
class PolicyConfig:
    # observation / action
    image_size: int = 128  # dataset images are image_size x image_size RGB
    crop_fraction: float = 0.9  # random crop (training) / centre crop (inference) side, as a fraction
    # embodiment-mask augmentation (policy/augmentation.py): the share of training samples that get 1..arm_mask_max
    # arm-like black silhouettes pasted in, so a robot arm's black mask at deployment reads like the human's
    arm_mask_probability: float = 0.0
    arm_mask_max: int = 2
    # proprio noise (training only): Gaussian noise of this std (m) on every observed tool position. Without it a
    # policy can read where the demonstrator is heading from the proprio alone and never learn to look: the
    # hammer policy's strike point did not move when its images were swapped with another episode's
    proprio_noise_m: float = 0.0
    # sampling weight of the windows whose "now" is one of an episode's first n_action_steps steps (1: uniform).
    # Demonstrations that all start from one pose differ there only in what the image shows (where the nail
    # is); later the motion so far already says where it goes, so those first decisions are rare in a batch
    start_weight: float = 1.0
    # windows with a step whose tool fit scored under this two-view IoU (the dataset's fit_iou) are not trained on
    min_fit_iou: float = 0.0
    proprio_dim: int = 9  # X_TaskTool as [xyz, rotation_6d]
    action_dim: int = 9  # X_TaskTool actions, same layout
    horizon: int = 16  # action steps predicted per inference
    n_obs_steps: int = 2  # observation steps the policy conditions on
    # the newest observation steps whose image is encoded (None: all n_obs_steps); the tool pose of every
    # observation step is still given, and with it the motion, so the older images add little but their cost
    image_obs_steps: int | None = None
    n_action_steps: int = 8  # predicted steps executed before the next inference
    step_dt: float = 0.1  # seconds between steps (10 Hz)
    # model
    # ResNet stages (GroupNorm) after a stride-2 stem, then a spatial softmax over the last map's keypoints
    encoder_channels: list[int] = field(default_factory=lambda: [32, 64, 64, 64])
    encoder_strides: list[int] = field(default_factory=lambda: [2, 2, 1, 1])
    # the encoder sees the crop average-pooled by this factor (a quarter of the pixels at 2)
    encoder_downsample: int = 1
    image_feature_dim: int = 64  # keypoints of the spatial softmax (2 numbers each) are projected to this
    # the denoiser: unet (Chi's 1-D convolutional U-Net) | mlp (residual blocks on the flattened action horizon,
    # each FiLM-conditioned as the U-Net's are): a tenth of the U-Net's operators, which on a CPU cost more
    # than their arithmetic, so each DDIM step and each training step is cheaper
    denoiser: str = "unet"
    down_dims: list[int] = field(default_factory=lambda: [64, 128, 256])  # 1-D U-Net channel widths
    mlp_width: int = 512  # the mlp denoiser's hidden width
    mlp_depth: int = 4  # its residual blocks
    kernel_size: int = 3  # 1-D convolution kernel (Chi's is 5; 3 is cheaper on a CPU)
    n_groups: int = 8  # GroupNorm groups in the U-Net
    diffusion_step_embed_dim: int = 128  # sinusoidal timestep embedding size
    # noise schedule (diffusers)
    num_train_timesteps: int = 100  # DDPM steps in training
    beta_schedule: str = "squaredcos_cap_v2"  # DDPM / DDIM beta schedule
    num_inference_steps: int = 10  # DDIM steps at inference
    # where those steps sit in the training timesteps (diffusers): leading starts at T - T/n (1 step: t = 0, a
    # network asked to clean pure noise as if it were clean), trailing at T - 1, which few steps need
    timestep_spacing: str = "leading"
    # what the U-Net predicts: sample (the clean actions) | epsilon (the noise, Chi's default); sample learns
    # usable actions in far fewer steps
    prediction_type: str = "sample"
    # training
    batch_size: int = 64  # samples per optimiser step
    learning_rate: float = 1.0e-4  # AdamW peak learning rate
    weight_decay: float = 1.0e-6  # AdamW weight decay
    warmup_steps: int = 200  # linear warm-up before the cosine decay
    train_steps: int = 2000  # optimiser steps in total
    ema_decay: float = 0.995  # EMA of the weights used for evaluation and checkpoints
    val_fraction: float = 0.1  # episodes held out for validation
    checkpoint_every: int = 250  # optimiser steps between checkpoints
    seed: int = 0  # seeds initialisation, batches, crops and noise
    torch_threads: int = 2  # torch.set_num_threads for training and inference

    def __post_init__(self):  # configs built in code (dataclasses.replace, tests) are checked as loaded ones are
        self.validate()

    def validate(self) -> "PolicyConfig":
        """Raises ConfigError naming the first field with a wrong or inconsistent value."""
        def check(ok: bool, name: str, expected: str):
            if not ok:
                raise ConfigError(f"{name}: expected {expected}, got {getattr(self, name)!r}")

        check_finite(self)

        check(self.image_size >= 16, "image_size", ">= 16 pixels")
        check(0.5 <= self.crop_fraction <= 1.0, "crop_fraction", "in [0.5, 1]")
        check(0.0 <= self.arm_mask_probability <= 1.0, "arm_mask_probability", "in [0, 1]")
        check(self.arm_mask_max >= 1, "arm_mask_max", ">= 1 silhouette")
        check(0.0 <= self.proprio_noise_m <= 0.2, "proprio_noise_m", "in [0, 0.2] m")
        check(self.start_weight > 0, "start_weight", "> 0 (1: uniform sampling)")
        check(0.0 <= self.min_fit_iou < 1.0, "min_fit_iou", "in [0, 1) (0: every step)")
        check(self.proprio_dim == 9 and self.action_dim == 9, "action_dim", "9 (xyz + rotation_6d), like proprio_dim")
        check(self.n_obs_steps >= 1, "n_obs_steps", ">= 1")
        check(self.horizon >= self.n_obs_steps + self.n_action_steps - 1, "horizon",
              f">= n_obs_steps + n_action_steps - 1 = {self.n_obs_steps + self.n_action_steps - 1}")
        check(self.n_action_steps >= 1, "n_action_steps", ">= 1")
        check(self.image_obs_steps is None or 1 <= self.image_obs_steps <= self.n_obs_steps, "image_obs_steps",
              f"null (all) or 1..n_obs_steps ({self.n_obs_steps})")
        check(self.denoiser in ("unet", "mlp"), "denoiser", "unet | mlp")
        check(self.mlp_width >= 16 and self.mlp_depth >= 1, "mlp_width", "a width >= 16 and mlp_depth >= 1 blocks")
        check(self.denoiser != "unet" or self.horizon % (2 ** (len(self.down_dims) - 1)) == 0, "horizon",
              f"divisible by 2^(len(down_dims)-1) = {2 ** (len(self.down_dims) - 1)} (the U-Net halves it)")
        check(len(self.down_dims) >= 2 and all(d % self.n_groups == 0 for d in self.down_dims), "down_dims",
              f"two or more widths divisible by n_groups={self.n_groups}")
        check(len(self.encoder_channels) >= 1 and all(c % 8 == 0 for c in self.encoder_channels), "encoder_channels",
              "widths divisible by 8 (GroupNorm)")
        check(len(self.encoder_strides) == len(self.encoder_channels)
              and all(v in (1, 2) for v in self.encoder_strides),
              "encoder_strides", f"one stride (1 or 2) per encoder stage ({len(self.encoder_channels)})")
        check(self.encoder_downsample in (1, 2, 4) and self.crop_size // self.encoder_downsample >= 8,
              "encoder_downsample", "1, 2 or 4, leaving the encoder at least 8 pixels")
        check(self.kernel_size % 2 == 1, "kernel_size", "an odd number")
        check(self.beta_schedule in ("squaredcos_cap_v2", "linear", "scaled_linear"), "beta_schedule",
              "squaredcos_cap_v2 | linear | scaled_linear")
        check(self.timestep_spacing in ("leading", "trailing"), "timestep_spacing", "leading | trailing")
        check(self.prediction_type in ("epsilon", "sample"), "prediction_type", "epsilon | sample")
        check(1 <= self.num_inference_steps <= self.num_train_timesteps, "num_inference_steps",
              f"1..num_train_timesteps ({self.num_train_timesteps})")
        check(0.0 <= self.val_fraction < 0.5, "val_fraction", "in [0, 0.5)")
        check(0.0 < self.ema_decay < 1.0, "ema_decay", "in (0, 1)")
        check(self.batch_size >= 1 and self.train_steps >= 1 and self.checkpoint_every >= 1, "train_steps",
              "positive batch_size, train_steps and checkpoint_every")
        check(self.step_dt > 0, "step_dt", "> 0 s")
        check(0 <= self.seed < 2**32, "seed", "0 <= seed < 2^32")
        return self

    @property
    def image_steps(self) -> int:
        """How many of the newest observation steps have their image encoded."""
        return self.n_obs_steps if self.image_obs_steps is None else self.image_obs_steps

    @property
    def crop_size(self) -> int:
        return int(round(self.image_size * self.crop_fraction))

    def to_json(self) -> str:
        return json.dumps(dataclasses.asdict(self), indent=1)

    @classmethod
    def from_json(cls, text: str, where: str = "config.json") -> "PolicyConfig":
        return load_config(cls, text=text, where=where)

    @classmethod
    def load(cls, path: str | Path) -> "PolicyConfig":
        return load_config(cls, path=path)
