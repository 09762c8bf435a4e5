"""`tia pipeline`: the robot camera sees what the dataset holds, and finished stages are not redone."""

import dataclasses
import json

import numpy as np
import pytest

from tia_drake.evaluation import end_to_end
from tia_drake.evaluation.end_to_end import DEFAULT_CAMERA, PipelineRequest, deployment_scenario
from tia_drake.evaluation.evaluate import EvaluationError


def test_the_robot_camera_sees_what_the_dataset_holds_of_the_first_demo_camera():
    """Same pose, and the 128x128 robot camera's intrinsics equal those of the dataset's centre crop of the
    640x480 tripod view (area-resized to 128), so a pixel of the training images is a pixel at deployment.
    (A task's policy view instead: tests/perception/test_policy_view.py.)"""
    from pydrake.systems.sensors import CameraInfo

    from tia_drake.human.station import tripod_cameras
    from tia_drake.perception.novel_views import crop_intrinsics

    scenario = deployment_scenario(PipelineRequest("hammer", "unused", policy_view="centre"))
    (camera,) = scenario.cameras
    assert camera.eye == list(DEFAULT_CAMERA[0]) and camera.target == list(DEFAULT_CAMERA[1])
    assert camera.mask_fill == [0, 0, 0]  # the robot arm is black, as the hand is in the training images
    tripod = tripod_cameras(0, view0=DEFAULT_CAMERA)[0]
    crop = crop_intrinsics(tripod.K(), (tripod.height, tripod.width), 128)
    robot = CameraInfo(width=camera.width, height=camera.height, fov_y=np.radians(camera.fov_y)).intrinsic_matrix()
    np.testing.assert_allclose(crop[0, 0], robot[0, 0], rtol=2e-3)  # focal length, 134.2 px
    np.testing.assert_allclose(crop[:2, 2], robot[:2, 2], atol=0.5)  # principal point, within half a pixel


def test_finished_stages_are_not_redone(tmp_path, monkeypatch):
    """A rerun finds the demos (their request.json) and the evaluation (its seeds and checkpoint) done."""

    calls = []

    class Stats:
        kept, discarded, seeds, demo_seconds, wall_seconds = 2, 0, [1000, 1001], 6.0, 20.0

    def fake_collect(task, episodes, out, seed, overwrite, playback, view0, extend, perturbations):
        calls.append("collect")
        out.mkdir(parents=True, exist_ok=True)
        return Stats()

    def fake_evaluate(scenario, policy, seeds, conditions, out, **kwargs):
        calls.append("evaluate")
        rows = [{"condition": "nominal", "episodes": len(seeds), "successes": 1, "success_rate": 0.5,
                 "ci95": [0.09, 0.91], "completion_time_mean_s": 3.0, "completion_time_median_s": 3.0,
                 "failed_seeds": [seeds[-1]], "errors": {}}]
        out.mkdir(parents=True, exist_ok=True)
        (out / "summary.json").write_text(json.dumps({"seeds": seeds, "conditions": rows}))
        return rows

    monkeypatch.setattr(end_to_end, "collect", fake_collect)
    monkeypatch.setattr(end_to_end, "evaluate", fake_evaluate)
    request = PipelineRequest("hammer", str(tmp_path / "run"), seeds=(0, 1), stages=("collect", "evaluate"))
    weights = tmp_path / "run" / "train" / "checkpoint" / "model.safetensors"
    weights.parent.mkdir(parents=True)
    weights.write_bytes(b"first policy")
    for _ in range(2):
        report = end_to_end.run_pipeline(request, log=lambda line: None)
    assert calls == ["collect", "evaluate"]
    weights.write_bytes(b"retrained policy")  # same seeds, another checkpoint: evaluated again
    end_to_end.run_pipeline(request, log=lambda line: None)
    assert calls == ["collect", "evaluate", "evaluate"]
    # same checkpoint, another robot camera (the centre crop's, not the hammer's policy view): evaluated again
    end_to_end.run_pipeline(dataclasses.replace(request, policy_view="centre"), log=lambda line: None)
    assert calls == ["collect", "evaluate", "evaluate", "evaluate"]
    text = report.read_text()
    assert "2 kept" in text and "| nominal | 1/2 (50 %)" in text
    assert "The paper's human-video policy on this task: 13/13" in text
    assert (tmp_path / "run" / "scenario.yaml").is_file()
    with pytest.raises(Exception, match="no scenario for task"):
        end_to_end.run_pipeline(PipelineRequest("juggling", str(tmp_path / "bad")), log=lambda line: None)


