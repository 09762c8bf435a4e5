"""`tia train-segmenter`: the learned hand segmenter, on recordings with ground truth."""

from tia_drake.perception.train_hand_net import train


def run(args) -> int:
    summary = train(args.demos, args.out, steps=args.steps, seed=args.seed, quiet=args.quiet, init=args.init,
                    every=args.every, scale=args.scale, beside_tool=args.beside_tool)
    print(f"{args.out}: {summary['steps']} steps in {summary['train_seconds']} s on {len(summary['train_episodes'])} "
          f"episodes; held-out IoU {summary['val_iou']} on {len(summary['val_episodes'])}")
    return 0
