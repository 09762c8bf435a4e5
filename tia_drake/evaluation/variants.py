"""`tia experiment` for the paper's experiments that compare trained policies: every row is a pipeline run
(`tia pipeline`, with the one thing the row changes) evaluated under the experiment's conditions.

    table1             per task, the human-video policy against a diffusion policy trained on the task's
                       demonstrator executed by the robot, as many demonstrations as fill the human ones'
                       seconds (the same collection time; the robot's are slower)
    camera-robustness  the hammer policy with random crops and novel-view augmentation (RC+VA), random
                       crops only (RC, the default recipe) and neither, across camera pose offsets
    segmentation       wine and soccer with embodiment masking and without it (the hand left in the
                       training images, the arm in the robot's)

A run lives in runs/pipeline/<task>_<robot><suffix>. A row whose run has no checkpoint yet is not guessed:
the table lists the command that makes it (each is hours on two cores), and `--run-missing` runs them here.
"""

from __future__ import annotations

import json
import shlex
from dataclasses import dataclass, field
from pathlib import Path

from pydrake.common.yaml import yaml_dump_typed

from tia_drake.evaluation.conditions import Conditions
from tia_drake.evaluation.end_to_end import PipelineRequest, _policy_config, deployment_scenario, run_pipeline
from tia_drake.evaluation.evaluate import EvaluationError, evaluate
from tia_drake.files import write_atomic

TABLE1_TASKS = ("hammer", "scoop", "flip_egg", "flip_bun", "flip_patty", "wine", "soccer")


@dataclass(frozen=True)
class Variant:
    label: str
    suffix: str  # of the run's folder
    changes: dict = field(default_factory=dict)  # PipelineRequest fields


@dataclass(frozen=True)
class VariantExperiment:
    name: str
    what: str
    paper: str
    tasks: tuple[str, ...]
    variants: tuple[Variant, ...]
    conditions: tuple[Conditions, ...] = (Conditions(),)


def _camera_offsets() -> tuple[Conditions, ...]:
    out = [Conditions()]
    out += [Conditions(camera_offset=o) for o in ((0.05, 0.0, 0.0), (-0.05, 0.0, 0.0), (0.0, 0.0, 0.05))]
    out += [Conditions(camera_yaw_deg=y) for y in (-20.0, -10.0, 10.0, 20.0)]
    return tuple(out)


HUMAN = Variant("human video", "")
VARIANT_EXPERIMENTS = {
    "table1": VariantExperiment(
        "table1", "success and completion time per task, the human-video policy against one trained on robot "
        "demonstrations collected in the same time", "a higher success rate for the human-video policy than for the "
        "teleoperated robot-demonstration one, from less collection time (its per-task numbers are not transcribed "
        "here)", TABLE1_TASKS,
        (HUMAN, Variant("robot demos", "_robot", {"source": "robot"}))),
    "camera-robustness": VariantExperiment(
        "camera-robustness", "success across camera pose offsets with random crops and novel-view augmentation "
        "(RC+VA), random crops only (RC) and neither", "RC+VA the most robust to a camera moved from where the "
        "demonstrations saw the task, neither the least (numbers not transcribed here)", ("hammer",),
        (Variant("RC+VA", "_rcva", {"novel_views": 2, "crop_fraction": 0.9}),
         Variant("RC", "_rc", {"crop_fraction": 0.9}), Variant("neither", "_nocrop", {"crop_fraction": 1.0})),
        _camera_offsets()),
    "segmentation": VariantExperiment(
        "segmentation", "with and without embodiment masking", "wine 8/10 with masking vs 0/10 without, soccer "
        "6/10 vs 2/10", ("wine", "soccer"), (HUMAN, Variant("no masking", "_unmasked", {"masking": False}))),
}
OPTIONS = {"source": "--source", "novel_views": "--novel-views", "crop_fraction": "--crop-fraction",
           "budget_s": "--budget-s"}


def run_folder(task: str, robot: str, variant: Variant, runs: Path = Path("runs") / "pipeline") -> Path:
    """The variant's run; the task's default run where the variant asks for nothing else (the hammer recipe
    trains without random crops: its "neither" row is `tia pipeline --task hammer`), so no run is made twice."""

    default = PipelineRequest(task, "")
    same = all(getattr(default, k) == v or (k == "crop_fraction" and _policy_config(default).crop_fraction == v)
               for k, v in variant.changes.items())
    return Path(runs) / f"{task}_{robot}{'' if same else variant.suffix}"


