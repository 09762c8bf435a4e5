"""The diffusion policy: config, model shapes, overfit, exact save/load, sampler, normaliser, bad input, resume."""

import dataclasses
import json

import numpy as np
import pytest
import torch
import zarr

from tia_drake.config import ConfigError
from tia_drake.policy.checkpoint import CheckpointError, load_policy, save_checkpoint
from tia_drake.policy.configuration import PolicyConfig
from tia_drake.policy.dataset import DatasetError, Episode, ReplayBuffer, SequenceSampler, write_dataset
from tia_drake.policy.modeling import DiffusionPolicy
from tia_drake.policy.train import train

TINY = dict(image_size=32, crop_fraction=0.875, horizon=8, n_obs_steps=2, n_action_steps=4,
            encoder_channels=[8, 16], encoder_strides=[2, 1], image_feature_dim=16, down_dims=[16, 32], n_groups=8,
            diffusion_step_embed_dim=16, batch_size=16, warmup_steps=10, learning_rate=3e-3,
            train_steps=400, checkpoint_every=100, torch_threads=1, val_fraction=0.0)


def _episode(rng, length=24, size=32) -> Episode:
    """A smooth made-up episode: the tool slides towards a target drawn as a bright square."""
    target = rng.uniform(-0.1, 0.1, 3)
    s = np.linspace(0, 1, length)[:, None]
    p = (1 - s) * np.array([0.0, 0.0, 0.2]) + s * target
    rot = np.tile([1.0, 0, 0, 0, 1.0, 0], (length, 1))
    pose = np.concatenate([p, rot], axis=1).astype(np.float32)
    image = np.zeros((length, size, size, 3), np.uint8)
    u, v = (np.clip((target[:2] + 0.1) / 0.2 * (size - 6), 0, size - 6)).astype(int)
    image[:, v:v + 6, u:u + 6] = 255
    action = np.concatenate([pose[1:], pose[-1:]])
    return Episode(image, pose, action)


@pytest.fixture
def dataset(tmp_path):
    rng = np.random.default_rng(0)
    path = tmp_path / "tiny.zarr"
    write_dataset(path, [_episode(rng), _episode(rng)], {"source": "test"})
    return path


def test_config_rejects_inconsistent_values_by_name():
    with pytest.raises(ConfigError, match="horizon"):
        PolicyConfig(horizon=6, n_obs_steps=2, n_action_steps=8)
    with pytest.raises(ConfigError, match="crop_fraction"):
        PolicyConfig(crop_fraction=1.5)
    with pytest.raises(ConfigError, match="down_dims"):
        PolicyConfig(down_dims=[60, 128])
    with pytest.raises(ConfigError, match="denoiser"):
        PolicyConfig(denoiser="transformer")
    assert PolicyConfig(denoiser="mlp", horizon=10).horizon == 10  # the mlp does not halve the horizon
    config = PolicyConfig(**TINY)
    assert PolicyConfig.from_json(config.to_json()) == config
    with pytest.raises(ConfigError, match="unknown"):
        PolicyConfig.from_json(json.dumps({"horizon_steps": 3}))


def test_model_shapes_and_default_size():
    config = PolicyConfig(**TINY)
    model = DiffusionPolicy(config).eval()
    image = torch.zeros((3, 2, 32, 32, 3), dtype=torch.uint8)
    pose = torch.zeros((3, 2, 9))
    assert model.condition(image, pose).shape == (3, 2 * (16 + 9))
    assert model.predict_action(image, pose, torch.Generator().manual_seed(0)).shape == (3, 8, 9)
    assert 3e6 < sum(p.numel() for p in DiffusionPolicy(PolicyConfig()).parameters()) < 1e7


@pytest.mark.parametrize("prediction_type, spacing, steps", [("sample", "leading", 10), ("epsilon", "leading", 10),
                                                            ("sample", "trailing", 2), ("sample", "trailing", 1)])
