"""The learned segmenter's checkpoint: a round trip, and clear refusals of broken files."""

import json

import numpy as np
import pytest
import torch

from tia_drake.human.record import collect
from tia_drake.perception.episode import open_episode
from tia_drake.perception.hand_net import (
    CHANNELS,
    HandNet,
    HandNetConfig,
    LearnedSegmenter,
    _session,
    exported_path,
    load_hand_net,
    save_hand_net,
    weights_digest,
)
from tia_drake.perception.pipeline import SEGMENTER, hand_masks, read_frames
from tia_drake.perception.segmentation import Appearance
from tia_drake.perception.task_frame import PerceptionError


def test_saved_weights_come_back_and_give_the_same_masks(tmp_path):
    torch.manual_seed(0)
    model = HandNet(HandNetConfig((4, 8, 8, 8))).eval()
    save_hand_net(tmp_path / "net", model, {"val_iou": 0.5})
    again = load_hand_net(tmp_path / "net")
    x, prompt = torch.rand(2, CHANNELS, 48, 64), torch.rand(2, 6)
    with torch.no_grad():
        np.testing.assert_array_equal(model(x, prompt).numpy(), again(x, prompt).numpy())
    assert model(x, prompt).shape == (2, 1, 48, 64)
    assert json.loads((tmp_path / "net" / "config.json").read_text())["val_iou"] == 0.5


def test_a_broken_checkpoint_is_named(tmp_path):
    with pytest.raises(PerceptionError, match="segmenter folder not found"):
        load_hand_net(tmp_path / "missing")
    save_hand_net(tmp_path / "net", HandNet(HandNetConfig((4, 8, 8, 8))), {})
    (tmp_path / "net" / "model.safetensors").write_bytes(b"not weights")
    with pytest.raises(PerceptionError, match="not readable safetensors"):
        load_hand_net(tmp_path / "net")
    save_hand_net(tmp_path / "net", HandNet(HandNetConfig((4, 8, 8, 8))), {})
    (tmp_path / "net" / "config.json").write_text(json.dumps({"widths": [8, 8, 8, 8]}))
    with pytest.raises(PerceptionError, match="do not fit config.json"):
        load_hand_net(tmp_path / "net")
    (tmp_path / "net" / "config.json").write_text("{")
    with pytest.raises(PerceptionError, match="malformed segmenter config"):
        load_hand_net(tmp_path / "net")


