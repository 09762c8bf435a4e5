"""Training augmentation: arm silhouettes (seeded, black only, the same in every observation step, above the work)
and proprio noise (positions only, seeded, never on the labels or in validation)."""

import numpy as np
import pytest

from tia_drake.config import ConfigError
from tia_drake.policy.augmentation import arm_silhouette, paste_arm_silhouettes
from tia_drake.policy.configuration import PolicyConfig


def _images(b=32, to=2, size=64):
    return np.random.default_rng(3).integers(1, 256, (b, to, size, size, 3), dtype=np.uint8)  # no black pixel yet


def test_silhouettes_are_seeded_black_and_shared_by_the_observation_steps():
    images = _images()
    a = paste_arm_silhouettes(images, np.random.default_rng(7), probability=0.5)
    b = paste_arm_silhouettes(images, np.random.default_rng(7), probability=0.5)
    c = paste_arm_silhouettes(images, np.random.default_rng(8), probability=0.5)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert np.array_equal(images, _images())  # the input is not touched
    changed = np.any(a != images, axis=-1)  # [B, To, H, W]
    assert np.all(a[changed] == 0)  # every changed pixel is black; every other pixel is as it was
    assert np.array_equal(changed[:, 0], changed[:, 1])  # one arm per sample, in both observation steps
    pasted = changed.reshape(len(images), -1).any(axis=1)
    assert 8 <= pasted.sum() <= 24  # about half the samples of 32
    share = changed[pasted][:, 0].mean(axis=(1, 2))
    assert share.min() > 0.01 and share.max() < 0.6  # an arm, not a speck or the whole image


def test_probability_zero_and_one():
    images = _images(b=8)
    assert np.array_equal(paste_arm_silhouettes(images, np.random.default_rng(0), 0.0), images)
    every = paste_arm_silhouettes(images, np.random.default_rng(0), 1.0)
    assert np.all(np.any(every != images, axis=(1, 2, 3, 4)))


def test_an_arm_enters_from_an_edge_and_stays_above_the_work():
    for seed in range(50):
        mask = arm_silhouette(np.random.default_rng(seed), 128, reach=0.6)
        rows, cols = np.nonzero(mask)
        assert rows.size > 0
        assert rows.min() == 0 or cols.min() == 0 or cols.max() == 127  # it comes in from outside the view
        # the lowest link ends at row 0.6 * 128 = 77; its round end and the line's width add half a width
        assert rows.max() <= 77 + 0.3 * 128 / 2 + 1


def test_config_checks_the_augmentation_fields():
    assert PolicyConfig().arm_mask_probability == 0.0  # off unless a recipe asks for it
    with pytest.raises(ConfigError, match="arm_mask_probability"):
        PolicyConfig(arm_mask_probability=1.5)
    with pytest.raises(ConfigError, match="arm_mask_max"):
        PolicyConfig(arm_mask_max=0)
    with pytest.raises(ConfigError, match="proprio_noise_m"):
        PolicyConfig(proprio_noise_m=-0.01)
    with pytest.raises(ConfigError, match="start_weight"):
        PolicyConfig(start_weight=0.0)


def test_proprio_noise_moves_positions_only_and_is_seeded(tmp_path):
    from tia_drake.policy.dataset import Episode, ReplayBuffer, SequenceSampler, write_dataset
    from tia_drake.policy.train import _batch

    pose = np.tile(np.array([0.1, -0.2, 0.3, 1, 0, 0, 0, 1, 0], np.float32), (20, 1))
    write_dataset(tmp_path / "d.zarr", [Episode(np.zeros((20, 16, 16, 3), np.uint8), pose, pose)], {})
    sampler = SequenceSampler(ReplayBuffer(tmp_path / "d.zarr"), [0], horizon=8, n_obs_steps=2, n_action_steps=4)
    config = PolicyConfig(image_size=16, horizon=8, n_action_steps=4, proprio_noise_m=0.03)
    a, b = _batch(sampler, np.arange(10), config, step=3), _batch(sampler, np.arange(10), config, step=3)
    assert all(np.array_equal(a[k], b[k]) for k in a)  # the same step, the same noise
    noise = a["tool_pose"][..., :3].numpy() - pose[0, :3]
    assert 0.02 < noise.std() < 0.04  # the std asked for (60 draws)
    assert np.array_equal(a["tool_pose"][..., 3:].numpy(), np.broadcast_to(pose[0, 3:], (10, 2, 6)))  # rotation kept
    assert np.array_equal(a["action"].numpy(), np.broadcast_to(pose[0], (10, 8, 9)))  # the labels are never noised
    clean = _batch(sampler, np.arange(10))  # validation batches: no config, no noise
    assert np.array_equal(clean["tool_pose"].numpy(), np.broadcast_to(pose[0], (10, 2, 9)))