def test_more_demonstrations_extend_the_recorded_ones_and_another_request_records_anew(tmp_path, monkeypatch):
    import tia_drake.human.record as record

    calls = []

    def fake_collect(task, episodes, out, seed, overwrite, playback, view0, extend, perturbations):
        calls.append((episodes, seed, extend, (out / "request.json").is_file(), perturbations.share))
        out.mkdir(parents=True, exist_ok=True)
        return record.CollectStats(kept=episodes, seeds=list(range(seed, seed + episodes)), wall_seconds=10.0)

    monkeypatch.setattr(end_to_end, "collect", fake_collect)
    run = str(tmp_path / "run")
    for episodes, seed, share in [(2, 1000, 0.0), (5, 1000, 0.0), (5, 1000, 0.0), (3, 1000, 0.0), (4, 7, 0.0),
                                  (4, 7, 0.3), (4, 7, 0.3), (5, 7, 0.3)]:
        end_to_end.run_pipeline(PipelineRequest("hammer", run, episodes=episodes, demo_seed=seed, stages=("collect",),
                                                perturb_share=share), log=lambda line: None)
    # 2 -> 5 extends (the marker of the 2 kept); 5 again is done; fewer, or another seed, record anew (marker gone);
    # perturbed demonstrations are another request, and extend as the others do
    assert calls == [(2, 1000, False, False, 0.0), (5, 1000, True, True, 0.0), (3, 1000, False, False, 0.0),
                     (4, 7, False, False, 0.0), (4, 7, False, False, 0.3), (5, 7, True, True, 0.3)]
    summary = json.loads((tmp_path / "run" / "collect.json").read_text())
    assert summary["kept"] == 5 and summary["wall_seconds"] == 20.0  # the 4 kept and the one recorded since
    held = json.loads((tmp_path / "run" / "demos" / "request.json").read_text())
    assert held["seed"] == 7 and held["perturb_share"] == 0.3
    with pytest.raises(EvaluationError, match="--perturb-share 2"):
        PipelineRequest("hammer", run, perturb_share=2.0)


def test_training_resumes_a_longer_run_and_starts_again_when_the_recipe_or_dataset_changes(tmp_path, monkeypatch):

    calls = []

    def fake_train(dataset, run, config, resume, progress):
        calls.append((config.train_steps, config.crop_fraction, resume))
        (run / "checkpoint").mkdir(parents=True, exist_ok=True)
        (run / "state").mkdir(exist_ok=True)
        (run / "checkpoint" / "config.json").write_text(config.to_json())
        (run / "metrics.csv").write_text(f"step,train_loss\n{config.train_steps},0.1\n")

        class Result:
            steps, train_loss, val_loss, samples_per_s = config.train_steps, 0.1, None, 1.0
        return Result()

    def write_dataset_with(value):
        from tia_drake.policy.dataset import Episode, write_dataset

        pose = np.full((4, 9), value, np.float32)
        write_dataset(tmp_path / "run" / "dataset.zarr", [Episode(np.zeros((4, 8, 8, 3), np.uint8), pose, pose)], {})

    monkeypatch.setattr(end_to_end, "train", fake_train)
    run = str(tmp_path / "run")
    write_dataset_with(0.0)
    for request in [PipelineRequest("hammer", run, train_steps=10, stages=("train",)),
                    PipelineRequest("hammer", run, train_steps=10, stages=("train",)),  # done: not redone
                    PipelineRequest("hammer", run, train_steps=20, stages=("train",)),  # longer: resumed
                    PipelineRequest("hammer", run, train_steps=20, crop_fraction=0.8, stages=("train",))]:
        end_to_end.run_pipeline(request, log=lambda line: None)
    recipe = end_to_end._policy_config(PipelineRequest("hammer", run)).crop_fraction
    assert calls == [(10, recipe, False), (20, recipe, True), (20, 0.8, False)]  # another recipe: from scratch
    write_dataset_with(1.0)  # processed again into other data (e.g. another policy view): from scratch
    end_to_end.run_pipeline(PipelineRequest("hammer", run, train_steps=20, crop_fraction=0.8, stages=("train",)),
                            log=lambda line: None)
    assert calls[3:] == [(20, 0.8, False)]


