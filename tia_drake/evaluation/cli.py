"""The parsers of `tia evaluate`, `tia pipeline` and `tia experiment` (registered by tia_drake.cli; the commands
themselves are tia_drake/commands/evaluate.py, pipeline.py, experiment.py)."""

from __future__ import annotations

# the names of experiments.EXPERIMENTS, variants.VARIANT_EXPERIMENTS and smoothness, spelled out so that building
# the parser imports no simulator (tests/evaluation/test_evaluation.py checks they agree)
EXPERIMENT_NAMES = ("action-frame", "camera-robustness", "perturbation", "segmentation", "shake", "smoothness",
                    "table1", "tools")


def add_evaluate(sub) -> None:
    ev = sub.add_parser("evaluate", help="roll a policy out over seeds under camera / base shaking and perturbations")
    ev.add_argument("scenario", help="scenario YAML (e.g. diagrams/hammer_ur5e.yaml)")
    ev.add_argument("--policy", required=True,
                    help="checkpoint folder from `tia train`, or 'demonstrator' (the task's scripted oracle)")
    ev.add_argument("--seeds", required=True, help="A-B, inclusive (e.g. 0-19)")
    ev.add_argument("--workers", type=int, default=2, help="worker processes (default: 2)")
    ev.add_argument("--ray", default=None, metavar="ADDRESS",
                    help="run the rollouts as Ray tasks on the cluster at HOST:PORT (or 'local': a local instance)")
    ev.add_argument("--out", default=None, help="output folder (default: runs/evaluate/<scenario>)")
    ev.add_argument("--camera-offset", default=None, metavar="DX,DY,DZ", help="move each policy camera (metres)")
    ev.add_argument("--camera-yaw", type=float, default=0.0, help="orbit each camera about its target (degrees)")
    ev.add_argument("--camera-shake", default=None, metavar="DEG[@HZ]", help="shake the camera mount (roll/pitch/yaw)")
    ev.add_argument("--base-shake", default=None, metavar="M[@HZ]", help="shake the robot's base (x/y, metres)")
    ev.add_argument("--perturb", type=float, default=None, metavar="T",
                    help="the task's human perturbation at T seconds (nail moved, meatball thrown in, egg put back)")
    ev.add_argument("--action-frame", default=None, choices=("task", "base", "camera"),
                    help="the frame the policy's actions go through (default: the scenario's, task)")
    ev.add_argument("--stabilise", action="store_true",
                    help="warp each camera image back into the camera's still view by its measured orientation")
    ev.add_argument("--playback-seeds", default="", help="seeds whose meshcat playback is written, comma-separated")
    ev.add_argument("--quiet", action="store_true", help="no progress bar")
    ev.set_defaults(module="evaluate")


def add_pipeline(sub) -> None:
    pl = sub.add_parser("pipeline", help="human demos -> perception -> policy -> robot evaluation, resumable, "
                                         "with a markdown report")
    pl.add_argument("--task", required=True, help="task (hammer, soccer, scoop, flip_egg, flip_bun, flip_patty, wine)")
    pl.add_argument("--robot", default="ur5e", help="robot evaluated (default: %(default)s)")
    pl.add_argument("--episodes", type=int, default=60, help="human demonstrations (default: 60)")
    pl.add_argument("--demo-seed", type=int, default=1000, help="first demonstration seed (default: 1000)")
    pl.add_argument("--seeds", default="0-19", help="evaluation seeds A-B (default: 0-19, unseen)")
    pl.add_argument("--camera", default=None, metavar="EX,EY,EZ:TX,TY,TZ",
                    help="robot camera = first demo camera, task frame (default: 0.35,-0.45,0.5:-0.05,0,0.05)")
    pl.add_argument("--novel-views", type=int, default=0, help="synthetic views per run of steps (default: 0)")
    pl.add_argument("--train-steps", type=int, default=None, help="override the task's training recipe's steps")
    pl.add_argument("--jobs", type=int, default=2, help="worker processes (default: 2)")
    pl.add_argument("--stages", default="collect,process,train,evaluate", help="stages to run (default: all)")
    pl.add_argument("--no-masking", action="store_true",
                    help="ablation: leave the hand in the training images and the arm in the robot's")
    pl.add_argument("--crop-fraction", type=float, default=None,
                    help="random-crop side as a fraction (1.0: no random crops; default: the recipe's)")
    pl.add_argument("--source", default="human", choices=("human", "robot"),
                    help="train on human video (default) or on the demonstrator executed by the robot")
    pl.add_argument("--budget-s", type=float, default=None,
                    help="with --source robot: as many demonstrations as fill this many seconds")
    pl.add_argument("--policy-view", default=None, metavar="TX,TY,TZ:FOV|centre",
                    help="the policy camera: at the first demo camera's place looking at this task-frame point "
                         "with this field of view (deg), or 'centre' for that camera's centre crop "
                         "(default: the task's, see TASK_POLICY_VIEWS)")
    pl.add_argument("--perturb-share", type=float, default=0.0, metavar="F",
                    help="perturb about this share of the human demonstrations mid-motion, 1.0-2.5 s in (the "
                         "nail moved, a meatball thrown in; the person re-plans) (default: 0)")
    pl.add_argument("--out", default=None, help="output folder (default: runs/pipeline/<task>_<robot>)")
    pl.set_defaults(module="pipeline")


def add_experiment(sub) -> None:
    ex = sub.add_parser("experiment", help="one of the paper's robustness experiments, written as a table")
    ex.add_argument("name", choices=EXPERIMENT_NAMES, help="experiment")
    ex.add_argument("--tasks", default=None,
                    help="table1 / camera-robustness / segmentation: tasks, comma-separated (default: the paper's)")
    ex.add_argument("--run-missing", action="store_true",
                    help="table1 / camera-robustness / segmentation: run the pipelines of rows without a policy "
                         "(hours each) instead of listing their commands")
    ex.add_argument("--task", default=None, help="the pipeline run to use (default: hammer; tools: flip_egg)")
    ex.add_argument("--robot", default="ur5e", help="robot of the pipeline run (default: %(default)s)")
    ex.add_argument("--policy", default=None,
                    help="checkpoint or 'demonstrator' (default: runs/pipeline/<task>_<robot>/train/checkpoint)")
    ex.add_argument("--baseline", default=None,
                    help="smoothness: the policy compared with --policy, a checkpoint or 'demonstrator' (default: "
                         "table1's robot-demonstration run runs/pipeline/<task>_<robot>_robot where trained, else "
                         "the demonstrator)")
    ex.add_argument("--scenario", default=None, help="scenario YAML (default: that run's scenario.yaml)")
    ex.add_argument("--seeds", default="0-9", help="A-B per condition (default: 0-9)")
    ex.add_argument("--workers", type=int, default=2, help="worker processes (default: 2)")
    ex.add_argument("--ray", default=None, metavar="ADDRESS", help="run on the Ray cluster at HOST:PORT (or 'local')")
    ex.add_argument("--out", default="runs/experiments", help="tables go to OUT/NAME/ (default: %(default)s)")
    ex.add_argument("--quiet", action="store_true", help="no progress bar")
    ex.set_defaults(module="experiment")
