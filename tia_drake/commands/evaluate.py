"""`tia evaluate`: a policy rolled out over seeds under camera / base shaking and perturbations."""

from pathlib import Path

from tqdm import tqdm

from tia_drake.evaluation.conditions import Conditions, parse_offset, parse_shake
from tia_drake.evaluation.evaluate import EvaluationError, check_runner, evaluate, parse_seeds, summary_table


def run(args) -> int:
    seeds = parse_seeds(args.seeds)
    check_runner(args.workers, args.ray)  # before the progress bar: a bad runner is one line
    try:
        playback = tuple(int(s) for s in args.playback_seeds.split(",") if s.strip())
    except ValueError:
        raise EvaluationError(f"--playback-seeds {args.playback_seeds!r}: expected seeds, comma-separated") from None
    camera_shake, base_shake = parse_shake(args.camera_shake, "degrees"), parse_shake(args.base_shake, "metres")
    conditions = Conditions(parse_offset(args.camera_offset), args.camera_yaw, *camera_shake, *base_shake, args.perturb,
                            action_frame=args.action_frame, stabilise=True if args.stabilise else None)
    out = Path(args.out) if args.out else Path("runs") / "evaluate" / Path(args.scenario).stem
    bar = tqdm(total=len(seeds), unit="episode", disable=args.quiet, desc="evaluate")
    rows = evaluate(args.scenario, args.policy, seeds, [conditions], out, args.workers, args.ray, playback,
                    progress=lambda _: bar.update())
    bar.close()
    print(summary_table(rows))
    print(f"{out}: summary.json, summary.md, paths.png, success.png, {len(seeds)} episode folders")
    return 0
