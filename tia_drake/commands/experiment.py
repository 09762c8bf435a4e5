"""`tia experiment`: one of the paper's robustness experiments or ablations, written as a table."""

from pathlib import Path

from tqdm import tqdm

from tia_drake.evaluation.evaluate import EvaluationError, check_runner, parse_seeds
from tia_drake.evaluation.experiments import EXPERIMENTS, run_experiment
from tia_drake.evaluation.smoothness import run_smoothness
from tia_drake.evaluation.variants import VARIANT_EXPERIMENTS, run_variant_experiment


def run(args) -> int:
    seeds = parse_seeds(args.seeds)
    check_runner(args.workers, args.ray)
    if args.name in VARIANT_EXPERIMENTS:
        tasks = None if args.tasks is None else tuple(t.strip() for t in args.tasks.split(",") if t.strip())
        print(run_variant_experiment(args.name, args.robot, seeds, args.out, tasks, args.workers, args.ray,
                                     run_missing=args.run_missing))
        return 0
    task = args.task or ("flip_egg" if args.name == "tools" else "hammer")
    run_folder = Path("runs") / "pipeline" / f"{task}_{args.robot}"
    policy = args.policy or str(run_folder / "train" / "checkpoint")
    scenario = args.scenario or str(run_folder / "scenario.yaml")
    for given, path in (("--policy", policy), ("--scenario", scenario)):
        if not (path == "demonstrator" or Path(path).exists()):
            raise EvaluationError(f"{given} {path}: not found (run `tia pipeline --task {task} --robot {args.robot}` "
                                  f"first, or pass {given})")
    if args.name == "smoothness":
        return _smoothness(args, task, scenario, policy, seeds)
    bar = tqdm(total=len(seeds) * len(EXPERIMENTS[args.name].conditions), unit="episode", disable=args.quiet,
               desc=args.name)
    text = run_experiment(args.name, scenario, policy, seeds, args.out, args.workers, args.ray,
                          progress=lambda _: bar.update())
    bar.close()
    print(text)
    return 0


def _smoothness(args, task: str, scenario: str, policy: str, seeds) -> int:
    robot_run = Path("runs") / "pipeline" / f"{task}_{args.robot}_robot" / "train" / "checkpoint"
    baseline = args.baseline or (str(robot_run) if (robot_run / "normalizer.json").is_file() else "demonstrator")
    if not (baseline == "demonstrator" or Path(baseline).exists()):
        raise EvaluationError(f"--baseline {baseline}: not found (a checkpoint from `tia train` on "
                              f"`tia record-demos` data, or 'demonstrator')")
    policies = {"human_video": policy, "baseline": baseline}
    bar = tqdm(total=2 * len(seeds), unit="episode", disable=args.quiet, desc=args.name)
    text = run_smoothness(scenario, policies, seeds, args.out, args.workers, args.ray,
                          progress=lambda _: bar.update())
    bar.close()
    print(text)
    return 0