def test_sampling_update_is_diffusers_ddim_step(prediction_type, spacing, steps):
    model = DiffusionPolicy(PolicyConfig(**{**TINY, "prediction_type": prediction_type,
                                            "timestep_spacing": spacing, "num_inference_steps": steps}))
    steps, alpha, alpha_prev = model.ddim_plan()
    scheduler = model.sample_scheduler
    scheduler.set_timesteps(model.config.num_inference_steps)
    assert torch.equal(steps, scheduler.timesteps)
    assert steps[0] == (99 if spacing == "trailing" else 90)  # TINY trains 100 timesteps
    g = torch.Generator().manual_seed(0)
    for k, t in enumerate(scheduler.timesteps):
        x, output = torch.randn((3, 8, 9), generator=g), 1.5 * torch.randn((3, 8, 9), generator=g)  # some x0 clip
        expected = scheduler.step(output, t, x).prev_sample
        torch.testing.assert_close(model.ddim_step(output, x, alpha[k], alpha_prev[k]), expected, atol=1e-5, rtol=1e-5)


def test_normalizer_round_trips_and_maps_positions_to_unit_box():
    model = DiffusionPolicy(PolicyConfig(**TINY))
    model.set_normalizer([-0.2, -0.1, 0.0], [0.2, 0.3, 0.4])
    x = torch.tensor([[0.2, 0.3, 0.4, 1, 0, 0, 0, 1, 0], [-0.2, -0.1, 0.0, 0, 1, 0, 1, 0, 0]])
    y = model.normalize(x)
    np.testing.assert_allclose(y[:, :3].numpy(), [[1, 1, 1], [-1, -1, -1]], atol=1e-6)
    assert torch.equal(y[:, 3:], x[:, 3:])  # rotation_6d untouched
    np.testing.assert_allclose(model.unnormalize(y).numpy(), x.numpy(), atol=1e-6)


def test_sampler_pads_episode_edges_by_repeating_first_and_last_steps(dataset):
    buffer = ReplayBuffer(dataset, 32)
    sampler = SequenceSampler(buffer, [1], horizon=8, n_obs_steps=2, n_action_steps=4)
    start, stop = 24, 48
    first, last = sampler.indices(0), sampler.indices(len(sampler) - 1)
    assert first.tolist() == [start, start, start + 1, start + 2, start + 3, start + 4, start + 5, start + 6]
    assert last.tolist()[-4:] == [stop - 1] * 4 and last[1] == stop - 4  # "now" is the last-but-3 step
    assert len(sampler) == 24 - 8 + 1 + 4  # every step is "now" once, including the first and the last three
    batch = sampler.sample([0, 1])
    assert batch["image"].shape == (2, 2, 32, 32, 3) and batch["action"].shape == (2, 8, 9)
    p = sampler.start_weights(3.0, first_steps=4)  # windows 0-3 have "now" = steps 0-3 of the episode
    assert [sampler.indices(k)[1] - start for k in range(5)] == [0, 1, 2, 3, 4]
    np.testing.assert_allclose(p[:4], 3.0 / (3.0 * 4 + len(sampler) - 4))
    np.testing.assert_allclose(p[4:], 1.0 / (3.0 * 4 + len(sampler) - 4))
    np.testing.assert_allclose(sampler.start_weights(1.0, 4), 1.0 / len(sampler))


# the overfit tests' model: a learned set of two 12-step episodes of 16 px, 600 steps
OVERFIT = {**TINY, "image_size": 16, "crop_fraction": 1.0, "encoder_channels": [8], "encoder_strides": [1],
           "image_feature_dim": 8, "down_dims": [32, 64], "train_steps": 600, "checkpoint_every": 300,
           "learning_rate": 3e-3, "warmup_steps": 20, "ema_decay": 0.9}


