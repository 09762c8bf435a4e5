"""The deployment robot's arm blacked out in the human demonstrations' training images.

At deployment the masker blacks out the robot arm; in the human video the segmenter blacks out the hand and
forearm. The two black shapes differ (from the hammer's policy camera the UR5e's wrist and forearm reach in
from the upper left, several times as wide as a forearm coming down from the top), and a policy trained on one
meets the other only at deployment. Measured with the 13/20 hammer checkpoint: on the demonstrations' own
frames it plans the strike 5-6 mm (median) from where the demonstrator struck, on held-out demonstrations as
on trained ones, yet closed loop on the robot half of its episodes strike 20-50 mm from the nail, on the
demonstrations' own nails (seeds 1000-1019) as often as on unseen ones (10/20 and 13/20); giving the robot
twice the joint speed (so it lags no more) changed nothing (10/20).

So before training, every demonstration is replayed open loop on the deployment robot: its action labels (the
perceived tool poses, a step ahead, as the policy's actions are played) through the station's differential
IK in the deployment scenario, and the arm's silhouette the masker makes at each frame time is blacked out in
that frame as well. A training image then shows both embodiments masked, a deployment image the robot's
alone, which the union covers. Nothing of the recordings' ground truth is read: the replay scene's nail is put
(by the scenario seed) as far as it goes from the episode's lowest perceived tool position, where the strike
is, so the replayed hammer meets nothing.
"""

from __future__ import annotations

import logging
import multiprocessing
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tia_drake.policy.dataset import Episode, ReplayBuffer, write_dataset

_SEED_CANDIDATES = 200  # scenario seeds searched for the replay's out-of-the-way object placement


@dataclass(frozen=True)
class LabelReplaySource:
    """An ActionSource playing a fixed task-frame pose sequence, pose k at k * dt (held after the last)."""

    poses: np.ndarray  # [L, 9] X_TaskTool as pose_to_vector9
    dt: float
    chunk_steps: int = 8
    uses_image = False
    uses_objects = False

    def initial_state(self):
        return None

    def plan(self, observation, state):
        from tia_drake.policy.source import ActionChunk

        first = int(np.floor(observation.time / self.dt + 1e-6))
        k = np.arange(first, first + self.chunk_steps + 1)
        return ActionChunk(k * self.dt, self.poses[np.clip(k, 0, len(self.poses) - 1)]), state


@dataclass(frozen=True)
class _Replay:
    scenario: str  # deployment scenario YAML
    seed: int
    actions: np.ndarray  # [L, 9]
    dt: float


def out_of_the_way_seed(task_name: str, point_xy: np.ndarray) -> int:
    """The scenario seed (0..199) whose sampled object position is farthest from `point_xy` (task frame)."""
    from tia_drake.tasks import TASKS

    task = TASKS[task_name]
    best, best_d = 0, -1.0
    for seed in range(_SEED_CANDIDATES):
        values = [np.asarray(v, dtype=float) for v in task.sample(seed).values()
                  if isinstance(v, (list, tuple)) and len(v) in (2, 3)]
        if not values:
            return 0
        d = min(np.linalg.norm(v[:2] - point_xy) for v in values)
        if d > best_d:
            best, best_d = seed, d
    return best


def _arm_silhouettes(replay: _Replay) -> np.ndarray:
    """[L, H, W] bool: the pixels the masker changes at each frame time of the replayed episode."""
    logging.getLogger("drake").setLevel(logging.ERROR)
    from tia_drake.scenario import load_scenario, replace
    from tia_drake.simulate import run_scenario

    scenario = replace(load_scenario(replay.scenario), seed=replay.seed,
                       duration=replay.dt * (len(replay.actions) - 1) + 1e-6)
    scenario.task_options.stop_after_success = -1.0
    scenario.meshcat.enabled = False
    camera = scenario.cameras[0].name
    masks: list[np.ndarray] = []

    def record(station, context):
        if len(masks) < len(replay.actions):
            raw = np.array(station.diagram.GetOutputPort(f"{camera}_rgb").Eval(context).data)[..., :3]
            masked = np.array(station.diagram.GetOutputPort(f"{camera}_masked_rgb").Eval(context).data)[..., :3]
            masks.append(np.any(raw != masked, axis=-1))

    run_scenario(scenario, record=False, source=LabelReplaySource(replay.actions, replay.dt), on_step=record)
    while len(masks) < len(replay.actions):  # the last frame time may fall just past the run's end
        masks.append(masks[-1])
    return np.stack(masks)


def paste_robot_arm(dataset: str | Path, scenario: str | Path, out: str | Path, jobs: int = 2,
                    attrs: dict | None = None) -> dict:
    """Writes `out`: `dataset` with, in every image, the deployment robot's arm blacked out where the masker
    blacks it out when the robot replays that episode's actions in `scenario`. Returns the summary."""
    from tia_drake.scenario import load_scenario

    buffer = ReplayBuffer(dataset)
    loaded = load_scenario(scenario)
    camera = loaded.cameras[0]
    if (camera.height, camera.width) != buffer.image.shape[1:3]:
        raise ValueError(f"{scenario}: camera {camera.name} is {camera.width}x{camera.height}; the dataset's "
                         f"images are {buffer.image.shape[2]}x{buffer.image.shape[1]}")
    dt = 1.0 / float(buffer.attrs.get("rate_hz", loaded.policy.rate))
    if abs(dt * loaded.policy.rate - 1.0) > 1e-9:
        raise ValueError(f"{scenario}: the policy runs at {loaded.policy.rate:g} Hz; the dataset's steps are "
                         f"{1.0 / dt:g} Hz apart (a frame per policy step expected)")
    replays = []
    for e in buffer.episode_slices():
        actions = buffer.action[e]
        strike = actions[int(np.argmin(actions[:, 2])), :2]
        replays.append(_Replay(str(scenario), out_of_the_way_seed(loaded.task, strike), actions, dt))
    if jobs > 1 and len(replays) > 1:
        with multiprocessing.get_context("spawn").Pool(min(jobs, len(replays))) as pool:
            silhouettes = pool.map(_arm_silhouettes, replays)
    else:
        silhouettes = [_arm_silhouettes(r) for r in replays]
    episodes, covered = [], []
    for e, arm in zip(buffer.episode_slices(), silhouettes):
        image = buffer.image[e].copy()
        image[arm] = 0
        covered.append(arm.mean(axis=(1, 2)))
        episodes.append(Episode(image, buffer.tool_pose[e], buffer.action[e]))
    covered = np.concatenate(covered)
    summary = {"robot": loaded.robot, "scenario": str(scenario), "episodes": len(episodes),
               "arm_pixels_mean_fraction": round(float(covered.mean()), 4),
               "arm_pixels_max_fraction": round(float(covered.max()), 4)}
    write_dataset(out, episodes, {**buffer.attrs, **(attrs or {}), "robot_arm_masks": summary})
    return summary
