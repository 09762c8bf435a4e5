"""`tia pipeline`: the paper end to end for one task — human demos -> perception -> (novel views) -> policy ->
evaluation on the robot — each stage resumable, and a markdown report.

The robot's policy camera stands where the demonstrations' first camera stood (`camera`, task frame): a
person sets the tripod where the robot's camera will be, as the paper did, and the dataset's centre crop
of that view (51 degrees across) is what the 128x128 robot camera sees. The hand is blacked out in the
training images as the robot arm is at deployment (the paper masks every embodiment). Stages and what
marks them done, under `out/`:
    demos/            `tia collect` (done when demos/request.json matches the request); for source
                      "robot", `tia record-demos` straight into dataset.zarr (robot_demos.json) instead
    dataset.zarr      `tia process` (per-episode cache: resumes), its score against the ground truth
    train/            `tia train` (resumes from train/state; done when the last step is written; trained
                      again from scratch when the dataset changed (train/pipeline.json holds its hash) or
                      the recipe changed in more than train_steps)
    scenario.yaml     the deployment scenario: the task's, with the policy camera at `camera`
    eval/             `tia evaluate` (done when eval/pipeline.json names these seeds and this checkpoint)
    report.md         tables of every stage and the plots
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_dump_typed
from pydrake.math import RigidTransform

from tia_drake import DIAGRAMS_DIR
from tia_drake.config import check_finite
from tia_drake.evaluation.conditions import Conditions
from tia_drake.evaluation.evaluate import EvaluationError, evaluate, summary_table
from tia_drake.files import write_atomic
from tia_drake.human.record import Perturbations, collect
from tia_drake.human.station import TripodCamera
from tia_drake.oracle import scenario_for
from tia_drake.perception.pipeline import process
from tia_drake.perception.policy_view import PolicyView
from tia_drake.perception.score import score
from tia_drake.policy.configuration import PolicyConfig
from tia_drake.policy.dataset import DatasetError, ReplayBuffer
from tia_drake.policy.robot_demos import record_robot_demos
from tia_drake.policy.train import train
from tia_drake.scenario import CameraScenario
from tia_drake.tasks import TASKS

DEFAULT_CAMERA = ((0.35, -0.45, 0.5), (-0.05, 0.0, 0.05))  # eye, target (task frame): sees the work and the board
CROP_FOV_Y_DEG = 51.0  # the dataset's centre square of a 640x480 tripod view (fx 503.17) is 51 degrees across
# A task whose work is small in that crop names its policy view (perception/policy_view.py): the camera at the
# tripod's position looking at a point of the task frame, field of view across. The hammer's nail is a 1-2 px
# sliver of the 51-degree crop (nails within 6 cm of the board centre span ~29x19 of its 128 px); 27 degrees
# about the board's centre, 10 cm up, doubles that and still holds the hammer's start pose and swings.
TASK_POLICY_VIEWS = {"hammer": ((0.0, 0.0, 0.10), 27.0)}
SHARED_RECIPE = DIAGRAMS_DIR / "policy.json"


@dataclass(frozen=True)
class PipelineRequest:
    task: str
    out: str
    robot: str = "ur5e"
    episodes: int = 60  # human demonstrations recorded (the paper's hammer row used 13 minutes of video)
    seeds: tuple[int, ...] = tuple(range(20))  # evaluation seeds (demos use seeds from 1000 up: unseen)
    demo_seed: int = 1000
    camera: tuple = DEFAULT_CAMERA
    novel_views: int = 0
    train_steps: int | None = None  # None: the task's recipe's (recipe_path)
    jobs: int = 2
    views: tuple[int, ...] = (0,)  # the real views trained on (view0 stands at the robot's camera)
    stages: tuple[str, ...] = field(default=("collect", "process", "train", "evaluate"))
    # the paper's ablations: masking False leaves the hand in the training images and the arm in the robot's
    # (no embodiment segmentation); crop_fraction 1.0 trains without random crops (None: the recipe's);
    # source "robot" trains on the task demonstrator executed by the robot instead of human video, as many
    # demonstrations as fit in budget_s seconds of demonstration (None: `episodes` of them)
    masking: bool = True
    crop_fraction: float | None = None
    source: str = "human"
    budget_s: float | None = None
    # the policy camera: None the task's TASK_POLICY_VIEWS entry (else the centre crop), "centre" the centre
    # crop of the first demo camera, or ((tx, ty, tz), fov_deg) a policy view looking at that task-frame point
    policy_view: tuple | str | None = None
    # this share of the human demonstrations perturbed mid-motion (human/record.py's Perturbations)
    perturb_share: float = 0.0

    def __post_init__(self):  # built from the command line, so checked as a loaded config is
        self.validate()

    def validate(self) -> "PipelineRequest":
        """Raises EvaluationError naming the first option with a wrong value."""
        check_finite(self)
        if not 0 <= self.demo_seed < 2**32:
            raise EvaluationError(f"--demo-seed {self.demo_seed}: expected a seed, 0 <= seed < 2^32")
        if self.episodes < 1:
            raise EvaluationError(f"--episodes {self.episodes}: expected at least 1")
        if self.source not in ("human", "robot"):
            raise EvaluationError(f"--source {self.source!r}: expected human (video demonstrations) or robot")
        if not 0.0 <= self.perturb_share <= 1.0:
            raise EvaluationError(f"--perturb-share {self.perturb_share}: expected a share from 0 to 1")
        if self.budget_s is not None and not self.budget_s > 0:
            raise EvaluationError(f"--budget-s {self.budget_s}: expected seconds > 0")
        try:
            self.view()
        except (TypeError, ValueError) as e:
            raise EvaluationError(f"--policy-view {self.policy_view!r}: {e}") from None
        return self

    def view(self):
        """The PolicyView the dataset is cut to and the robot camera has, or None for the centre crop."""

        chosen = TASK_POLICY_VIEWS.get(self.task) if self.policy_view is None else self.policy_view
        if chosen is None or chosen == "centre":
            return None
        if isinstance(chosen, str):
            raise ValueError("expected 'centre' or TX,TY,TZ:FOV")
        target, fov = chosen
        return PolicyView(tuple(float(v) for v in target), float(fov))


def deployment_scenario(request: PipelineRequest):
    """The task's scenario for the robot with its one policy camera at the demonstrations' first camera, and
    the demonstrations' ChArUco board on the table (what the camera saw there, it sees here)."""

    scenario = scenario_for(request.task, request.robot)
    if request.source == "robot":  # evaluated where its demonstrations were recorded, by the task's camera
        scenario.cameras[0].label = request.masking
        return scenario.validate()
    eye, target = request.camera
    view, fov = request.view(), CROP_FOV_Y_DEG
    if view is not None:
        target, fov = view.target, view.fov_deg
    scenario.cameras = [CameraScenario(name="camera0", eye=list(eye), target=list(target), width=128, height=128,
                                       fov_y=fov, supersample=demo_supersample(fov, 128), rate=scenario.policy.rate,
                                       label=request.masking)]
    scenario.task_board = True  # the board the demonstrations' task frame came from lies on the table here too
    return scenario.validate()