def _two_episodes(tmp_path):
    """(dataset path, replay buffer, every window of it as one batch) of two short episodes."""
    rng = np.random.default_rng(0)
    path = tmp_path / "two.zarr"
    write_dataset(path, [_episode(rng, length=12, size=16), _episode(rng, length=12, size=16)], {"source": "test"})
    buffer = ReplayBuffer(path, 16)
    sampler = SequenceSampler(buffer, [0, 1], OVERFIT["horizon"], OVERFIT["n_obs_steps"], OVERFIT["n_action_steps"])
    return path, buffer, {k: torch.from_numpy(v) for k, v in sampler.sample(np.arange(len(sampler))).items()}


def test_model_overfits_two_episodes(tmp_path):
    """Trained on two short episodes, the loss on them (fixed noise and timesteps) falls >= 10x."""
    path, buffer, batch = _two_episodes(tmp_path)
    config = PolicyConfig(**OVERFIT)

    def loss(model):
        with torch.no_grad():
            return float(model.eval().compute_loss(batch, torch.Generator().manual_seed(5)))

    untrained = DiffusionPolicy(config)
    untrained.set_normalizer(*buffer.position_bounds())
    result = train(path, tmp_path / "run", config, progress=False)
    before, after = loss(untrained), loss(load_policy(tmp_path / "run" / "checkpoint"))
    assert after <= before / 10.0, (before, after)
    assert result.steps == 600 and (tmp_path / "run" / "loss.png").stat().st_size > 1000
    # ... and sampling reproduces the demonstrated positions (DDIM from noise), with every step count the
    # deployment might use; on a learned set 1-4 trailing steps plan within 2 mm (mean) of 10 leading steps
    trained = load_policy(tmp_path / "run" / "checkpoint")
    plans = {}
    for steps, spacing in ((10, "leading"), (4, "leading"), (2, "leading"), (4, "trailing"), (2, "trailing"),
                           (1, "trailing")):
        model = DiffusionPolicy(dataclasses.replace(config, num_inference_steps=steps, timestep_spacing=spacing))
        model.load_state_dict(trained.state_dict())
        plans[steps, spacing] = model.eval().predict_action(batch["image"], batch["tool_pose"],
                                                            torch.Generator().manual_seed(0))
        rms = float(((plans[steps, spacing][..., :3] - batch["action"][..., :3]) ** 2).mean().sqrt())
        assert rms < 0.01, (steps, spacing, rms)  # metres
    for few in ((4, "leading"), (4, "trailing"), (2, "trailing"), (1, "trailing")):
        gap = (plans[few][..., :3] - plans[10, "leading"][..., :3]).norm(dim=-1)
        assert float(gap.mean()) < 0.002 and float(gap.max()) < 0.006, few  # metres; 1 step: 1.4 / 5.1 mm


def test_the_mlp_denoiser_plans_what_the_unet_plans_on_a_learned_set(tmp_path):
    """Both denoisers trained alike on two episodes sample the demonstrated positions within 1 cm rms, and from
    the same noise each other's plans within 8 mm mean, a tolerance an untrained mlp is far outside: the mlp,
    sampled with three trailing steps, learns the U-Net's action distribution."""
    path, buffer, batch = _two_episodes(tmp_path)
    base = {**OVERFIT, "checkpoint_every": 600}
    plans = {}
    for name, fields in {"unet": {}, "mlp": {"denoiser": "mlp", "mlp_width": 64, "mlp_depth": 2,
                                             "num_inference_steps": 3, "timestep_spacing": "trailing"}}.items():
        train(path, tmp_path / name, PolicyConfig(**{**base, **fields}), progress=False)
        model = load_policy(tmp_path / name / "checkpoint").eval()
        plans[name] = model.predict_action(batch["image"], batch["tool_pose"],
                                           torch.Generator().manual_seed(0))[..., :3]
        rms = float(((plans[name] - batch["action"][..., :3]) ** 2).mean().sqrt())
        assert rms < 0.01, (name, rms)  # metres
    gap = (plans["mlp"] - plans["unet"]).norm(dim=-1)
    assert float(gap.mean()) < 0.008 and float(gap.max()) < 0.03, (float(gap.mean()), float(gap.max()))
    untrained = DiffusionPolicy(PolicyConfig(**{**base, **fields}))
    untrained.set_normalizer(*buffer.position_bounds())
    far = untrained.eval().predict_action(batch["image"], batch["tool_pose"], torch.Generator().manual_seed(0))
    assert float((far[..., :3] - plans["unet"]).norm(dim=-1).mean()) > 0.05  # the tolerance tells them apart


