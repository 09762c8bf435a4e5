"""Robot-demonstration datasets: the task demonstrator executed by the robot, seen by the deployment camera.

Each episode runs ``diagrams/<task>_<robot>.yaml`` (the demonstrator drives the station) and
records, every policy step (10 Hz), what a policy would see at that replan — the masked camera
image and the measured ``X_TaskTool`` — and the commanded ``X_TaskTool`` as the action. Only
successful episodes are kept (a failed one is discarded and counted). This is both the test bed
for the policy and, later, the paper's "DP on robot data" baseline.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tia_drake.config import ConfigError
from tia_drake.frames import pose_to_vector9
from tia_drake.oracle import scenario_for
from tia_drake.policy.dataset import Episode, write_dataset
from tia_drake.scenario import replace
from tia_drake.simulate import run_scenario


@dataclass
class RecordStats:
    kept: int
    discarded: int
    steps: int
    seeds: list[int]


def record_episode(scenario) -> tuple[Episode, dict]:
    """Runs one demonstrator episode (through run_scenario) and returns its steps and the task status."""
    if not scenario.cameras:
        raise ConfigError(f"scenario for {scenario.task}/{scenario.robot}: a robot-demo dataset needs a camera")
    images, poses, actions = [], [], []

    def on_step(station, context):
        # At a step boundary the next replan sees the image sampled one period earlier and the pose now
        # (events at the same instant read pre-update values); record exactly that pairing.
        diagram = station.diagram
        images.append(np.array(diagram.GetOutputPort(f"{station.cameras[0].name}_masked_rgb").Eval(context),
                               dtype=np.uint8))
        poses.append(pose_to_vector9(diagram.GetOutputPort("X_TaskTool_measured").Eval(context)))
        actions.append(pose_to_vector9(diagram.GetOutputPort("X_TaskTool_commanded").Eval(context)))

    result = run_scenario(scenario, record=False, on_step=on_step)
    episode = Episode(np.stack(images), np.stack(poses).astype(np.float32), np.stack(actions).astype(np.float32))
    return episode, {"success": bool(result.summary["success"]),
                     "completion_time_s": result.summary["completion_time_s"]}


def record_robot_demos(task: str, robot: str, episodes: int, out: str | Path, seed_start: int = 1000,
                       max_attempts: int | None = None, progress=None, budget_s: float | None = None) -> RecordStats:
    """Records `episodes` successful demonstrations (seeds from `seed_start`) into the zarr at `out`; with
    `budget_s`, as many as it takes for the kept ones to last that many seconds together (at most
    `episodes`): the paper's robot demonstrations collected in the human demonstrations' time."""

    logging.getLogger("drake").setLevel(logging.ERROR)
    base = scenario_for(task, robot)
    base.meshcat.enabled = False
    kept, seeds, discarded = [], [], 0
    seed = seed_start
    limit = max_attempts if max_attempts is not None else 2 * episodes + 10
    def enough() -> bool:
        if budget_s is not None and sum(len(e.action) for e in kept) / base.policy.rate >= budget_s:
            return True
        return len(kept) >= episodes

    while not enough():
        if seed - seed_start >= limit:
            raise RuntimeError(f"{task}/{robot}: only {len(kept)} of {episodes} demonstrations succeeded "
                               f"in {limit} attempts")
        episode, status = record_episode(replace(base, seed=seed))
        if status["success"]:
            kept.append(episode)
            seeds.append(seed)
        else:
            discarded += 1
        if progress is not None:
            progress(seed, status["success"])
        seed += 1
    camera = base.cameras[0]
    write_dataset(out, kept, {"source": "robot_demonstrator", "task": task, "robot": robot, "camera": camera.name,
                              "camera_eye": list(camera.eye), "camera_target": list(camera.target),
                              "rate_hz": base.policy.rate, "seeds": seeds, "discarded": discarded,
                              "view": "deployment camera, embodiment masked", "augmentation": "none",
                              "budget_s": budget_s})
    return RecordStats(len(kept), discarded, sum(len(e.action) for e in kept), seeds)
