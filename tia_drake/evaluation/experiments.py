"""`tia experiment NAME`: the paper's robustness experiments that vary the deployment, not the training —
each a list of conditions evaluated with one policy, written as a table beside what the paper reports.

    shake         camera shaking, base shaking, both: amplitude and frequency sweeps (up to above the
                  10 Hz control rate); each camera shake again with the view stabilised (camera.stabilise)
    perturbation  the task's human perturbation (nail moved, meatball thrown in, egg put back, bottle put
                  back) at a time in the episode, against none
    tools         a pan-flipping policy with each of the five pans
    action-frame  the policy's actions through the task frame measured every step, the robot base frame
                  (the task frame calibrated once) or the camera frame (a once-calibrated camera extrinsic),
                  without shaking, with the camera shaking and with the base shaking. Labels in the base or
                  camera frame differ from task-frame labels by the calibration (the demonstrations' camera
                  stands still), so one policy serves: what changes is the frame its actions and proprio
                  go through at deployment (scenario control.action_frame).

The experiments that compare trained policies are in variants.py (table1, camera-robustness, segmentation:
a pipeline run per row) and smoothness.py (two policies' paths).
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path

from tia_drake.evaluation.conditions import Conditions
from tia_drake.evaluation.evaluate import EvaluationError, evaluate, summary_table
from tia_drake.files import write_atomic
from tia_drake.scenario import load_scenario

PANS = ("pan_large", "pan_medium", "pan_small", "pan_tiny", "pan_square")


@dataclass(frozen=True)
class Experiment:
    name: str
    what: str
    paper: str  # what the paper reports for it, in words (its figures' numbers are not transcribed here)
    conditions: tuple[Conditions, ...]


def _shake() -> tuple[Conditions, ...]:
    out = [Conditions()]
    out += [Conditions(camera_shake_deg=a, camera_shake_hz=1.0) for a in (1.0, 2.0, 4.0)]
    out += [Conditions(camera_shake_deg=2.0, camera_shake_hz=f) for f in (0.5, 3.0, 15.0)]  # 15 Hz: above 10 Hz
    out += [Conditions(base_shake_m=a, base_shake_hz=1.0) for a in (0.01, 0.02, 0.04)]
    out += [Conditions(base_shake_m=0.02, base_shake_hz=f) for f in (0.5, 3.0)]
    out.append(Conditions(camera_shake_deg=2.0, camera_shake_hz=1.0, base_shake_m=0.02, base_shake_hz=1.0))
    # the same camera shakes with each image warped back into the still view by the camera's measured orientation
    out += [dataclasses.replace(c, stabilise=True) for c in out if c.camera_shake_deg]
    return tuple(out)


def _action_frame() -> tuple[Conditions, ...]:
    shakes = (Conditions(), Conditions(camera_shake_deg=2.0, camera_shake_hz=1.0),
              Conditions(base_shake_m=0.02, base_shake_hz=1.0))
    return tuple(dataclasses.replace(c, action_frame=f) for f in ("task", "base", "camera") for c in shakes)


EXPERIMENTS = {
    "shake": Experiment("shake", "camera shaking, base shaking and both; amplitude and frequency sweeps",
                        "robust to a moving camera and a moving base (task-frame actions and the marker)", _shake()),
    "perturbation": Experiment("perturbation", "the task's human perturbation 2 s into the episode, against none",
                               "recovers from human perturbations (nail moved, meatball thrown in, egg put back)",
                               (Conditions(), Conditions(perturb_time=2.0))),
    "tools": Experiment("tools", "a pan-flipping policy with each of the five pans",
                        "flips with pans of other sizes and shapes", tuple(Conditions(tool=p) for p in PANS)),
    "action-frame": Experiment("action-frame", "actions through the task, base or camera frame, still, with the "
                               "camera shaking (2 deg at 1 Hz) and with the base shaking (2 cm at 1 Hz)",
                               "task-frame actions keep working under camera and base motion; camera-frame "
                               "actions fail when the camera moves, base-frame ones when the base moves",
                               _action_frame()),
}


def run_experiment(name: str, scenario: str | Path, policy: str, seeds: list[int], out: str | Path,
                   workers: int = 2, ray_address: str | None = None, progress=None) -> str:
    """Evaluates every condition of experiment `name`; writes table.md and table.json under out/NAME and
    returns the table."""

    if name not in EXPERIMENTS:
        raise EvaluationError(f"experiment {name!r}: expected one of {', '.join(EXPERIMENTS)}")
    experiment = EXPERIMENTS[name]
    out = Path(out) / name
    conditions = list(experiment.conditions)
    if name == "tools":
        task = load_scenario(scenario).task
        if not task.startswith("flip"):
            raise EvaluationError(f"experiment tools: {scenario} is task {task!r}; the five pans are a flip_* task's")
    rows = evaluate(scenario, policy, seeds, conditions, out, workers, ray_address, progress=progress)
    text = (f"# {name}: {experiment.what}\n\npolicy {policy}, scenario {scenario}, seeds {seeds[0]}-{seeds[-1]}\n\n"
            f"{summary_table(rows)}\n\nThe paper: {experiment.paper}.\n")
    write_atomic(out / "table.md", text)
    write_atomic(out / "table.json", json.dumps({"experiment": name, "policy": policy, "scenario": str(scenario),
                                                 "seeds": seeds, "rows": rows}, indent=1) + "\n")
    return text