def _blob_recordings(root, episodes: int = 3, frames: int = 6, size=(96, 128), tool: bool = False):
    """Recordings of a skin-and-sleeve bar moving across a grey table: videos, meta.json, ground-truth masks;
    `tool`: a steel bar held out of the skin's right side, in the masks too."""
    import cv2

    h, w = size
    for e in range(episodes):
        folder = root / f"episode_{e:04d}"
        folder.mkdir(parents=True)
        masks = np.zeros((2, frames, h, w), bool)
        tools = np.zeros((2, frames, h, w), bool)
        for v in range(2):
            out = cv2.VideoWriter(str(folder / f"view{v}.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), 10, (w, h))
            for t in range(frames):
                image = np.full((h, w, 3), 120, np.uint8)
                x = 10 + 12 * t + 5 * e + 3 * v
                image[30:60, x:x + 20] = (200, 160, 130)  # skin, RGB
                image[38:52, :x] = (40, 90, 60)  # the sleeve runs out of the image
                masks[v, t] = np.any(image != 120, axis=-1)
                if tool:
                    image[42:48, x + 20:x + 50] = (170, 170, 175)
                    tools[v, t] = np.any(image != 120, axis=-1) & ~masks[v, t]
                out.write(image[..., ::-1].copy())
            out.release()
        (folder / "meta.json").write_text(json.dumps({"seed": 5000 + e, "hand": {"skin_rgb": [0.78, 0.63, 0.51],
                                                                             "sleeve_rgb": [0.16, 0.35, 0.24]}}))
        np.savez(folder / "ground_truth.npz", hand_mask=masks, **({"tool_mask": tools} if tool else {}))
    return root


def test_the_hands_pixels_beside_the_tool_are_marked_for_the_loss(tmp_path):
    from scipy.ndimage import distance_transform_edt

    from tia_drake.perception.train_hand_net import BESIDE_TOOL_PX, load_examples, train

    demos = _blob_recordings(tmp_path / "demos", tool=True)
    truth = np.load(demos / "episode_0000" / "ground_truth.npz")
    for v, (_, hand, _, beside) in enumerate(load_examples(demos / "episode_0000", every=1)):
        assert np.array_equal(hand, truth["hand_mask"][v])
        for t in range(len(hand)):
            to_tool = distance_transform_edt(~truth["tool_mask"][v, t])  # px from each pixel to the tool
            assert beside[t].any() and not (beside[t] & ~hand[t]).any()
            assert (beside[t] >= (hand[t] & (to_tool <= BESIDE_TOOL_PX - 1))).all()
            assert not (beside[t] & (to_tool > BESIDE_TOOL_PX + 0.5)).any()
    # at half size a pixel partly the hand beside the tool is the hand with grip_any; elsewhere where most of it is
    gained = 0
    for (_, most, _, _), (_, grip, _, beside) in zip(load_examples(demos / "episode_0000", 1, 2),
                                                     load_examples(demos / "episode_0000", 1, 2, grip_any=True)):
        assert (grip >= most).all() and not ((grip > most) & ~beside).any()
        gained += np.count_nonzero(grip > most)
    assert gained > 0  # view 1's skin ends half way through a pixel, at the tool
    summary = train([demos], tmp_path / "weighted", steps=2, batch=2, crop=64, quiet=True, beside_tool=4.0)
    saved = json.loads((tmp_path / "weighted" / "config.json").read_text())
    assert saved["beside_tool"] == summary["beside_tool"] == 4.0
    for bad in (float("nan"), float("inf"), -1.0):  # refused before anything is written
        with pytest.raises(PerceptionError, match="--beside-tool"):
            train([demos], tmp_path / "bad", steps=2, batch=2, crop=64, quiet=True, beside_tool=bad)
        assert not (tmp_path / "bad").exists()


def test_a_fine_tune_starts_from_the_given_weights_and_says_so(tmp_path):
    from tia_drake.perception.hand_net import HandNet
    from tia_drake.perception.train_hand_net import train

    demos = _blob_recordings(tmp_path / "demos")
    first = train([demos], tmp_path / "first", steps=3, batch=2, crop=64, quiet=True)
    assert first["init"] is None
    # a fine-tune with a learning rate too small to move anything keeps the weights it started from ...
    tuned = train([demos], tmp_path / "tuned", steps=2, batch=2, crop=64, quiet=True, lr=1e-12, init=tmp_path / "first")
    a, b = load_hand_net(tmp_path / "first").state_dict(), load_hand_net(tmp_path / "tuned").state_dict()
    assert max(float((a[k] - b[k]).abs().max()) for k in a) < 1e-6
    # ... which a fresh start does not have
    fresh = HandNet(HandNetConfig()).state_dict()
    assert max(float((a[k] - fresh[k]).abs().max()) for k in a if a[k].dtype.is_floating_point) > 1e-3
    saved = json.loads((tmp_path / "tuned" / "config.json").read_text())
    assert saved["init"]["folder"] == str(tmp_path / "first") and len(saved["init"]["sha256"]) == 16
    assert saved["init"]["steps"] == 3 and tuned["init"] == saved["init"]


def test_a_segmenter_trained_at_a_smaller_scale_gives_masks_of_the_frames_size(tmp_path):
    from tia_drake.perception.hand_net import LearnedSegmenter
    from tia_drake.perception.segmentation import Appearance
    from tia_drake.perception.task_frame import read_video
    from tia_drake.perception.train_hand_net import train

    demos = _blob_recordings(tmp_path / "demos")
    summary = train([demos], tmp_path / "small", steps=2, batch=2, crop=64, quiet=True, scale=2)
    assert json.loads((tmp_path / "small" / "config.json").read_text())["scale"] == 2
    assert summary["train_seeds"] == [5000, 5001, 5002]
    folder = demos / "episode_0000"
    frames = np.stack(list(read_video(folder / "view0.mp4")))
    masks = LearnedSegmenter(tmp_path / "small", Appearance.from_meta(folder / "meta.json")).hand_masks(frames)
    assert masks.shape == frames.shape[:3] and masks.dtype == bool


def test_the_segmenters_training_seeds_are_none_a_demonstration_or_an_evaluation_uses():
    """The shipped segmenter's recordings and the seeds record_training_set.py picks lie above every seed the
    scored demos (tia collect, from 0), the evaluations (from 0) and the pipeline's demonstrations use (from
    PipelineRequest.demo_seed, with room for a thousand)."""
    import importlib.util

    from tia_drake import MODELS_DIR
    from tia_drake.evaluation.end_to_end import PipelineRequest
    from tia_drake.perception.hand_net import TRAINING_SEED

    spec = importlib.util.spec_from_file_location("record", MODELS_DIR / "perception" / "record_training_set.py")
    record = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(record)
    picked = {seed for _, seed in record.chosen_seeds(list(record.TASKS))} | {TRAINING_SEED + k for k in range(3)}
    shipped = set(json.loads((MODELS_DIR / "perception" / "hand_net" / "config.json").read_text())["train_seeds"])
    used = set(range(PipelineRequest.demo_seed + 1000)) | set(PipelineRequest("hammer", "out").seeds)
    assert picked and shipped and not (picked | shipped) & used
    assert min(picked | shipped) >= TRAINING_SEED


def test_onnxruntime_gives_the_torch_networks_masks_on_a_recording(tmp_path):
    """The shipped segmenter run by onnxruntime (the default) and by torch: the same hand masks, pixel for pixel,
    on a recorded episode of both views, and logits within float32 noise."""
    collect("hammer", 1, tmp_path / "demos", seed=3, playback=False)
    folder = tmp_path / "demos" / "episode_0000"
    look = Appearance.from_meta(folder / "meta.json")
    for frames in read_frames(open_episode(folder)):
        onnx = hand_masks(LearnedSegmenter(SEGMENTER, look), frames)
        plain = hand_masks(LearnedSegmenter(SEGMENTER, look, runtime="torch"), frames)
        assert onnx.any() and np.array_equal(onnx, plain)
    x, prompt = torch.rand(3, CHANNELS, 64, 80), torch.rand(3, 6)
    segmenter = LearnedSegmenter(SEGMENTER, look)
    with torch.no_grad():
        cues = np.round(x.numpy().transpose(0, 2, 3, 1) * 255).astype(np.uint8)  # as the cues arrive
        expected = segmenter.model(torch.from_numpy(cues).permute(0, 3, 1, 2).float() / 255.0, prompt).numpy()
        np.testing.assert_allclose(segmenter._logits(cues, prompt.numpy()).numpy(), expected, atol=1e-3)


def test_the_exported_segmenter_is_kept_between_runs_and_a_torn_copy_made_again(tmp_path, monkeypatch):
    """The ONNX export (about 1.5 s) is kept in the export cache by the weights' digest and a later session reads
    it; a torn copy (a run killed while writing) is exported again, not handed to onnxruntime."""
    monkeypatch.setenv("TIA_DRAKE_CACHE", str(tmp_path))
    folder, sha = str(SEGMENTER.resolve()), weights_digest(SEGMENTER)
    x = {"full": np.random.default_rng(0).random((1, CHANNELS, 64, 80), np.float32),
         "prompt": np.full((1, 6), 0.5, np.float32)}
    _session.cache_clear()
    try:
        first = _session(folder, sha, 1).run(None, x)[0]
        kept = exported_path(sha)
        assert list(tmp_path.iterdir()) == [kept] and sha[:20] in kept.name
        data = kept.read_bytes()
        kept.write_bytes(data[: len(data) // 2])
        _session.cache_clear()
        again = _session(folder, sha, 1).run(None, x)[0]
        assert len(kept.read_bytes()) == len(data)
        np.testing.assert_array_equal(again, first)
        _session.cache_clear()
        np.testing.assert_array_equal(_session(folder, sha, 1).run(None, x)[0], first)  # read back as written
    finally:
        _session.cache_clear()


def test_the_likeness_kernel_is_numpys_float32_formula_byte_for_byte():
    from tia_drake.perception.hand_net import NEAR_CHROMA, likenesses

    rng = np.random.default_rng(2)
    image = rng.integers(0, 256, (40, 60, 3), dtype=np.uint8)
    image[:5] = 0  # black pixels: their sum is floored at 1
    albedos = [(0.92, 0.74, 0.58), (0.14, 0.28, 0.55)]
    rgb = image.astype(np.float32)
    chroma = rgb / np.maximum(rgb.sum(-1, keepdims=True), 1.0)
    for got, albedo in zip(likenesses(image, albedos), albedos):
        a = np.asarray(albedo, np.float32)
        d = np.linalg.norm(chroma - a / max(float(a.sum()), 1e-3), axis=-1)
        np.testing.assert_array_equal(got, (255 * np.clip(1 - d / NEAR_CHROMA, 0, 1)).astype(np.uint8))
