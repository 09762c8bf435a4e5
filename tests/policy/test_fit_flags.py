"""Poorly fitted labels: perception writes each step's tool-fit IoU, and a recipe's min_fit_iou keeps the
windows that hold such a step out of training."""

import numpy as np
import pytest

from tia_drake.config import ConfigError
from tia_drake.perception.pipeline import EpisodePerception, step_fit
from tia_drake.policy.configuration import PolicyConfig
from tia_drake.policy.dataset import DatasetError, Episode, ReplayBuffer, SequenceSampler, write_dataset
from tia_drake.policy.train import _sampling_weights


def _episode(length: int, fit: np.ndarray | None) -> Episode:
    pose = np.tile(np.r_[0.0, 0.0, 0.1, 1.0, 0, 0, 0, 1.0, 0], (length, 1)).astype(np.float32)
    pose[:, 0] = np.linspace(0.0, 0.1, length)
    return Episode(np.zeros((length, 8, 8, 3), np.uint8), pose, pose, fit)


def test_a_steps_fit_is_the_worse_of_its_frame_and_the_next():
    iou = np.array([0.9, 0.8, 0.3, 0.85, 0.9, 0.7])
    result = EpisodePerception(None, None, None, None, None, np.zeros(6), iou)
    np.testing.assert_allclose(step_fit(result, 1, 4), [0.3, 0.3, 0.85, 0.7])


def test_windows_with_a_poorly_fitted_step_are_not_sampled(tmp_path):
    fit = np.full(30, 0.8, np.float32)
    fit[12] = 0.4  # one poor label in the first episode
    write_dataset(tmp_path / "d.zarr", [_episode(30, fit), _episode(20, np.full(20, 0.9, np.float32))], {})
    buffer = ReplayBuffer(tmp_path / "d.zarr")
    np.testing.assert_allclose(buffer.fit_iou[:30], fit)
    sampler = SequenceSampler(buffer, [0, 1], horizon=8, n_obs_steps=2, n_action_steps=4)
    config = PolicyConfig(horizon=8, n_obs_steps=2, n_action_steps=4, min_fit_iou=0.6)
    weights = _sampling_weights(sampler, config)
    dropped = [k for k in range(len(sampler)) if 12 in sampler.indices(k)]
    assert dropped and all(weights[k] == 0 for k in dropped)
    assert np.isclose(weights.sum(), 1.0) and (weights > 0).sum() == len(sampler) - len(dropped)
    assert _sampling_weights(sampler, PolicyConfig(horizon=8, n_obs_steps=2, n_action_steps=4)) is None  # default
    with pytest.raises(DatasetError, match="fitted under IoU 0.95"):
        sampler.fit_weights(0.95)
    with pytest.raises(ConfigError, match="min_fit_iou"):
        PolicyConfig(min_fit_iou=1.5).validate()


def test_a_dataset_without_fit_scores_trains_on_every_window(tmp_path):
    write_dataset(tmp_path / "d.zarr", [_episode(20, None)], {})
    buffer = ReplayBuffer(tmp_path / "d.zarr")
    assert buffer.fit_iou is None
    sampler = SequenceSampler(buffer, [0], horizon=8, n_obs_steps=2, n_action_steps=4)
    assert (sampler.fit_weights(0.6) == 1).all()
