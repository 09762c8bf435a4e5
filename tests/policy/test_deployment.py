"""The deployed policy: the onnxruntime sampler against torch, checkpoints byte for byte, a kill -9 resumed, devices."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from safetensors.torch import load_file

from tests.policy.test_policy import TINY, dataset  # noqa: F401  (the fixture)
from tia_drake.config import ConfigError
from tia_drake.policy.checkpoint import load_policy, save_checkpoint
from tia_drake.policy.configuration import PolicyConfig
from tia_drake.policy.modeling import DiffusionPolicy
from tia_drake.policy.runtime import resolve_device
from tia_drake.policy.train import train

MLP = {"denoiser": "mlp", "mlp_width": 32, "mlp_depth": 2, "image_obs_steps": 1, "num_inference_steps": 3,
       "timestep_spacing": "trailing"}


def _observation(size: int = 32, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    image = torch.randint(0, 255, (1, 2, size, size, 3), dtype=torch.uint8, generator=g)
    return image, torch.rand((1, 2, 9), generator=g)


@pytest.mark.parametrize("fields", [{}, {"crop_fraction": 1.0, "encoder_downsample": 2, "num_inference_steps": 3},
                                    {"num_inference_steps": 1, "timestep_spacing": "trailing"},
                                    {"image_obs_steps": 1, "num_inference_steps": 2, "timestep_spacing": "trailing"},
                                    MLP])
def test_onnx_sampler_computes_what_torch_computes(fields):
    """The whole sampler in onnxruntime gives torch's actions from the same noise (TINY crops off-centre sizes)."""
    model = DiffusionPolicy(PolicyConfig(**{**TINY, **fields})).eval()
    model.set_normalizer([-0.3, -0.2, 0.0], [0.4, 0.3, 0.5])
    image, pose = _observation()
    expected = model.predict_action(image, pose, torch.Generator().manual_seed(3))
    got = model.prepare_inference().predict_action(image, pose, torch.Generator().manual_seed(3))
    assert model._sampler is not None
    torch.testing.assert_close(got, expected, atol=2e-5, rtol=0)
    assert not torch.equal(got, model.predict_action(image, pose, torch.Generator().manual_seed(4)))  # noise matters


def test_the_shipped_hammer_recipe_deploys_what_torch_computes():
    """The recipe `tia pipeline --task hammer` trains (full size, its own DDIM plan) samples in onnxruntime what
    torch samples, at the recipe's image size."""
    config = PolicyConfig.load(Path(__file__).resolve().parents[2] / "diagrams" / "policy.json")
    model = DiffusionPolicy(config).eval()
    model.set_normalizer([-0.3, -0.2, 0.0], [0.4, 0.3, 0.5])
    image, pose = _observation(size=config.image_size)
    expected = model.predict_action(image, pose, torch.Generator().manual_seed(3))
    got = model.prepare_inference().predict_action(image, pose, torch.Generator().manual_seed(3))
    torch.testing.assert_close(got, expected, atol=5e-5, rtol=0)


def test_image_obs_steps_reads_only_the_newest_images():
    """image_obs_steps 1: the older image cannot change the actions, the newest does, and both poses still do."""
    model = DiffusionPolicy(PolicyConfig(**{**TINY, "image_obs_steps": 1})).eval()
    model.set_normalizer([-0.3, -0.2, 0.0], [0.4, 0.3, 0.5])
    image, pose = _observation()

    def act(im, po):
        return model.predict_action(im, po, torch.Generator().manual_seed(3))

    base = act(image, pose)
    older, newer, moved = image.clone(), image.clone(), pose.clone()
    older[0, 0], newer[0, 1] = 0, 0
    moved[0, 0, :3] += 0.05
    assert torch.equal(act(older, pose), base)
    assert not torch.equal(act(newer, pose), base)
    assert not torch.equal(act(image, moved), base)


@pytest.mark.parametrize("fields", [{"num_inference_steps": 4},
                                    {"image_obs_steps": 1, "num_inference_steps": 4, "timestep_spacing": "trailing"},
                                    {"num_inference_steps": 1, "timestep_spacing": "trailing"},
                                    {"image_obs_steps": 1, "num_inference_steps": 2, "timestep_spacing": "trailing"},
                                    MLP])
def test_a_saved_checkpoint_deploys_identical_actions(tmp_path, fields):
    model = DiffusionPolicy(PolicyConfig(**{**TINY, **fields})).eval()
    model.set_normalizer([-1, -1, 0], [1, 1, 1])
    save_checkpoint(tmp_path / "ck", model)
    image, pose = _observation(seed=1)
    runs = [load_policy(tmp_path / "ck").prepare_inference().predict_action(image, pose,
                                                                          torch.Generator().manual_seed(7))
            for _ in range(2)]
    assert torch.equal(runs[0], runs[1])
    torch.testing.assert_close(runs[0], model.predict_action(image, pose, torch.Generator().manual_seed(7)),
                               atol=2e-5, rtol=0)


def test_the_same_recipe_and_seed_give_byte_identical_checkpoints(dataset, tmp_path):  # noqa: F811
    config = PolicyConfig(**{**TINY, "train_steps": 30, "checkpoint_every": 15, "arm_mask_probability": 0.5,
                             "proprio_noise_m": 0.01, "encoder_downsample": 2})
    for name in ("a", "b"):
        train(dataset, tmp_path / name, config, progress=False)
    for f in ("checkpoint/model.safetensors", "state/optimizer.safetensors", "checkpoint/normalizer.json"):
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f


