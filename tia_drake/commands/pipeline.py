"""`tia pipeline`: human demos -> perception -> policy -> robot evaluation, resumable, with a report."""

from pathlib import Path

from tia_drake.evaluation.conditions import parse_eye_target
from tia_drake.evaluation.end_to_end import DEFAULT_CAMERA, PipelineRequest, run_pipeline
from tia_drake.evaluation.evaluate import EvaluationError, parse_seeds

STAGES = ("collect", "process", "train", "evaluate")


def run(args) -> int:
    stages = tuple(s.strip() for s in args.stages.split(",") if s.strip())
    if not stages or any(s not in STAGES for s in stages):
        raise EvaluationError(f"--stages {args.stages!r}: expected some of {', '.join(STAGES)}")
    camera = DEFAULT_CAMERA if args.camera is None else tuple(tuple(v) for v in parse_eye_target(args.camera,
                                                                                                  "--camera"))
    out = args.out or str(Path("runs") / "pipeline" / f"{args.task}_{args.robot}")
    request = PipelineRequest(args.task, out, args.robot, args.episodes, tuple(parse_seeds(args.seeds)), args.demo_seed,
                              camera, args.novel_views, args.train_steps, args.jobs, stages=stages,
                              masking=not args.no_masking, crop_fraction=args.crop_fraction, source=args.source,
                              budget_s=args.budget_s, policy_view=_policy_view(args.policy_view),
                              perturb_share=args.perturb_share)
    print(f"report: {run_pipeline(request)}")
    return 0


def _policy_view(text: str | None):
    if text is None or text.strip() == "centre":
        return None if text is None else "centre"
    try:
        target, fov = text.split(":")
        xyz = tuple(float(v) for v in target.split(","))
        if len(xyz) != 3:
            raise ValueError
        return xyz, float(fov)
    except ValueError:
        raise EvaluationError(f"--policy-view {text!r}: expected TX,TY,TZ:FOV (task frame m, degrees) "
                              "or centre") from None
