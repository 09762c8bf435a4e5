"""The deployment sampler: a policy's whole DDIM sampling of one observation as one onnxruntime graph.

``OnnxSampler(model)(image, tool_pose, noise)`` computes what ``DiffusionPolicy.predict_action`` computes for
batch 1 from the same starting noise (the encoder, every step's FiLM terms, the deterministic DDIM loop
unrolled, the unnormaliser), to float rounding. The sampling loop runs inside onnxruntime, so the small
operators of the 1-D U-Net do not each pay torch's per-call cost.
"""

from __future__ import annotations

import copy
import io
import warnings

import numpy as np
import onnxruntime
import torch
import torch.nn.functional as F
from torch import nn


class _ExpMish(nn.Module):
    """Mish as x tanh(log(1 + e^x)): onnxruntime's Softplus kernel costs ten times its Exp, Add and Log here."""

    def forward(self, x):
        return x * torch.tanh(torch.log(torch.exp(x) + 1.0))  # e^x -> inf gives tanh(inf) = 1: x, as Mish


class _Conv1dAs2d(nn.Module):
    """A 1-D (transposed) convolution as a 2-D one of height 1, which onnxruntime runs in its blocked
    (NCHWc) kernels, two to three times faster than its 1-D path for the U-Net's widths."""

    def __init__(self, conv: nn.Conv1d | nn.ConvTranspose1d):
        super().__init__()
        self.transposed = isinstance(conv, nn.ConvTranspose1d)
        self.weight = nn.Parameter(conv.weight.detach().unsqueeze(2))
        self.bias = conv.bias
        self.stride, self.padding, self.out_channels = (1, conv.stride[0]), (0, conv.padding[0]), conv.out_channels

    def forward(self, x):
        conv = F.conv_transpose2d if self.transposed else F.conv2d
        return conv(x.unsqueeze(2), self.weight, self.bias, self.stride, self.padding).squeeze(2)


def _for_export(module: nn.Module) -> nn.Module:
    """A copy computing the same function with the operators above in place of Mish and 1-D convolutions."""
    module = copy.deepcopy(module)
    for parent in list(module.modules()):
        for name, child in parent.named_children():
            if isinstance(child, nn.Mish):
                setattr(parent, name, _ExpMish())
            elif isinstance(child, (nn.Conv1d, nn.ConvTranspose1d)):
                setattr(parent, name, _Conv1dAs2d(child))
    return module


class _Sampler(nn.Module):
    """[1, To, H, W, 3] uint8, [1, To, 9], [1, T, 9] noise -> [1, T, 9] actions (predict_action, unrolled)."""

    def __init__(self, model):
        super().__init__()
        self.model = model
        self.steps, self.alpha, self.alpha_prev = model.ddim_plan()

    def forward(self, image, tool_pose, noise):
        m, c = self.model, self.model.config
        # the crop's bounds as constants: a window sliced at bounds traced from the input's shape exports wrongly
        side, crop = c.image_size, c.crop_size
        top = (side - crop) // 2
        x = image[0, c.n_obs_steps - c.image_steps:].permute(0, 3, 1, 2).float() / 127.5 - 1.0
        cond = m.join_condition(m.encode(x[:, :, top:top + crop, top:top + crop]), tool_pose)
        films = m.denoiser.films(self.steps, cond.repeat(len(self.steps), 1))
        x = noise
        for k in range(len(self.steps)):
            x = m.ddim_step(m.denoiser.denoise(x, films[k:k + 1]), x, self.alpha[k], self.alpha_prev[k])
        return m.unnormalize(x)


def export_sampler(model) -> bytes:
    """The model's sampler (batch 1, the config's DDIM steps) as ONNX bytes."""
    c = model.config
    example = (torch.zeros(1, c.n_obs_steps, c.image_size, c.image_size, 3, dtype=torch.uint8),
               torch.zeros(1, c.n_obs_steps, c.proprio_dim), torch.zeros(1, c.horizon, c.action_dim))
    f = io.BytesIO()
    with torch.no_grad(), warnings.catch_warnings():
        # the TorchScript-based exporter: deprecated for the dynamo one, which needs seconds more and gives the
        # same graph speed here
        warnings.simplefilter("ignore")
        torch.onnx.export(_Sampler(_for_export(model)).eval(), example, f, dynamo=False,
                          input_names=["image", "tool_pose", "noise"], output_names=["action"], opset_version=17)
    return f.getvalue()


class OnnxSampler:
    """A model's sampler in an onnxruntime session (CPU, `threads` threads, one inference at a time)."""

    def __init__(self, model, threads: int = 1):
        options = onnxruntime.SessionOptions()
        options.intra_op_num_threads = threads
        options.inter_op_num_threads = 1
        options.log_severity_level = 3  # warnings about unused initialisers are not the user's business
        self.session = onnxruntime.InferenceSession(export_sampler(model), options,
                                                    providers=["CPUExecutionProvider"])

    def __call__(self, image: torch.Tensor, tool_pose: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        feed = {"image": np.ascontiguousarray(image.numpy(), dtype=np.uint8),
                "tool_pose": np.ascontiguousarray(tool_pose.numpy(), dtype=np.float32),
                "noise": np.ascontiguousarray(noise.numpy(), dtype=np.float32)}
        return torch.from_numpy(self.session.run(None, feed)[0])