def test_the_ablation_variants_change_what_they_name_and_nothing_else(tmp_path, monkeypatch):
    """No masking: the robot camera renders no label image, so its masker leaves the arm in (and the pipeline
    asks perception to leave the hand in); no random crops: the policy recipe's crop is 1.0; robot
    demonstrations: the task scenario's camera, the demonstrator recorded until the budget's seconds."""
    import tia_drake.evaluation.end_to_end as e2e
    import tia_drake.policy.robot_demos as robot_demos
    from tia_drake.evaluation.evaluate import EvaluationError
    from tia_drake.oracle import scenario_for

    plain, unmasked = (deployment_scenario(PipelineRequest("wine", "unused", masking=m)) for m in (True, False))
    assert plain.cameras[0].label and not unmasked.cameras[0].label
    assert plain.cameras[0].eye == unmasked.cameras[0].eye
    assert e2e._policy_config(PipelineRequest("scoop", "unused", crop_fraction=0.8)).crop_fraction == 0.8
    robot = deployment_scenario(PipelineRequest("hammer", "unused", source="robot"))
    assert robot.cameras[0].eye == scenario_for("hammer", "ur5e").cameras[0].eye
    with pytest.raises(EvaluationError, match="--source 'sim'"):
        PipelineRequest("hammer", "unused", source="sim")

    asked = []

    def fake_record(task, robot, episodes, out, seed_start, budget_s=None):
        asked.append((task, robot, episodes, seed_start, budget_s))
        return robot_demos.RecordStats(kept=3, discarded=1, steps=270, seeds=[1000, 1001, 1003])

    monkeypatch.setattr(end_to_end, "record_robot_demos", fake_record)
    request = PipelineRequest("hammer", str(tmp_path / "robot"), source="robot", budget_s=25.0, stages=("collect",))
    for _ in range(2):  # the second run finds the demonstrations recorded
        text = e2e.run_pipeline(request, log=lambda line: None).read_text()
    assert asked == [("hammer", "ur5e", 10 * request.episodes, 1000, 25.0)]  # a cap: the budget ends it
    assert "3 kept to fill a budget of 25 s" in text and "27.0 s of demonstration" in text


def test_a_task_trains_the_shared_recipe_unless_it_brings_its_own(tmp_path, monkeypatch):
    """Every task trains diagrams/policy.json (one method for every row); a diagrams/policy_<task>.json replaces it
    for that task alone, and the pipeline's --train-steps and --crop-fraction override either."""
    import tia_drake.evaluation.end_to_end as e2e
    from tia_drake.policy.configuration import PolicyConfig

    shared = PolicyConfig.load(e2e.SHARED_RECIPE)
    assert e2e.SHARED_RECIPE.is_file() and e2e.SHARED_RECIPE.parent == e2e.DIAGRAMS_DIR
    for task in ("hammer", "scoop", "wine"):
        assert e2e._policy_config(PipelineRequest(task, "unused")) == shared
    assert shared != PolicyConfig()  # not the configuration class's defaults
    own = dataclasses.replace(shared, step_dt=1 / 30, horizon=32)
    (tmp_path / "policy_soccer.json").write_text(own.to_json())
    monkeypatch.setattr(e2e, "DIAGRAMS_DIR", tmp_path)
    assert e2e._policy_config(PipelineRequest("soccer", "unused")) == own
    assert e2e._policy_config(PipelineRequest("scoop", "unused")) == shared
    assert e2e._policy_config(PipelineRequest("soccer", "unused", train_steps=7)).train_steps == 7