def test_save_load_gives_bit_identical_actions(tmp_path):
    model = DiffusionPolicy(PolicyConfig(**TINY)).eval()
    model.set_normalizer([-1, -1, 0], [1, 1, 1])
    save_checkpoint(tmp_path / "ck", model)
    loaded = load_policy(tmp_path / "ck")
    image = torch.randint(0, 255, (1, 2, 32, 32, 3), dtype=torch.uint8)
    pose = torch.rand((1, 2, 9))
    a = model.predict_action(image, pose, torch.Generator().manual_seed(7))
    b = loaded.predict_action(image, pose, torch.Generator().manual_seed(7))
    assert torch.equal(a, b)


def test_resumed_training_matches_an_uninterrupted_run(dataset, tmp_path):
    # with arm silhouettes, proprio noise and weighted windows: they too are drawn from (seed, step)
    config = PolicyConfig(**{**TINY, "train_steps": 40, "checkpoint_every": 20, "arm_mask_probability": 0.5,
                             "proprio_noise_m": 0.01, "start_weight": 2.0})
    train(dataset, tmp_path / "straight", config, progress=False)
    train(dataset, tmp_path / "killed", config, progress=False, stop_after=20)  # "killed" after a checkpoint
    with pytest.raises(CheckpointError, match="--resume"):
        train(dataset, tmp_path / "killed", config, progress=False)
    train(dataset, tmp_path / "killed", config, resume=True, progress=False)
    a = load_policy(tmp_path / "straight" / "checkpoint").state_dict()
    b = load_policy(tmp_path / "killed" / "checkpoint").state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_bad_checkpoints_give_one_clear_error(tmp_path):
    model = DiffusionPolicy(PolicyConfig(**TINY))
    save_checkpoint(tmp_path / "ck", model)
    with pytest.raises(CheckpointError, match="not found"):
        load_policy(tmp_path / "missing")
    config = json.loads((tmp_path / "ck" / "config.json").read_text())
    (tmp_path / "ck" / "config.json").write_text(json.dumps({**config, "down_dims": [32, 64]}))
    with pytest.raises(CheckpointError, match="does not match config.json"):
        load_policy(tmp_path / "ck")
    (tmp_path / "ck" / "config.json").write_text(json.dumps(config))
    weights = tmp_path / "ck" / "model.safetensors"
    weights.write_bytes(weights.read_bytes()[: weights.stat().st_size // 2])
    with pytest.raises(CheckpointError, match="truncated or corrupt"):
        load_policy(tmp_path / "ck")


def test_bad_datasets_give_one_clear_error(dataset, tmp_path):
    with pytest.raises(DatasetError, match="expects 64x64"):
        ReplayBuffer(dataset, 64)
    with pytest.raises(DatasetError, match="not found"):
        ReplayBuffer(tmp_path / "nothing.zarr")
    root = zarr.open_group(str(tmp_path / "no_action.zarr"), mode="w")
    root.create_array("data/image", data=np.zeros((2, 32, 32, 3), np.uint8))
    root.create_array("data/tool_pose", data=np.zeros((2, 9), np.float32))
    root.create_array("meta/episode_ends", data=np.array([2]))
    with pytest.raises(DatasetError, match="missing data/action"):
        ReplayBuffer(tmp_path / "no_action.zarr")
    root.create_array("data/action", data=np.zeros((2, 9), np.float32))
    del root["meta/episode_ends"]
    root.create_array("meta/episode_ends", data=np.zeros((0,), np.int64))
    with pytest.raises(DatasetError, match="zero episodes"):
        ReplayBuffer(tmp_path / "no_action.zarr")
    with pytest.raises(DatasetError, match="no episodes"):
        write_dataset(tmp_path / "empty.zarr", [], {})


def test_training_refuses_steps_at_another_rate_than_the_recipes(tmp_path):
    """A dataset perceived at 30 Hz trained with a 10 Hz recipe would play back three times too slowly."""
    rng = np.random.default_rng(0)
    path = tmp_path / "fast.zarr"
    write_dataset(path, [_episode(rng), _episode(rng)], {"source": "test", "rate_hz": 30.0})
    with pytest.raises(DatasetError, match=r"fast.zarr: steps at 30 Hz; the recipe's step_dt 0.1 s expects 10 Hz"):
        train(path, tmp_path / "run", PolicyConfig(**TINY))
    assert not (tmp_path / "run").exists()
    ReplayBuffer(path).check_rate(1.0 / 30.0)  # a recipe at the dataset's rate takes it


def test_checkpoint_drives_the_station(tmp_path):
    """A (tiny, untrained) checkpoint as the policy source of the hammer station: it runs, sees 128x128 images."""
    from tia_drake.oracle import scenario_for
    from tia_drake.scenario import replace
    from tia_drake.simulate import run_scenario

    save_checkpoint(tmp_path / "ck", DiffusionPolicy(PolicyConfig(**{**TINY, "image_size": 128})).eval())
    s = replace(scenario_for("hammer", "ur5e"), duration=0.5)
    s.meshcat.enabled = False
    s.policy.source, s.policy.checkpoint = "checkpoint", str(tmp_path / "ck")
    result = run_scenario(s)
    state = result.station.player.GetMyContextFromRoot(result.context).get_abstract_state(0).get_value()[1]
    assert state.inferences == 2 and len(state.images) == 2  # t = 0 and 0.4 s (4 actions per inference)
    assert result.summary["success"] is False



def test_first_inference_sees_the_rendered_first_frame(tmp_path):
    """Not the camera's blank initial state: a black first frame sent a trained hammering policy to the
    average nail position (1/20 instead of 19/20)."""
    from tia_drake.oracle import scenario_for
    from tia_drake.scenario import replace
    from tia_drake.simulate import run_scenario
    from tia_drake.systems.diffusion_policy import DiffusionPolicySource

    save_checkpoint(tmp_path / "ck", DiffusionPolicy(PolicyConfig(**{**TINY, "image_size": 128})).eval())
    source = DiffusionPolicySource(tmp_path / "ck")
    seen = []
    plan = source.plan
    source.plan = lambda observation, state: (seen.append((observation.time, observation.image.mean())),
                                              plan(observation, state))[1]
    s = replace(scenario_for("hammer", "ur5e"), duration=0.2)
    s.meshcat.enabled = False
    run_scenario(s, source=source)
    assert seen[0][0] == 0.0 and seen[0][1] > 20.0  # the table, board and nail, not zeros


def test_policy_source_replans_once_per_executed_chunk(tmp_path):
    from pydrake.math import RigidTransform

    from tia_drake.policy.source import Observation
    from tia_drake.systems.diffusion_policy import DiffusionPolicySource

    config = PolicyConfig(**{**TINY, "image_size": 128})
    save_checkpoint(tmp_path / "ck", DiffusionPolicy(config).eval())
    source = DiffusionPolicySource(tmp_path / "ck", seed=1)
    state = source.initial_state()
    image = np.zeros((128, 128, 3), np.uint8)
    counts = []
    for k in range(9):
        chunk, state = source.plan(Observation(0.1 * k, RigidTransform(), image), state)
        counts.append(state.inferences)
    assert counts == [1, 1, 1, 1, 2, 2, 2, 2, 3]  # n_action_steps = 4 at 10 Hz
    assert len(chunk.times) == 4 and chunk.times[0] == pytest.approx(0.8)
    with pytest.raises(ValueError, match="128x128x3"):
        source.plan(Observation(1.0, RigidTransform(), np.zeros((64, 64, 3), np.uint8)), state)
