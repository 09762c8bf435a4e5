"""A policy recipe's spread over training seeds: one dataset trained once per seed, each evaluated on the same seeds.

One pipeline run trains with the recipe's one seed, so a change of labels or recipe judged by it mixes the change
with the training's own spread (docs/decisions.md, 2026-12-24: the hammer recipe's seeds 0, 1, 2 gave 30/40, 2/40,
5/40 on one dataset). This trains `--train-seeds` one after another (nothing else should run beside training) and
prints, per seed, the final losses and the success with its Wilson interval, then the range.

    python benchmarks/recipe_spread.py runs/pipeline_hammer/dataset.zarr runs/pipeline_hammer/scenario.yaml \
        --recipe diagrams/policy.json --train-seeds 0,1,2 [--steps 3000] [--seeds 0-39] --out runs/spread
"""

import argparse
import dataclasses
from pathlib import Path

from tia_drake.evaluation.conditions import Conditions
from tia_drake.evaluation.evaluate import evaluate, parse_seeds
from tia_drake.policy.configuration import PolicyConfig
from tia_drake.policy.train import train


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dataset")
    parser.add_argument("scenario", help="the deployment scenario the policy is evaluated in (a pipeline run's)")
    parser.add_argument("--recipe", default="diagrams/policy.json")
    parser.add_argument("--train-seeds", default="0,1,2")
    parser.add_argument("--steps", type=int, default=None, help="override the recipe's train_steps")
    parser.add_argument("--seeds", default="0-39", help="evaluation seeds, A-B")
    parser.add_argument("--out", type=Path, default=Path("runs/recipe_spread"))
    args = parser.parse_args()
    recipe = PolicyConfig.load(args.recipe)
    if args.steps is not None:
        recipe = dataclasses.replace(recipe, train_steps=args.steps)
    seeds = parse_seeds(args.seeds)
    rows = []
    for train_seed in (int(s) for s in args.train_seeds.split(",")):
        run = args.out / f"train_seed{train_seed}"
        result = train(args.dataset, run, dataclasses.replace(recipe, seed=train_seed), progress=False)
        summary = evaluate(args.scenario, str(run / "checkpoint"), seeds, [Conditions()],
                           args.out / f"eval_seed{train_seed}")[0]
        rows.append((train_seed, result, summary))
        print(f"training seed {train_seed}: train loss {result.train_loss:.4f}, validation loss "
              f"{result.val_loss if result.val_loss is None else round(result.val_loss, 4)}, "
              f"{summary['successes']}/{summary['episodes']} ({100 * summary['ci95'][0]:.0f}-"
              f"{100 * summary['ci95'][1]:.0f} %), failed {summary['failed_seeds']}", flush=True)
    rates = [summary["successes"] for _, _, summary in rows]
    print(f"{recipe.train_steps} steps, {len(rows)} training seeds: {min(rates)}-{max(rates)} of {len(seeds)} "
          f"(median {sorted(rates)[len(rates) // 2]})")


if __name__ == "__main__":
    main()
