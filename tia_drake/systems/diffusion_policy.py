"""DiffusionPolicySystem: the trained policy as the deployment diagram's action source.

The system is an ``ActionChunkPlayer`` whose source runs a checkpoint: at each 10 Hz replan it
appends the masked image and the measured ``X_TaskTool`` to the observation history; when the
queued actions are used up it runs the network (DDIM, ``num_inference_steps``) on the last
``n_obs_steps`` observations and queues the ``n_action_steps`` actions from "now" on. History,
queue and the noise counter are the source's state, which the player keeps in its Context, so
resetting a context resets the policy and the same seed gives the same episode.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from tia_drake.frames import pose_to_vector9
from tia_drake.policy.checkpoint import load_policy
from tia_drake.policy.runtime import configure_torch, resolve_device
from tia_drake.policy.source import ActionChunk, Observation
from tia_drake.systems.action_chunk_player import ActionChunkPlayer


@dataclass(frozen=True)
class PolicyState:
    images: tuple = ()  # last n_obs_steps masked images [H, W, 3] uint8
    poses: tuple = ()  # last n_obs_steps X_TaskTool as [9]
    queue_times: np.ndarray | None = None  # absolute times of the queued actions
    queue: np.ndarray | None = None  # [K, 9] queued X_TaskTool actions
    inferences: int = 0  # seeds the sampling noise of the next inference


class DiffusionPolicySource:
    """ActionSource over a checkpoint folder (model.safetensors + config.json + normalizer.json)."""

    uses_image = True
    uses_objects = False

    def __init__(self, checkpoint: str | Path, seed: int = 0, device: str = "cpu"):
        self.model = load_policy(checkpoint).to(resolve_device(device))
        self.config = self.model.config
        configure_torch(self.config.torch_threads)  # before the sampler's session is made
        self.model.prepare_inference()
        self.seed = int(seed)

    def initial_state(self) -> PolicyState:
        return PolicyState()

    def plan(self, observation: Observation, state: PolicyState):
        c = self.config
        if observation.image is None or observation.image.shape != (c.image_size, c.image_size, 3):
            shape = None if observation.image is None else observation.image.shape
            raise ValueError(f"the policy expects {c.image_size}x{c.image_size}x3 camera images, got {shape}")
        image = np.array(observation.image, dtype=np.uint8)
        pose = pose_to_vector9(observation.X_TaskTool).astype(np.float32)
        images = (state.images + (image,))[-c.n_obs_steps:]
        poses = (state.poses + (pose,))[-c.n_obs_steps:]
        while len(images) < c.n_obs_steps:  # the first replans repeat the first observation (dataset padding)
            images, poses = (images[0],) + images, (poses[0],) + poses
        t = observation.time
        times, queue, inferences = state.queue_times, state.queue, state.inferences
        if queue is None or t > times[-1] + 1e-9:  # the queue is used up: infer the next chunk
            generator = torch.Generator().manual_seed(self.seed * 1_000_003 + inferences)
            actions = self.model.predict_action(torch.from_numpy(np.stack(images))[None],
                                                torch.from_numpy(np.stack(poses))[None], generator)[0].numpy()
            start = c.n_obs_steps - 1  # the action for "now"
            queue = actions[start:start + c.n_action_steps].astype(float)
            times = t + c.step_dt * np.arange(len(queue))
            inferences += 1
        keep = times >= t - 1e-9
        chunk = ActionChunk(times[keep], queue[keep]) if keep.sum() > 1 else \
            ActionChunk(np.array([t, t + c.step_dt]), np.repeat(queue[keep][-1:], 2, axis=0))
        return chunk, PolicyState(images, poses, times, queue, inferences)


class DiffusionPolicySystem(ActionChunkPlayer):
    """.. pydrake_system::
        name: DiffusionPolicySystem
        input_ports:
        - X_TaskTool_measured
        - image
        - objects (unused)
        output_ports:
        - X_TaskTool

    An ActionChunkPlayer running a DiffusionPolicySource at the policy rate.
    """

    def __init__(self, checkpoint: str | Path, period: float, seed: int = 0, device: str = "cpu"):
        source = DiffusionPolicySource(checkpoint, seed, device)
        size = source.config.image_size
        super().__init__(source, period, image_shape=(size, size, 3))
        self.source = source
