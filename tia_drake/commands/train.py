"""`tia train`: the diffusion policy on a zarr dataset."""

import dataclasses

from tia_drake.policy.configuration import PolicyConfig
from tia_drake.policy.train import train


def run(args) -> int:
    config = PolicyConfig.load(args.config) if args.config else PolicyConfig()
    if args.steps is not None:
        config = dataclasses.replace(config, train_steps=args.steps)  # validated again on construction
    result = train(args.dataset, args.out, config, resume=args.resume, progress=not args.quiet, device=args.device)
    val = f"{result.val_loss:.4f}" if result.val_loss is not None else "-"
    print(f"trained {result.steps} steps: train loss {result.train_loss:.4f}, validation loss {val}, "
          f"{result.samples_per_s:.1f} samples/s")
    print(f"wrote {result.out}/checkpoint, metrics.csv, loss.png")
    return 0