def demo_supersample(fov_deg: float, side: int) -> int:
    """How many times finer than `side` the robot camera renders (then area-resized): as many of the tripod's
    pixels as the dataset's `side` px were cut from. A camera rendered straight at 128 px is sharper than
    the video it was trained on, and a policy reads the sharper images differently."""
    focal_px = TripodCamera("view0", RigidTransform()).K()[1, 1]  # the demonstrations' camera (503.2 px)
    source_px = 2.0 * focal_px * np.tan(np.radians(fov_deg) / 2.0)
    return max(1, int(round(source_px / side)))


def recipe_path(task: str) -> Path:
    """The training recipe of a task: its own diagrams/policy_<task>.json where it brings one (a frame rate of
    its own), else the one every task trains with, diagrams/policy.json (the paper's one method)."""
    own = DIAGRAMS_DIR / f"policy_{task}.json"
    return own if own.is_file() else SHARED_RECIPE


def _policy_config(request: PipelineRequest):
    config = PolicyConfig.load(recipe_path(request.task))
    if request.train_steps is not None:
        config = dataclasses.replace(config, train_steps=request.train_steps)
    if request.crop_fraction is not None:
        config = dataclasses.replace(config, crop_fraction=request.crop_fraction)
    return config


def _collect(request: PipelineRequest, out: Path, log) -> dict:
    demos = out / "demos"
    asked = {"task": request.task, "episodes": request.episodes, "seed": request.demo_seed,
             "view0": [list(request.camera[0]), list(request.camera[1])],
             "view1": "30-90 deg round from view0", "fps": TASKS[request.task].frame_rate_hz,
             **({"perturb_share": request.perturb_share} if request.perturb_share else {})}  # as before without
    # (demos recorded before a rule here was added are recorded again)
    marker = demos / "request.json"
    held = json.loads(marker.read_text()) if marker.is_file() else None
    if held == asked:
        log(f"collect: {demos} already holds these {request.episodes} demonstrations")
        return json.loads((out / "collect.json").read_text())
    # The first of these demonstrations already recorded (a smaller --episodes): keep them, record the rest.
    # (An interrupted extension leaves the marker as it was: the folder still holds only this request's episodes.)
    extend = (held is not None and {**held, "episodes": request.episodes} == asked
              and held["episodes"] < request.episodes)
    before = json.loads((out / "collect.json").read_text()).get("wall_seconds", 0.0) if extend else 0.0
    if extend:
        log(f"collect: keeping the {held['episodes']} demonstrations in {demos}, recording the rest")
    else:
        marker.unlink(missing_ok=True)  # the folder is about to hold another request's episodes
    stats = collect(request.task, request.episodes, demos, request.demo_seed, overwrite=True, playback=False,
                    view0=request.camera, extend=extend, perturbations=Perturbations(request.perturb_share))
    summary = {"kept": stats.kept, "discarded": stats.discarded, "seeds": stats.seeds,
               "demo_seconds": round(stats.demo_seconds, 2), "wall_seconds": round(before + stats.wall_seconds, 1)}
    write_atomic(out / "collect.json", json.dumps(summary, indent=1) + "\n")
    write_atomic(marker, json.dumps(asked) + "\n")  # last: the stage is done
    log(f"collect: {stats.kept} demonstrations in {stats.wall_seconds:.0f} s ({stats.discarded} discarded)")
    return summary