def _tia(*args) -> list[str]:
    return [sys.executable, "-c", "import sys; from tia_drake.cli import main; sys.exit(main(sys.argv[1:]))", *args]


def test_a_run_killed_by_sigkill_resumes_exactly(dataset, tmp_path):  # noqa: F811
    """`tia train` killed with SIGKILL after a checkpoint, then --resume: the same final bytes as a run never
    stopped."""
    config = PolicyConfig(**{**TINY, "train_steps": 300, "checkpoint_every": 20})
    (tmp_path / "recipe.json").write_text(config.to_json())
    common = ["train", str(dataset), "--config", str(tmp_path / "recipe.json"), "--quiet"]
    subprocess.run(_tia(*common, "--out", str(tmp_path / "straight")), check=True, capture_output=True)
    run = subprocess.Popen(_tia(*common, "--out", str(tmp_path / "killed")), stdout=subprocess.DEVNULL,
                           stderr=subprocess.DEVNULL)
    state = tmp_path / "killed" / "state" / "train_state.json"
    deadline = time.monotonic() + 120
    while not state.exists() and run.poll() is None and time.monotonic() < deadline:
        time.sleep(0.005)
    os.kill(run.pid, signal.SIGKILL)
    run.wait()
    assert run.returncode == -signal.SIGKILL, "the run ended before it could be killed"
    killed_at = int(json.loads(state.read_text())["step"])
    assert killed_at < config.train_steps
    done = subprocess.run(_tia(*common, "--out", str(tmp_path / "killed"), "--resume"), capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    for f in ("checkpoint/model.safetensors", "state/model.safetensors", "state/optimizer.safetensors"):
        assert (tmp_path / "killed" / f).read_bytes() == (tmp_path / "straight" / f).read_bytes(), f


def test_devices_resolve_or_name_the_problem():
    assert resolve_device("cpu") == torch.device("cpu")
    assert resolve_device("auto").type == ("cuda" if torch.cuda.is_available() else "cpu")
    with pytest.raises(ConfigError, match="expected one of cpu, cuda, auto"):
        resolve_device("tpu")
    if not torch.cuda.is_available():
        with pytest.raises(ConfigError, match="no CUDA GPU"):
            resolve_device("cuda")



def test_a_half_checkpoint_stores_float16_weights_and_exact_normaliser(tmp_path):
    """half=True: the network's weights as float16 in the file (half the bytes), the normaliser's buffers as float32
    and exact, and the loaded policy's plans within a millimetre of the float32 model's from the same noise."""
    torch.manual_seed(0)  # the tolerance is for these weights: another random TINY model can sit 1.4 mm off
    model = DiffusionPolicy(PolicyConfig(**TINY)).eval()
    model.set_normalizer([-0.3, -0.2, 0.0], [0.4, 0.3, 0.5123456])
    save_checkpoint(tmp_path / "full", model)
    save_checkpoint(tmp_path / "half", model, half=True)
    stored = load_file(str(tmp_path / "half" / "model.safetensors"))
    parameters = {name for name, _ in model.named_parameters()}
    assert {stored[k].dtype for k in parameters} == {torch.float16}
    assert stored["position_high"].dtype == torch.float32 and torch.equal(stored["position_high"], model.position_high)
    size = {k: (tmp_path / k / "model.safetensors").stat().st_size for k in ("full", "half")}
    assert size["half"] < 0.6 * size["full"]
    image, pose = _observation(seed=2)
    full = model.predict_action(image, pose, torch.Generator().manual_seed(7))
    half = load_policy(tmp_path / "half").predict_action(image, pose, torch.Generator().manual_seed(7))
    assert next(load_policy(tmp_path / "half").parameters()).dtype == torch.float32  # computes in float32
    assert float((half[..., :3] - full[..., :3]).abs().max()) < 1e-3  # metres
    assert not torch.equal(half, full)  # the weights were rounded: the check above is not vacuous


def test_ship_writes_a_run_folder_as_a_policy_folder_and_names_what_is_missing(tmp_path):
    run = tmp_path / "run"
    torch.manual_seed(0)
    model = DiffusionPolicy(PolicyConfig(**TINY)).eval()
    model.set_normalizer([-1, -1, 0], [1, 1, 1])
    save_checkpoint(run / "train" / "checkpoint", model, {"step": 40, "dataset": str(tmp_path / "data.zarr")})
    (run / "train" / "pipeline.json").write_text(json.dumps({"dataset_sha256": "ab" * 32}))
    out = tmp_path / "policies" / "tiny"
    missing = subprocess.run(_tia("ship", str(run), "--out", str(out)), capture_output=True, text=True)
    assert missing.returncode == 2 and "scenario.yaml: not found" in missing.stderr and not out.exists()
    (run / "scenario.yaml").write_text("robot: ur5e\n")
    done = subprocess.run(_tia("ship", str(run), "--out", str(out), "--half"), capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert (out / "scenario.yaml").read_text() == "robot: ur5e\n"
    provenance = json.loads((out / "normalizer.json").read_text())
    assert provenance["step"] == 40 and provenance["dataset_sha256"] == "ab" * 32
    assert str(tmp_path) not in (out / "normalizer.json").read_text()  # the run's own paths stay behind
    image, pose = _observation(seed=3)
    shipped = load_policy(out).predict_action(image, pose, torch.Generator().manual_seed(1))
    assert float((shipped - model.predict_action(image, pose, torch.Generator().manual_seed(1))).abs().max()) < 2e-3
