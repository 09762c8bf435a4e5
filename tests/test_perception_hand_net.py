"""The learned segmenter's checkpoint: a round trip, and clear refusals of broken files."""

import json

import numpy as np
import pytest
import torch

from tia_drake.perception.hand_net import CHANNELS, HandNet, HandNetConfig, load_hand_net, save_hand_net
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