def _record_robot(request: PipelineRequest, out: Path, log) -> dict:
    """The robot-demonstration source: the task's demonstrator executed by the robot, recorded by the task
    scenario's camera straight into dataset.zarr (nothing to perceive)."""

    asked = {"task": request.task, "robot": request.robot, "episodes": request.episodes, "seed": request.demo_seed,
             "budget_s": request.budget_s}
    marker = out / "robot_demos.json"
    if marker.is_file() and json.loads(marker.read_text()).get("asked") == asked:
        log(f"collect: {out / 'dataset.zarr'} already holds these robot demonstrations")
        return json.loads(marker.read_text())
    cap = request.episodes if request.budget_s is None else 10 * request.episodes
    stats = record_robot_demos(request.task, request.robot, cap, out / "dataset.zarr", request.demo_seed,
                               budget_s=request.budget_s)
    summary = {"asked": asked, "kept": stats.kept, "discarded": stats.discarded, "seeds": stats.seeds,
               "demo_seconds": round(stats.steps * _policy_config(request).step_dt, 2)}
    write_atomic(marker, json.dumps(summary, indent=1) + "\n")
    log(f"collect: {stats.kept} robot demonstrations, {summary['demo_seconds']} s ({stats.discarded} discarded)")
    return summary


def _process(request: PipelineRequest, out: Path, log) -> str:
    start = time.perf_counter()
    summary, results = process(out / "demos", out / "dataset.zarr", quiet=True, jobs=request.jobs,
                               novel_views=request.novel_views, hand_fill="black" if request.masking else "none",
                               views=request.views, policy_view=request.view(),
                               rate=1.0 / _policy_config(request).step_dt)  # the dataset's steps are the policy's
    wall = time.perf_counter() - start
    table = score(results, None, out / "dataset.zarr")
    log(f"process: {summary['steps']} steps in {summary['buffer_episodes']} runs, "
        f"{summary['frames_lost']} frames lost, {wall:.0f} s")
    return f"Perceived in {wall:.0f} s ({request.jobs} jobs).\n\n{table}"


def _train(request: PipelineRequest, out: Path, log) -> str:
    config = _policy_config(request)
    run = out / "train"
    metrics = run / "metrics.csv"
    marker = run / "pipeline.json"
    asked = {"dataset_sha256": _dataset_digest(out / "dataset.zarr")}
    if run.exists():
        earlier = run / "checkpoint" / "config.json"
        if not marker.is_file() or json.loads(marker.read_text()) != asked:
            log(f"train: {run} was trained on another dataset (or one not recorded); training again")
            shutil.rmtree(run)
        elif earlier.is_file() and _differs_beyond_length(PolicyConfig.load(earlier), config):
            log(f"train: {run} was trained with another recipe; training again")  # e.g. the recipe file changed
            shutil.rmtree(run)
    run.mkdir(parents=True, exist_ok=True)
    write_atomic(marker, json.dumps(asked) + "\n")
    if metrics.is_file() and (run / "checkpoint").is_dir():
        last = metrics.read_text().strip().splitlines()[-1].split(",")
        if last[0].isdigit() and int(last[0]) >= config.train_steps:
            log(f"train: {run} already trained {config.train_steps} steps")
            return f"{config.train_steps} steps (trained earlier); metrics in `train/metrics.csv`"
    start = time.perf_counter()
    result = train(out / "dataset.zarr", run, config, resume=(run / "state").is_dir(), progress=False)
    wall = time.perf_counter() - start  # the stage's, with loading and validation: what the user waits
    log(f"train: {result.steps} steps in {wall:.0f} s -> {run / 'checkpoint'}")
    val = "-" if result.val_loss is None else f"{result.val_loss:.4g}"
    return (f"{result.steps} steps in {wall:.0f} s, train loss {result.train_loss:.4g}, validation loss {val}, "
            f"{result.samples_per_s:.0f} samples/s")


