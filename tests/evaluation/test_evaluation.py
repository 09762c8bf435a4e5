"""`tia evaluate`: seeds, conditions, intervals, bad input, and the same episodes from processes and from Ray."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tia_drake import DIAGRAMS_DIR
from tia_drake.config import ConfigError
from tia_drake.evaluation.conditions import Conditions, parse_eye_target, parse_offset, parse_shake
from tia_drake.evaluation.evaluate import (
    EvaluationError,
    check_policy,
    evaluate,
    parse_seeds,
    run_all,
    summarise,
    wilson_interval,
)
from tia_drake.scenario import load_scenario

HAMMER = DIAGRAMS_DIR / "hammer_ur5e.yaml"


def test_seeds_are_an_inclusive_range_in_order():
    assert parse_seeds("0-19") == list(range(20))
    assert parse_seeds("7") == [7]
    with pytest.raises(EvaluationError, match="out of order"):
        parse_seeds("9-3")
    with pytest.raises(EvaluationError, match="expected A-B"):
        parse_seeds("a-b")


def test_wilson_interval_matches_scipy():
    from scipy.stats import binomtest

    for k, n in ((8, 10), (0, 20), (20, 20), (13, 17)):
        ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
        np.testing.assert_allclose(wilson_interval(k, n), (ci.low, ci.high), atol=1e-6)


def test_summary_counts_successes_and_times_per_condition():
    results = [{"condition": "nominal", "seed": s, "success": s != 2, "completion_time_s": 3.0 + s}
               for s in range(4)] + [{"condition": "base shake 2cm@1Hz", "seed": 0, "success": False,
                                      "completion_time_s": None, "error": "diverged"}]
    nominal, shaken = summarise(results)
    assert (nominal["successes"], nominal["episodes"], nominal["failed_seeds"]) == (3, 4, [2])
    assert nominal["completion_time_mean_s"] == pytest.approx((3 + 4 + 6) / 3, abs=1e-3)  # rounded to ms
    assert shaken["success_rate"] == 0.0 and shaken["errors"] == {0: "diverged"}


def test_conditions_move_and_shake_the_camera_and_base():
    scenario = load_scenario(HAMMER)
    eye, target = np.array(scenario.cameras[0].eye), np.array(scenario.cameras[0].target)
    moved = Conditions(camera_offset=(0.0, 0.0, 0.05), camera_yaw_deg=90.0).apply(scenario)
    new_eye = np.array(moved.cameras[0].eye)
    # a quarter turn about the target's vertical, then 5 cm up
    expected = target + np.array([-(eye - target)[1], (eye - target)[0], (eye - target)[2] + 0.05])
    np.testing.assert_allclose(new_eye, expected, atol=1e-12)
    assert scenario.cameras[0].eye == eye.tolist()  # the scenario itself is untouched
    shaken = Conditions(camera_shake_deg=2.0, camera_shake_hz=3.0, base_shake_m=0.02, perturb_time=1.5).apply(scenario)
    assert shaken.cameras[0].disturbance.kind == "sinusoid"
    assert shaken.cameras[0].disturbance.axes["yaw"].amplitude == 2.0
    assert shaken.base.disturbance.axes["x"].amplitude == 0.02 and shaken.task_options.perturb_time == 1.5
    assert Conditions().label() == "nominal" and "base shake 2cm@1Hz" in Conditions(base_shake_m=0.02).label()


def test_bad_knobs_are_one_clear_error():
    assert parse_shake("2@1.5", "degrees") == (2.0, 1.5) and parse_shake("0.01", "metres") == (0.01, 1.0)
    with pytest.raises(ConfigError, match="AMPLITUDE"):
        parse_shake("two", "degrees")
    with pytest.raises(ConfigError, match="DX,DY,DZ"):
        parse_offset("0.05,0")
    assert parse_eye_target("0.35,-0.45,0.5:-0.05,0,0.05", "--camera") == ([0.35, -0.45, 0.5], [-0.05, 0.0, 0.05])
    with pytest.raises(ConfigError, match="--view0 '1,2'.*EX,EY,EZ:TX,TY,TZ"):
        parse_eye_target("1,2", "--view0")
    with pytest.raises(ConfigError, match="amplitude >= 0"):
        Conditions(base_shake_m=-0.01)
    with pytest.raises(ConfigError, match="frequency > 0"):
        Conditions(camera_shake_deg=1.0, camera_shake_hz=0.0)


def test_bad_runner_requests_are_one_clear_error():
    with pytest.raises(EvaluationError, match="--workers 0"):
        run_all([], workers=0)
    with pytest.raises(EvaluationError, match="no Ray cluster reachable"):
        run_all([object()], ray_address="127.0.0.1:1")  # nothing listens on port 1
    with pytest.raises(EvaluationError, match="HOST:PORT"):
        run_all([object()], ray_address="nowhere")


def test_a_checkpoint_for_another_task_or_robot_is_refused(tmp_path):
    from tia_drake.policy.checkpoint import save_checkpoint
    from tia_drake.policy.configuration import PolicyConfig
    from tia_drake.policy.modeling import DiffusionPolicy

    tiny = PolicyConfig(image_size=32, horizon=8, n_obs_steps=2, n_action_steps=4, encoder_channels=[8, 8, 16, 16],
                        image_feature_dim=16, down_dims=[16, 32, 64], diffusion_step_embed_dim=16)
    for name, attrs in (("soccer", {"task": "soccer", "robot": "ur5e"}), ("gen3", {"task": "hammer", "robot": "gen3"}),
                        ("human", {"task": "hammer", "source": "human video (tia process)"})):
        save_checkpoint(tmp_path / name, DiffusionPolicy(tiny), {"dataset_attrs": attrs})
    with pytest.raises(EvaluationError, match="trained for task 'soccer'"):
        check_policy(str(tmp_path / "soccer"), HAMMER)
    with pytest.raises(EvaluationError, match="robot 'gen3'"):
        check_policy(str(tmp_path / "gen3"), HAMMER)
    assert check_policy(str(tmp_path / "human"), HAMMER)["robot"] is None  # human video: any robot
    with pytest.raises(EvaluationError, match="not a checkpoint folder"):
        check_policy(str(tmp_path / "missing"), HAMMER)
    (tmp_path / "soccer" / "normalizer.json").write_text("{ truncated")
    with pytest.raises(EvaluationError, match="not valid JSON"):
        check_policy(str(tmp_path / "soccer"), HAMMER)


def test_the_same_seeds_give_the_same_episodes_from_processes_and_from_ray(tmp_path):
    """Two hammering seeds by the demonstrator: once in two worker processes, once as tasks on a local Ray
    instance; the episodes (success, completion time, the tool's whole path) and the tables agree."""
    pytest.importorskip("ray")
    local = evaluate(HAMMER, "demonstrator", [0, 1], [Conditions()], tmp_path / "local", workers=2)
    ray = evaluate(HAMMER, "demonstrator", [0, 1], [Conditions()], tmp_path / "ray", ray_address="local")
    assert local == ray and local[0]["successes"] == 2
    for seed in (0, 1):
        a, b = (json.loads((tmp_path / run / "nominal" / f"seed_{seed:04d}" / "result.json").read_text())
                for run in ("local", "ray"))
        assert a["tool_path_task"] == b["tool_path_task"] and len(a["tool_path_task"]) > 20
        assert a["completion_time_s"] == b["completion_time_s"]
    for name in ("summary.json", "summary.md", "paths.png", "success.png"):
        assert (tmp_path / "local" / name).stat().st_size > 100
    assert (tmp_path / "local" / "summary.md").read_text() == (tmp_path / "ray" / "summary.md").read_text()


def test_experiments_are_distinct_conditions_and_the_pans_fit_a_flip_scenario():
    from tia_drake.evaluation.experiments import EXPERIMENTS, PANS

    for experiment in EXPERIMENTS.values():
        labels = [c.label() for c in experiment.conditions]
        assert len(set(labels)) == len(labels), experiment.name
    shake = EXPERIMENTS["shake"].conditions
    assert any(c.camera_shake_hz > 10.0 for c in shake)  # above the 10 Hz control rate
    assert any(c.camera_shake_deg and c.base_shake_m for c in shake)  # both at once
    # every camera shake once as the camera sees it and once stabilised, nothing else stabilised
    assert sorted(c.label() for c in shake if c.stabilise) == sorted(f"{c.label()} stabilised" for c in shake
                                                                       if c.camera_shake_deg and not c.stabilise)
    assert all(c.apply(load_scenario(HAMMER)).cameras[0].stabilise == bool(c.stabilise) for c in shake)
    flip = load_scenario(DIAGRAMS_DIR / "flip_egg_ur5e.yaml")
    assert [c.apply(flip).tool for c in EXPERIMENTS["tools"].conditions] == list(PANS)
    hammer = load_scenario(HAMMER)
    frames = [c.apply(hammer).control.action_frame for c in EXPERIMENTS["action-frame"].conditions]
    assert frames == ["task"] * 3 + ["base"] * 3 + ["camera"] * 3
    with pytest.raises(ConfigError, match="action frame 'world': expected one of task, base, camera"):
        Conditions(action_frame="world")
    hammer.cameras = []
    with pytest.raises(ConfigError, match="control.action_frame: expected a camera"):
        Conditions(action_frame="camera").apply(hammer)


def test_the_perturbation_experiment_writes_its_table(tmp_path):
    """The hammering demonstrator with and without the nail moved 2 s in: two rows, the table on disk."""
    from tia_drake.evaluation.experiments import run_experiment

    text = run_experiment("perturbation", HAMMER, "demonstrator", [0], tmp_path, workers=2)
    table = json.loads((tmp_path / "perturbation" / "table.json").read_text())
    assert [r["condition"] for r in table["rows"]] == ["nominal", "perturb@2s"]
    assert table["rows"][0]["successes"] == 1 and "| perturb@2s |" in text
    moved = json.loads((tmp_path / "perturbation" / "perturb_2s" / "seed_0000" / "result.json").read_text())
    assert moved["perturbation"] is not None and moved["perturbation"]["time_s"] >= 2.0


def test_a_variant_experiment_without_trained_runs_lists_the_pipelines_that_make_them(tmp_path):
    """Segmentation and table1 with no runs: every row is listed as a `tia pipeline` command that the CLI
    parses into that row's variant (no masking; robot demonstrations in the human run's seconds, once known)."""
    import shlex

    from tia_drake.cli import make_parser
    from tia_drake.evaluation.variants import run_variant_experiment

    runs = tmp_path / "runs"
    text = run_variant_experiment("segmentation", "ur5e", [0, 1], tmp_path / "out", runs=runs)
    table = json.loads((tmp_path / "out" / "segmentation" / "table.json").read_text())
    assert table["rows"] == [] and len(table["not_run"]) == 4 and "wine 8/10" in text
    parsed = [make_parser().parse_args(shlex.split(c)[1:]) for c in table["not_run"]]
    assert [(a.task, a.no_masking, Path(a.out).name) for a in parsed] == [
        ("wine", False, "wine_ur5e"), ("wine", True, "wine_ur5e_unmasked"),
        ("soccer", False, "soccer_ur5e"), ("soccer", True, "soccer_ur5e_unmasked")]
    (runs / "hammer_ur5e").mkdir(parents=True)
    (runs / "hammer_ur5e" / "collect.json").write_text(json.dumps({"demo_seconds": 123.4}))
    run_variant_experiment("table1", "ur5e", [0], tmp_path / "out", tasks=("hammer", "wine"), runs=runs)
    commands = json.loads((tmp_path / "out" / "table1" / "table.json").read_text())["not_run"]
    robot = [make_parser().parse_args(shlex.split(c)[1:]) for c in commands if "--source" in c and "SECONDS" not in c]
    assert [(a.task, a.source, a.budget_s) for a in robot] == [("hammer", "robot", 123.4)]
    assert "SECONDS: demo_seconds in" in commands[-1]  # wine's human run has not collected yet


def test_the_parser_names_every_experiment_and_imports_no_simulator():
    """`tia experiment`'s choices are the experiments that exist, and building the parser stays light."""
    from tia_drake.evaluation.cli import EXPERIMENT_NAMES
    from tia_drake.evaluation.experiments import EXPERIMENTS
    from tia_drake.evaluation.variants import VARIANT_EXPERIMENTS

    assert sorted(EXPERIMENT_NAMES) == sorted([*EXPERIMENTS, *VARIANT_EXPERIMENTS, "smoothness"])
    code = "import sys, tia_drake.cli; tia_drake.cli.make_parser(); print(sorted(m for m in sys.modules))"
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert "'torch'" not in loaded and "'pydrake'" not in loaded, loaded[:500]