def request_changes(task: str, robot: str, variant: Variant, runs: Path) -> dict | None:
    """The variant's PipelineRequest fields; a robot-demonstration row takes its time budget from the human
    run's demonstrations (None while that run has not collected them)."""
    changes = dict(variant.changes)
    if changes.get("source") == "robot":
        collected = run_folder(task, robot, HUMAN, runs) / "collect.json"
        if not collected.is_file():
            return None
        changes["budget_s"] = json.loads(collected.read_text())["demo_seconds"]
    return changes


def pipeline_command(task: str, robot: str, variant: Variant, runs: Path, changes: dict | None) -> str:
    """The `tia pipeline` command line that makes a row's run."""
    words = ["tia", "pipeline", "--task", task, "--robot", robot]
    for key, value in (changes or variant.changes).items():
        if key == "masking":
            words += [] if value else ["--no-masking"]
        else:
            words += [OPTIONS[key], str(value)]
    note = ""
    if changes is None and variant.changes.get("source") == "robot":  # the human run's seconds, once collected
        words += ["--budget-s", "SECONDS"]
        note = f"  # SECONDS: demo_seconds in {run_folder(task, robot, HUMAN, runs) / 'collect.json'}, once it exists"
    return shlex.join(words + ["--out", str(run_folder(task, robot, variant, runs)), "--stages",
                               "collect,process,train"]) + note


def run_variant_experiment(name: str, robot: str, seeds: list[int], out: str | Path,
                           tasks: tuple[str, ...] | None = None, workers: int = 2, ray_address: str | None = None,
                           runs: str | Path = Path("runs") / "pipeline", run_missing: bool = False,
                           progress=None) -> str:
    """Evaluates every row whose run is trained (and, with `run_missing`, trains the others first); writes
    out/NAME/table.md and table.json, listing the commands of the rows still to run; returns the table."""

    if name not in VARIANT_EXPERIMENTS:
        raise EvaluationError(f"experiment {name!r}: expected one of {', '.join(VARIANT_EXPERIMENTS)}")
    experiment, runs, out = VARIANT_EXPERIMENTS[name], Path(runs), Path(out) / name
    rows, missing = [], []
    for task in tasks or experiment.tasks:
        for variant in experiment.variants:
            run = run_folder(task, robot, variant, runs)
            changes = request_changes(task, robot, variant, runs)
            checkpoint = run / "train" / "checkpoint"
            if not (checkpoint / "normalizer.json").is_file() and run_missing and changes is not None:
                run_pipeline(PipelineRequest(task, str(run), robot, stages=("collect", "process", "train"), **changes))
            if not (checkpoint / "normalizer.json").is_file():
                missing.append(pipeline_command(task, robot, variant, runs, changes))
                continue
            request = PipelineRequest(task, str(run), robot, **(changes or {}))
            write_atomic(run / "scenario.yaml", yaml_dump_typed(deployment_scenario(request)))
            where = out / task / (variant.suffix.strip("_") or "default")
            for row in evaluate(run / "scenario.yaml", str(checkpoint), seeds, list(experiment.conditions), where,
                                workers, ray_address, progress=progress):
                rows.append({"task": task, "policy": variant.label, **row})
    text = variant_table(experiment, robot, seeds, rows, missing)
    write_atomic(out / "table.md", text)
    write_atomic(out / "table.json", json.dumps({"experiment": name, "robot": robot, "seeds": seeds, "rows": rows,
                                                 "not_run": missing}, indent=1) + "\n")
    return text


def variant_table(experiment: VariantExperiment, robot: str, seeds: list[int], rows: list[dict],
                  missing: list[str]) -> str:
    lines = [f"# {experiment.name}: {experiment.what}\n", f"robot {robot}, seeds {seeds[0]}-{seeds[-1]}\n",
             "| task | policy | condition | success | 95 % CI | completion time mean (s) |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        mean = "-" if r["completion_time_mean_s"] is None else f"{r['completion_time_mean_s']:.2f}"
        lines.append(f"| {r['task']} | {r['policy']} | {r['condition']} | {r['successes']}/{r['episodes']} | "
                     f"{100 * r['ci95'][0]:.0f}-{100 * r['ci95'][1]:.0f} % | {mean} |")
    if not rows:
        lines.append("| (no row has a trained policy yet) | | | | | |")
    if missing:
        lines += ["", "Rows not run yet (their pipeline runs, then this experiment again):", "", "```bash",
                  *missing, "```"]
    lines += ["", f"The paper: {experiment.paper}."]
    return "\n".join(lines) + "\n"
