"""Diffusion policy timing: inference latency (p50 / p95, DDIM steps of the config, batch 1) and
training samples per second, on the default config with torch threads from the config (2).

    python benchmarks/policy_latency.py [--repeats 50] [--checkpoint DIR]
"""

import argparse
import statistics
import time

import numpy as np
import torch

from tia_drake.policy.checkpoint import load_policy
from tia_drake.policy.configuration import PolicyConfig
from tia_drake.policy.modeling import DiffusionPolicy
from tia_drake.policy.runtime import configure_torch

GOAL_MS, LIMIT_MS = 20.0, 40.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=50, help="timed inferences")
    parser.add_argument("--checkpoint", default=None, help="time this checkpoint instead of a fresh default model")
    args = parser.parse_args()
    model = load_policy(args.checkpoint) if args.checkpoint else DiffusionPolicy(PolicyConfig())
    c = model.config
    configure_torch(c.torch_threads)
    image = torch.randint(0, 255, (1, c.n_obs_steps, c.image_size, c.image_size, 3), dtype=torch.uint8)
    pose = torch.rand((1, c.n_obs_steps, 9))
    for label, prepare in (("eager", lambda m: m.eval()), ("traced (deployment)", lambda m: m.prepare_inference())):
        prepare(model)
        g = torch.Generator().manual_seed(0)
        for _ in range(5):
            model.predict_action(image, pose, g)
        times = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            model.predict_action(image, pose, g)
            times.append(1000.0 * (time.perf_counter() - t0))
        p50, p95 = statistics.median(times), float(np.percentile(times, 95))
        print(f"inference {label:20} ({c.num_inference_steps} DDIM steps, {c.torch_threads} threads): p50 {p50:.1f} ms, "
              f"p95 {p95:.1f} ms; goal {GOAL_MS:.0f} ms (ratio {p50 / GOAL_MS:.2f}), limit {LIMIT_MS:.0f} ms "
              f"(ratio {p95 / LIMIT_MS:.2f})")
    model.train()
    model._sampling_unet = None
    optimizer = torch.optim.AdamW(model.parameters(), lr=1e-4)
    b = c.batch_size
    batch = {"image": torch.randint(0, 255, (b, c.n_obs_steps, c.image_size, c.image_size, 3), dtype=torch.uint8),
             "tool_pose": torch.rand((b, c.n_obs_steps, 9)), "action": torch.rand((b, c.horizon, 9))}
    rates = []
    for k in range(6):
        t0 = time.perf_counter()
        loss = model.compute_loss(batch, torch.Generator().manual_seed(k))
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        rates.append(b / (time.perf_counter() - t0))
    print(f"training: {statistics.median(rates[1:]):.1f} samples/s (batch {b}, median of {len(rates) - 1} steps)")


if __name__ == "__main__":
    main()