def _differs_beyond_length(a, b) -> bool:
    """Two policy configs that differ in more than train_steps (a longer run resumes the shorter one)."""
    a, b = dataclasses.asdict(a), dataclasses.asdict(b)
    a.pop("train_steps"), b.pop("train_steps")
    return a != b


def _dataset_digest(dataset: Path) -> str | None:
    """sha256 of the replay buffer's arrays (None where there is none: train() then says so)."""

    try:
        buffer = ReplayBuffer(dataset)
    except DatasetError:
        return None
    digest = hashlib.sha256()
    for array in (buffer.image, buffer.tool_pose, buffer.action, buffer.episode_ends):
        digest.update(np.ascontiguousarray(array).tobytes())
    return digest.hexdigest()


def _checkpoint_digest(checkpoint: Path) -> str | None:
    weights = checkpoint / "model.safetensors"  # missing: evaluate() says so in one line
    return hashlib.sha256(weights.read_bytes()).hexdigest() if weights.is_file() else None


def _evaluate(request: PipelineRequest, out: Path, log) -> list[dict]:
    summary, marker = out / "eval" / "summary.json", out / "eval" / "pipeline.json"
    scenario_text = yaml_dump_typed(deployment_scenario(request))
    asked = {"seeds": list(request.seeds), "checkpoint_sha256": _checkpoint_digest(out / "train" / "checkpoint"),
             "scenario_sha256": hashlib.sha256(scenario_text.encode()).hexdigest()}  # e.g. another robot camera
    if summary.is_file() and marker.is_file() and json.loads(marker.read_text()) == asked:
        log(f"evaluate: {summary} already has seeds {request.seeds[0]}-{request.seeds[-1]} of this checkpoint")
        return json.loads(summary.read_text())["conditions"]
    write_atomic(out / "scenario.yaml", scenario_text)
    rows = evaluate(out / "scenario.yaml", str(out / "train" / "checkpoint"), list(request.seeds), [Conditions()],
                    out / "eval", workers=request.jobs, playback_seeds=(request.seeds[0],))
    write_atomic(marker, json.dumps(asked) + "\n")  # last: the stage is done for this checkpoint
    log(f"evaluate: {rows[0]['successes']}/{rows[0]['episodes']} on seeds {request.seeds[0]}-{request.seeds[-1]}")
    return rows


def run_pipeline(request: PipelineRequest, log=print) -> Path:
    """Runs (or resumes) every stage asked for and writes out/report.md; returns its path."""

    out = Path(request.out)
    out.mkdir(parents=True, exist_ok=True)
    deployment_scenario(request)  # a bad task, robot or camera fails before any stage runs
    sections = [f"# Tool-as-Interface pipeline: {request.task} on {request.robot}\n",
                f"Request: `{json.dumps(dataclasses.asdict(request))}`\n"]
    if request.source == "robot":
        if "collect" in request.stages:
            c = _record_robot(request, out, log)
            budget = "" if request.budget_s is None else f" to fill a budget of {request.budget_s:g} s"
            sections.append(f"## Robot demonstrations (the task's demonstrator)\n\n{c['kept']} kept{budget}, "
                            f"{c['discarded']} discarded, {c['demo_seconds']} s of demonstration; seen by the task "
                            f"scenario's camera, where the policy is evaluated.\n")
    elif "collect" in request.stages:
        c = _collect(request, out, log)
        sections.append(f"## Human demonstrations\n\n{c['kept']} kept, {c['discarded']} discarded (seeds "
                        f"{c['seeds'][0]}..{c['seeds'][-1]}), {c['demo_seconds']} s of two-view video, recorded in "
                        f"{c['wall_seconds']} s. view0 at eye {list(request.camera[0])} looking at "
                        f"{list(request.camera[1])}: the robot camera's pose.\n")
    if "process" in request.stages and request.source == "human":
        sections.append(f"## Perception (against the recordings' ground truth)\n\n{_process(request, out, log)}\n")
    if "train" in request.stages:
        t = _train(request, out, log)
        sections.append(f"## Policy\n\n{t}; loss curve: `train/loss.png`\n")
    if "evaluate" in request.stages:
        rows = _evaluate(request, out, log)
        paper = TASKS[request.task].paper
        completion = f", {paper['completion_time_s']:g} s mean completion time" if paper['completion_time_s'] else ""
        sections.append(f"## Evaluation on {request.robot} (unseen seeds)\n\n{summary_table(rows)}\n\n"
                        f"The paper's human-video policy on this task: {paper['success']} successes"
                        + completion
                        + ".\n\n"
                        "![paths](eval/paths.png) ![success](eval/success.png)\n")
    report = out / "report.md"
    write_atomic(report, "\n".join(sections))
    return report
