"""Diffusion policy timing, before and after in one run: inference latency (batch 1, p50 / p95) and training
samples per second, with torch threads from the config (2).

    python benchmarks/policy_latency.py [--checkpoint DIR] [--before JSON] [--repeats 100]

"after" is the checkpoint (default: a fresh model of the hammer recipe) on its deployment path
(`prepare_inference`: the whole sampler in onnxruntime). "before" is the same config with the --before fields
(default: the hammer recipe before the fast loop: full-resolution encoder of widths 32-64-64-64 on both observation
steps, 10 leading DDIM steps) on the deployment
path of then, a TorchScript-traced U-Net called once per DDIM step from Python. Latency does not depend on
the weights, so "before" runs a fresh model of its config.
"""

import argparse
import dataclasses
import json
import statistics
import time
import warnings

import numpy as np
import torch

from tia_drake.policy.checkpoint import load_policy
from tia_drake.policy.configuration import PolicyConfig
from tia_drake.policy.modeling import DiffusionPolicy
from tia_drake.policy.runtime import configure_torch

GOAL_MS, LIMIT_MS = 10.0, 20.0
BEFORE = {"encoder_downsample": 1, "num_inference_steps": 10, "timestep_spacing": "leading", "image_obs_steps": None,
          "encoder_channels": [32, 64, 64, 64], "encoder_strides": [2, 2, 1, 1], "denoiser": "unet"}


def traced_predict(model: DiffusionPolicy):
    """The previous deployment: predict_action with each DDIM step's U-Net a frozen TorchScript trace."""
    c = model.config
    model.eval()
    steps, alpha, alpha_prev = model.ddim_plan()

    class Denoiser(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.unet = model.unet

        def forward(self, sample, films):
            return self.unet.denoise(sample, films)

    films = model.unet.films(steps[:1], torch.zeros(1, model.cond_dim))
    example = (torch.zeros(1, c.horizon, c.action_dim), torch.zeros_like(films))
    with torch.no_grad(), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        denoise = torch.jit.freeze(torch.jit.trace(Denoiser().eval(), example, check_trace=False))

    @torch.no_grad()
    def predict(image, tool_pose, generator):
        cond = model.condition(image, tool_pose)
        x = torch.randn((1, c.horizon, c.action_dim), generator=generator)
        all_films = model.unet.films(steps, cond.repeat(len(steps), 1))
        for k in range(len(steps)):
            x = model.ddim_step(denoise(x, all_films[k:k + 1]), x, alpha[k], alpha_prev[k])
        return model.unnormalize(x)

    return predict


def latency(predict, config: PolicyConfig, repeats: int) -> tuple[float, float]:
    image = torch.randint(0, 255, (1, config.n_obs_steps, config.image_size, config.image_size, 3), dtype=torch.uint8)
    pose = torch.rand((1, config.n_obs_steps, 9))
    g = torch.Generator().manual_seed(0)
    for _ in range(10):  # the first calls of either runtime plan and allocate
        predict(image, pose, g)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        predict(image, pose, g)
        times.append(1000.0 * (time.perf_counter() - t0))
    return statistics.median(times), float(np.percentile(times, 95))


def training_rate(config: PolicyConfig, steps: int = 6) -> float:
    model = DiffusionPolicy(config).train()
    optimizer = torch.optim.AdamW(model.parameters(), lr=1e-4)
    b, s = config.batch_size, config.image_size
    batch = {"image": torch.randint(0, 255, (b, config.n_obs_steps, s, s, 3), dtype=torch.uint8),
             "tool_pose": torch.rand((b, config.n_obs_steps, 9)), "action": torch.rand((b, config.horizon, 9))}
    rates = []
    for k in range(steps):
        t0 = time.perf_counter()
        loss = model.compute_loss(batch, torch.Generator().manual_seed(k))
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        rates.append(b / (time.perf_counter() - t0))
    return statistics.median(rates[1:])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", default=None,
                        help="time this checkpoint (default: a fresh hammer-recipe model)")
    parser.add_argument("--before", default=json.dumps(BEFORE), help="config fields of 'before' (JSON object)")
    parser.add_argument("--repeats", type=int, default=100, help="timed inferences per row")
    args = parser.parse_args()
    if args.checkpoint:
        after = load_policy(args.checkpoint)
    else:
        with open("diagrams/policy.json") as f:
            after = DiffusionPolicy(PolicyConfig.from_json(f.read(), "diagrams/policy.json"))
    c = after.config
    before_config = dataclasses.replace(c, **json.loads(args.before))
    configure_torch(c.torch_threads)
    before = DiffusionPolicy(before_config)
    rows = [("before", before_config, "torch, traced U-Net", traced_predict(before)),
            ("after", c, "onnxruntime sampler", after.prepare_inference().predict_action)]
    p50s = {}
    for label, config, runtime, predict in rows:
        p50, p95 = latency(predict, config, args.repeats)
        p50s[label] = p50
        print(f"inference {label:6} {runtime:20} ({config.num_inference_steps:2} DDIM steps, encoder 1/"
              f"{config.encoder_downsample}, {config.torch_threads} threads): p50 {p50:.1f} ms, p95 {p95:.1f} ms")
    print(f"inference after/before p50 ratio {p50s['after'] / p50s['before']:.3f}; goal {GOAL_MS:.0f} ms "
          f"(p50/goal {p50s['after'] / GOAL_MS:.2f}), limit {LIMIT_MS:.0f} ms")
    rates = {label: training_rate(config) for label, config, _, _ in rows}
    print(f"training: before {rates['before']:.1f} samples/s, after {rates['after']:.1f} samples/s "
          f"(ratio {rates['after'] / rates['before']:.2f}; batch {c.batch_size}, median of 5 steps)")


if __name__ == "__main__":
    main()
