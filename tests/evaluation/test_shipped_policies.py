"""The policies shipped in models/policies/: each loads, points nowhere outside the repo, and does its task."""

import json

import numpy as np
import pytest

from tia_drake import MODELS_DIR
from tia_drake.evaluation.conditions import Conditions
from tia_drake.evaluation.evaluate import evaluate
from tia_drake.policy.checkpoint import load_policy
from tia_drake.scenario import load_scenario

POLICIES = MODELS_DIR / "policies"


def test_every_shipped_policy_loads_with_its_scenario_and_no_outside_paths():
    folders = sorted(p for p in POLICIES.iterdir() if p.is_dir())
    assert folders, "no shipped policies"
    for folder in folders:
        model = load_policy(folder)
        scenarios = sorted(folder.glob("scenario*.yaml"))  # one per food where a policy serves several rows
        assert scenarios, folder
        for path in scenarios:
            camera = load_scenario(path).cameras[0]
            assert camera.width == camera.height == model.config.image_size, path
        provenance = json.loads((folder / "normalizer.json").read_text())
        assert len(provenance["dataset_sha256"]) == 64 and provenance["step"] == model.config.train_steps
        for path in [folder / "normalizer.json", folder / "config.json", *scenarios]:
            assert "/tmp" not in path.read_text() and "/home" not in path.read_text(), path


@pytest.mark.parametrize("seed", [0])
def test_the_shipped_hammer_policy_drives_a_nail_on_an_unseen_seed(tmp_path, seed):
    """`tia evaluate models/policies/hammer/scenario.yaml --policy models/policies/hammer`, seed 0 (never a
    demonstration's): the nail goes the whole way in, as it did when the policy was shipped (19/20 on 0-19)."""
    folder = POLICIES / "hammer"
    rows = evaluate(folder / "scenario.yaml", str(folder), [seed], [Conditions()], tmp_path, workers=1)
    result = json.loads(next(tmp_path.rglob("result.json")).read_text())
    assert rows[0]["successes"] == 1, result["task_metrics"]
    assert result["task_metrics"]["nail_driven_mm"] >= result["task_metrics"]["required_mm"]
    assert np.isfinite(result["completion_time_s"])
