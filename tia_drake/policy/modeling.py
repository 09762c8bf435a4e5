"""The CNN diffusion policy (Chi et al. 2023), compact enough for a 2-core CPU.

Shapes: B batch, To observation steps, T horizon, H = W image side, D = 9 (xyz + rotation_6d).

* ``ImageEncoder``: [B, 3, h, w] -> [B, F]. A small ResNet (GroupNorm, so batch statistics
  never leak between train and eval) ending in a spatial softmax: each of K feature maps
  becomes the expected (x, y) of its activation, a keypoint, and 2K numbers are projected to F.
* ``ConditionalUnet1D``: noisy actions [B, T, D] + diffusion step [B] + global condition [B, C]
  -> predicted noise or clean actions [B, T, D]; every residual block is FiLM-conditioned (scale
  and bias from the condition), channels ``down_dims``, the time axis halved at each level.
  ``films`` and ``denoise`` split that in two, so sampling computes the FiLM terms of all DDIM
  steps in one batch (13 small matmuls, not 130).
* ``FilmMlp``: the same interface on the flattened horizon, ``mlp_depth`` FiLM-conditioned residual
  blocks of ``mlp_width`` (config ``denoiser: mlp``).
* ``DiffusionPolicy``: the encoder, the denoiser (U-Net or mlp), the normaliser (positions to [-1, 1], rotation_6d
  left as is) and the noise schedulers from ``diffusers`` (DDPM for training, DDIM for sampling,
  same betas). ``compute_loss(batch)`` and ``predict_action(obs)``, as in diffusion_policy.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from diffusers import DDIMScheduler, DDPMScheduler
from torch import nn

from tia_drake.policy.configuration import PolicyConfig
from tia_drake.policy.onnx_sampler import OnnxSampler


def _group_norm(channels: int, groups: int = 8) -> nn.GroupNorm:
    return nn.GroupNorm(min(groups, channels), channels)


class ResidualBlock2d(nn.Module):
    def __init__(self, c_in: int, c_out: int, stride: int):
        super().__init__()
        self.conv1 = nn.Conv2d(c_in, c_out, 3, stride, 1, bias=False)
        self.norm1 = _group_norm(c_out)
        self.conv2 = nn.Conv2d(c_out, c_out, 3, 1, 1, bias=False)
        self.norm2 = _group_norm(c_out)
        self.skip = (nn.Identity() if stride == 1 and c_in == c_out else
                     nn.Sequential(nn.Conv2d(c_in, c_out, 1, stride, bias=False), _group_norm(c_out)))

    def forward(self, x):
        y = F.relu(self.norm1(self.conv1(x)))
        return F.relu(self.norm2(self.conv2(y)) + self.skip(x))


class SpatialSoftmax(nn.Module):
    """[B, C, h, w] -> [B, 2K]: expected image coordinates (in [-1, 1]) of K learned feature maps."""

    def __init__(self, channels: int, keypoints: int):
        super().__init__()
        self.project = nn.Conv2d(channels, keypoints, 1)

    def forward(self, x):
        b, _, h, w = x.shape
        maps = self.project(x).flatten(2).softmax(dim=-1)  # [B, K, h*w]
        ys, xs = torch.meshgrid(torch.linspace(-1, 1, h, device=x.device), torch.linspace(-1, 1, w, device=x.device),
                                indexing="ij")
        grid = torch.stack([xs.reshape(-1), ys.reshape(-1)], dim=-1)  # [h*w, 2]
        return (maps @ grid).reshape(b, -1)  # [B, 2K]


class ImageEncoder(nn.Module):
    def __init__(self, channels: list[int], strides: list[int], feature_dim: int):
        super().__init__()
        self.stem = nn.Sequential(nn.Conv2d(3, channels[0], 5, 2, 2, bias=False), _group_norm(channels[0]), nn.ReLU())
        blocks, c = [], channels[0]
        for c_out, stride in zip(channels, strides):
            blocks.append(ResidualBlock2d(c, c_out, stride))
            c = c_out
        self.blocks = nn.Sequential(*blocks)
        self.keypoints = SpatialSoftmax(c, feature_dim // 2)
        self.out = nn.Linear(2 * (feature_dim // 2), feature_dim)

    def forward(self, image):  # [B, 3, h, w] in [-1, 1]
        return self.out(self.keypoints(self.blocks(self.stem(image))))


class SinusoidalStepEmbedding(nn.Module):
    def __init__(self, dim: int):
        super().__init__()
        self.dim = dim

    def forward(self, t):  # [B] -> [B, dim]
        half = self.dim // 2
        freqs = torch.exp(-math.log(10000.0) * torch.arange(half, device=t.device) / (half - 1))
        angles = t.float()[:, None] * freqs[None, :]
        return torch.cat([angles.sin(), angles.cos()], dim=-1)


class Conv1dBlock(nn.Sequential):
    def __init__(self, c_in: int, c_out: int, kernel: int, groups: int):
        super().__init__(nn.Conv1d(c_in, c_out, kernel, padding=kernel // 2), nn.GroupNorm(groups, c_out), nn.Mish())


class ConditionalResidualBlock1d(nn.Module):
    """Two conv blocks; the condition sets a per-channel scale and bias between them (FiLM)."""

    def __init__(self, c_in: int, c_out: int, cond_dim: int, kernel: int, groups: int):
        super().__init__()
        self.block1 = Conv1dBlock(c_in, c_out, kernel, groups)
        self.block2 = Conv1dBlock(c_out, c_out, kernel, groups)
        self.film = nn.Sequential(nn.Mish(), nn.Linear(cond_dim, 2 * c_out))
        self.skip = nn.Conv1d(c_in, c_out, 1) if c_in != c_out else nn.Identity()

    def forward(self, x, film):  # x [B, C, T], film [B, 2 C_out] = self.film(cond)
        scale, bias = film.unsqueeze(-1).chunk(2, dim=1)
        y = self.block1(x) * scale + bias
        return self.block2(y) + self.skip(x)


class FilmDenoiser(nn.Module):
    """What both denoisers share: the diffusion step's embedding, and the FiLM terms of every conditioned block
    (`films`) apart from the denoising itself (`denoise`, the subclass's)."""

    def __init__(self, step_embed_dim: int):
        super().__init__()
        self.step_encoder = nn.Sequential(SinusoidalStepEmbedding(step_embed_dim),
                                          nn.Linear(step_embed_dim, 4 * step_embed_dim), nn.Mish(),
                                          nn.Linear(4 * step_embed_dim, step_embed_dim))

    def conditional_blocks(self) -> list[nn.Module]:  # each with a .film: cond -> its scale and bias
        raise NotImplementedError

    def films(self, timestep, global_cond):  # [N], [N, C] -> [N, sum of 2 C_out]: every block's FiLM scale and bias
        cond = torch.cat([self.step_encoder(timestep), global_cond], dim=-1)
        return torch.cat([block.film(cond) for block in self.conditional_blocks()], dim=-1)

    def denoise(self, sample, films):  # [B, T, D], [B, sum of 2 C_out] -> [B, T, D]
        raise NotImplementedError

    def forward(self, sample, timestep, global_cond):  # [B, T, D], [B], [B, C] -> [B, T, D]
        return self.denoise(sample, self.films(timestep, global_cond))


class ConditionalUnet1D(FilmDenoiser):
    def __init__(self, action_dim: int, global_cond_dim: int, down_dims: list[int], kernel: int, groups: int,
                 step_embed_dim: int):
        super().__init__(step_embed_dim)
        cond = step_embed_dim + global_cond_dim
        dims = [action_dim] + list(down_dims)
        self.down = nn.ModuleList()
        for k, (a, b) in enumerate(zip(dims[:-1], dims[1:])):
            last = k == len(dims) - 2
            self.down.append(nn.ModuleList([ConditionalResidualBlock1d(a, b, cond, kernel, groups),
                                            ConditionalResidualBlock1d(b, b, cond, kernel, groups),
                                            nn.Identity() if last else nn.Conv1d(b, b, 3, 2, 1)]))
        mid = dims[-1]
        self.mid = nn.ModuleList([ConditionalResidualBlock1d(mid, mid, cond, kernel, groups) for _ in range(2)])
        self.up = nn.ModuleList()
        for k, (a, b) in enumerate(reversed(list(zip(dims[1:-1], dims[2:])))):
            self.up.append(nn.ModuleList([ConditionalResidualBlock1d(2 * b, a, cond, kernel, groups),
                                          ConditionalResidualBlock1d(a, a, cond, kernel, groups),
                                          nn.ConvTranspose1d(a, a, 4, 2, 1)]))
        self.final = nn.Sequential(Conv1dBlock(dims[1], dims[1], kernel, groups), nn.Conv1d(dims[1], action_dim, 1))

    def conditional_blocks(self) -> list[ConditionalResidualBlock1d]:
        return [m for m in self.modules() if isinstance(m, ConditionalResidualBlock1d)]

    def denoise(self, sample, films):  # [B, T, D], [B, sum of 2 C_out] -> [B, T, D]
        sizes = [2 * block.block1[0].out_channels for block in self.conditional_blocks()]
        film = iter(films.split(sizes, dim=-1))  # same order as conditional_blocks(): down, mid, up
        x = sample.transpose(1, 2)  # [B, D, T]
        skips = []
        for res1, res2, down in self.down:
            x = res2(res1(x, next(film)), next(film))
            skips.append(x)
            x = down(x)
        for block in self.mid:
            x = block(x, next(film))
        for res1, res2, up in self.up:
            x = res2(res1(torch.cat([x, skips.pop()], dim=1), next(film)), next(film))
            x = up(x)
        return self.final(x).transpose(1, 2)


class FilmMlpBlock(nn.Module):
    """h + fc2(Mish(fc1(LayerNorm(h)) * scale + bias)), the scale and bias from the condition (FiLM)."""

    def __init__(self, width: int, cond_dim: int):
        super().__init__()
        self.norm = nn.LayerNorm(width)
        self.fc1 = nn.Linear(width, width)
        self.act = nn.Mish()
        self.fc2 = nn.Linear(width, width)
        self.film = nn.Sequential(nn.Mish(), nn.Linear(cond_dim, 2 * width))

    def forward(self, h, film):  # h [B, W], film [B, 2 W] = self.film(cond)
        scale, bias = film.chunk(2, dim=-1)
        return h + self.fc2(self.act(self.fc1(self.norm(h)) * scale + bias))


class FilmMlp(FilmDenoiser):
    """The U-Net's interface (films, denoise) on the action horizon flattened: [B, T, D] -> [B, T * D] -> width,
    `depth` FiLM blocks, back to [B, T, D]."""

    def __init__(self, action_dim: int, horizon: int, global_cond_dim: int, width: int, depth: int,
                 step_embed_dim: int):
        super().__init__(step_embed_dim)
        self.shape = (horizon, action_dim)
        self.inp = nn.Linear(horizon * action_dim, width)
        self.blocks = nn.ModuleList([FilmMlpBlock(width, step_embed_dim + global_cond_dim) for _ in range(depth)])
        self.out = nn.Sequential(nn.LayerNorm(width), nn.Linear(width, horizon * action_dim))

    def conditional_blocks(self) -> list[FilmMlpBlock]:
        return list(self.blocks)

    def denoise(self, sample, films):  # [B, T, D], [B, depth * 2 W] -> [B, T, D]
        h = self.inp(sample.flatten(1))
        for block, film in zip(self.blocks, films.chunk(len(self.blocks), dim=-1)):
            h = block(h, film)
        return self.out(h).reshape(-1, *self.shape)


class DiffusionPolicy(nn.Module):
    """Masked image + tool pose history -> a horizon of X_TaskTool actions.

    Batches: ``image`` [B, To, H, W, 3] uint8, ``tool_pose`` [B, To, 9], ``action`` [B, T, 9]
    (poses in the task frame, unnormalised). The normaliser lives in buffers, so it is saved
    and loaded with the weights.
    """

    def __init__(self, config: PolicyConfig):
        super().__init__()
        self.config = config
        self.encoder = ImageEncoder(config.encoder_channels, config.encoder_strides, config.image_feature_dim)
        self.cond_dim = config.image_steps * config.image_feature_dim + config.n_obs_steps * config.proprio_dim
        if config.denoiser == "unet":  # named unet in the weights, as every checkpoint before the mlp has it
            self.unet = ConditionalUnet1D(config.action_dim, self.cond_dim, config.down_dims, config.kernel_size,
                                          config.n_groups, config.diffusion_step_embed_dim)
        else:
            self.mlp = FilmMlp(config.action_dim, config.horizon, self.cond_dim, config.mlp_width, config.mlp_depth,
                               config.diffusion_step_embed_dim)
        # xyz of actions and proprio share one box: p -> 2 (p - low) / (high - low) - 1
        self.register_buffer("position_low", -torch.ones(3))
        self.register_buffer("position_high", torch.ones(3))
        kwargs = dict(num_train_timesteps=config.num_train_timesteps, beta_schedule=config.beta_schedule,
                      clip_sample=True, prediction_type=config.prediction_type)
        self.train_scheduler = DDPMScheduler(**kwargs)
        self.sample_scheduler = DDIMScheduler(**kwargs, timestep_spacing=config.timestep_spacing)
        self._sampler = None  # the onnxruntime sampler for deployment (prepare_inference)
        self._plan = None  # DDIM timesteps and alphas (ddim_plan), computed on first use

    @property
    def denoiser(self) -> nn.Module:
        """The network that maps noisy actions to clean ones (films / denoise): the U-Net or the mlp."""
        return self.unet if self.config.denoiser == "unet" else self.mlp

    def prepare_inference(self) -> "DiffusionPolicy":
        """Eval mode, and the whole sampler of one observation exported to onnxruntime (policy/onnx_sampler.py),
        which predict_action then runs for batch 1: the same function to float rounding, deterministic."""
        self.eval()
        if self.position_low.device.type == "cpu":  # on a GPU, predict_action stays in torch
            self._sampler = OnnxSampler(self, self.config.torch_threads)
        return self

    # ---- normaliser --------------------------------------------------------------------------
    def set_normalizer(self, low, high) -> None:
        low, high = torch.as_tensor(low, dtype=torch.float32), torch.as_tensor(high, dtype=torch.float32)
        span = torch.clamp(high - low, min=1e-3)  # a constant axis still maps to a finite range
        centre = 0.5 * (high + low)
        self.position_low.copy_(centre - 0.5 * span)
        self.position_high.copy_(centre + 0.5 * span)

    def normalize(self, pose9):
        p = 2.0 * (pose9[..., :3] - self.position_low) / (self.position_high - self.position_low) - 1.0
        return torch.cat([p, pose9[..., 3:]], dim=-1)

    def unnormalize(self, pose9):
        p = (pose9[..., :3] + 1.0) * 0.5 * (self.position_high - self.position_low) + self.position_low
        return torch.cat([p, pose9[..., 3:]], dim=-1)

    # ---- observations ------------------------------------------------------------------------
    def _images(self, image, generator=None):
        """[B, To, H, W, 3] uint8 -> [B*To, 3, c, c] in [-1, 1]: a random crop in training, centred otherwise."""
        b, to, h, w, _ = image.shape
        c = self.config.crop_size
        x = image.reshape(b * to, h, w, 3).permute(0, 3, 1, 2).float() / 127.5 - 1.0
        if self.training and c < h:
            top = torch.randint(0, h - c + 1, (b * to,), generator=generator)
            left = torch.randint(0, w - c + 1, (b * to,), generator=generator)
            return torch.stack([x[i, :, top[i]:top[i] + c, left[i]:left[i] + c] for i in range(b * to)])
        top, left = (h - c) // 2, (w - c) // 2
        return x[:, :, top:top + c, left:left + c]

    def encode(self, x):  # [N, 3, c, c] in [-1, 1] -> [N, F]
        k = self.config.encoder_downsample
        return self.encoder(F.avg_pool2d(x, k) if k > 1 else x)

    def condition(self, image, tool_pose, generator=None):  # -> [B, Ti * F + To * 9]
        k = self.config.image_steps
        features = self.encode(self._images(image[:, -k:], generator))
        return self.join_condition(features, tool_pose)

    def join_condition(self, features, tool_pose):  # [B * Ti, F], [B, To, 9] -> [B, Ti * F + To * 9]
        b, to = tool_pose.shape[:2]
        features = features.reshape(b, self.config.image_steps, -1)
        proprio = self.normalize(tool_pose)
        if self.config.image_steps == to:  # per step [F, 9], the layout of every checkpoint before image_obs_steps
            return torch.cat([features, proprio], dim=-1).reshape(b, -1)
        return torch.cat([features.reshape(b, -1), proprio.reshape(b, -1)], dim=-1)

    # ---- training and inference --------------------------------------------------------------
    def compute_loss(self, batch: dict, generator=None):
        cond = self.condition(batch["image"], batch["tool_pose"], generator)
        actions = self.normalize(batch["action"])
        # drawn on the CPU (the generators are CPU ones), so a seed gives the same draws on any device
        noise = torch.randn(actions.shape, generator=generator).to(actions.device)
        t = torch.randint(0, self.config.num_train_timesteps, (actions.shape[0],), generator=generator)
        t = t.to(actions.device)
        noisy = self.train_scheduler.add_noise(actions, noise, t)
        target = noise if self.config.prediction_type == "epsilon" else actions
        return F.mse_loss(self.denoiser(noisy, t, cond), target)

    def ddim_plan(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(timesteps, alpha_bar_t, alpha_bar_prev) of the DDIM sampler, from diffusers' scheduler.

        The schedule (betas, timestep spacing, the final alpha) is diffusers'; ``predict_action``
        applies its deterministic (eta = 0) update with these numbers instead of calling
        ``DDIMScheduler.step``, whose per-call bookkeeping cost 3 of the 40 ms budget here. A test
        checks the two agree.
        """
        s = self.sample_scheduler
        s.set_timesteps(self.config.num_inference_steps)
        steps = s.timesteps.clone()
        prev = steps - s.config.num_train_timesteps // s.num_inference_steps
        alpha = s.alphas_cumprod[steps]
        alpha_prev = torch.where(prev >= 0, s.alphas_cumprod[prev.clamp(min=0)], s.final_alpha_cumprod)
        return steps, alpha, alpha_prev

    def ddim_step(self, output, x, alpha, alpha_prev):
        """One deterministic DDIM step from the network output at x (DDIMScheduler.step, eta = 0)."""
        if self.config.prediction_type == "sample":
            x0, eps = output, (x - alpha.sqrt() * output) / (1.0 - alpha).sqrt()
        else:
            x0, eps = (x - (1.0 - alpha).sqrt() * output) / alpha.sqrt(), output
        r = self.sample_scheduler.config.clip_sample_range
        return alpha_prev.sqrt() * x0.clamp(-r, r) + (1.0 - alpha_prev).sqrt() * eps

    @torch.no_grad()
    def predict_action(self, image, tool_pose, generator=None):
        """[B, To, H, W, 3], [B, To, 9] -> [B, T, 9] unnormalised; steps To-1 .. To-2+n_action are the ones to run."""
        b = tool_pose.shape[0]
        if self._sampler is not None and b == 1:
            noise = torch.randn((1, self.config.horizon, self.config.action_dim), generator=generator)
            return self._sampler(image, tool_pose, noise)
        device = self.position_low.device
        cond = self.condition(image.to(device), tool_pose.to(device))
        x = torch.randn((b, self.config.horizon, self.config.action_dim), generator=generator).to(device)
        if self._plan is None:
            self._plan = self.ddim_plan()
        steps, alpha, alpha_prev = self._plan
        films = self.denoiser.films(steps.to(device).repeat_interleave(b), cond.repeat(len(steps), 1))
        films = films.reshape(len(steps), b, -1)
        for k in range(len(steps)):
            x = self.ddim_step(self.denoiser.denoise(x, films[k]), x, alpha[k], alpha_prev[k])
        return self.unnormalize(x).cpu()
