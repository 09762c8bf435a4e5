"""The tasks: oracle success, the referee on a failing run, determinism, the demonstrator's inputs."""

import logging

import numpy as np
import pytest
from pydrake.math import RigidTransform

from tia_drake.config import ConfigError
from tia_drake.oracle import scenario_for
from tia_drake.policy.demonstrator import DemonstratorSource
from tia_drake.policy.source import Observation
from tia_drake.scenario import Scenario, replace
from tia_drake.simulate import run_scenario
from tia_drake.station import MakeStation
from tia_drake.tasks import TASKS, get_task
from tia_drake.tasks.base import Keyframe, KeyframeTrajectory, SceneView

logging.getLogger("drake").setLevel(logging.ERROR)
WORKING = ["hammer", "soccer", "scoop"]


def _scenario(task: str, robot: str = "ur5e", seed: int = 0, **changes) -> Scenario:
    s = replace(scenario_for(task, robot), seed=seed, cameras=[], **changes)
    s.meshcat.enabled = False
    return s


def _final_state(result) -> np.ndarray:
    plant_context = result.station.plant.GetMyContextFromRoot(result.context)
    return result.station.plant.GetPositionsAndVelocities(plant_context)


@pytest.mark.parametrize("task", WORKING)
def test_oracle_succeeds_and_the_tool_held_still_fails(task):
    ok = run_scenario(_scenario(task)).summary
    assert ok["success"] is True
    assert 0.0 < ok["completion_time_s"] < get_task(task).duration
    still = _scenario(task, task_options=replace(_scenario(task).task_options, stop_after_success=-1.0))
    still.policy.source = "scripted"
    still.policy.trajectory.kind = "hold"  # the tool stays where the episode starts
    failed = run_scenario(still).summary
    assert failed["success"] is False and failed["completion_time_s"] is None


@pytest.mark.parametrize("task", WORKING)
def test_same_seed_same_episode(task):
    a, b = run_scenario(_scenario(task, seed=3)), run_scenario(_scenario(task, seed=3))
    np.testing.assert_array_equal(_final_state(a), _final_state(b))
    assert a.summary["completion_time_s"] == b.summary["completion_time_s"]
    assert get_task(task).sample(3) == get_task(task).sample(3) != get_task(task).sample(4)


def test_hammer_perturbation_moves_the_nail_and_the_demonstrator_follows_it():
    s = _scenario("hammer", seed=5)
    s.task_options.perturb_time = 1.5  # mid-approach
    result = run_scenario(s)
    moved = result.summary["perturbation"]
    assert np.linalg.norm(np.subtract(moved["nail_xy_to"], moved["nail_xy_from"])) >= 0.04
    assert result.summary["success"] is True
    player_state = result.station.player.GetMyContextFromRoot(result.context).get_abstract_state(0).get_value()
    assert player_state[1].plans == 2  # planned at the start and again on seeing the nail move


def test_scoop_perturbation_throws_a_new_meatball_and_both_are_served():
    s = _scenario("scoop", seed=1, duration=22.0)
    s.task_options.perturb_time = 9.0  # just after the first meatball is served
    result = run_scenario(s)
    assert "meatball1_thrown_to_xy" in result.summary["perturbation"]
    assert result.summary["success"] is True
    assert result.summary["task_metrics"]["meatballs_in_bowl"] == 2
    assert result.summary["completion_time_s"] > 9.0  # not done until the second one is in


def test_demonstrator_sees_only_visible_object_poses():
    station = MakeStation(scenario=_scenario("hammer"))
    context = station.diagram.CreateDefaultContext()
    station.SetInitialState(context)
    player_context = station.player.GetMyContextFromRoot(context)
    objects = station.player.GetInputPort("objects").Eval(player_context)
    assert set(objects) == {"nail", "board"}
    assert all(isinstance(X, RigidTransform) for X in objects.values())
    # The plan is a function of those poses: move the nail in the view, and the strikes follow it.
    task = get_task("hammer")
    source = DemonstratorSource(task, seed=0, chunk_steps=8, chunk_dt=0.1)
    X_tool = task.start_pose(task.sample(0))
    shifted = dict(objects, nail=RigidTransform(objects["nail"].translation() + [0.03, 0.0, 0.0]))
    plans = [source.plan(Observation(0.0, X_tool, None, o), source.initial_state())[1].plan for o in (objects, shifted)]
    lowest = [min(plan.keyframes, key=lambda k: k.X_TaskTool.translation()[2]).X_TaskTool.translation()
              for plan in plans]
    np.testing.assert_allclose(lowest[1][:2] - lowest[0][:2], [0.03, 0.0], atol=1e-9)


def test_keyframe_trajectory_is_minimum_jerk_between_keyframes():
    a, b = RigidTransform([0.0, 0.0, 0.0]), RigidTransform([0.1, 0.0, 0.0])
    trajectory = KeyframeTrajectory([Keyframe(1.0, a), Keyframe(2.0, b)])
    assert trajectory.value(0.0).translation()[0] == 0.0 and trajectory.value(3.0).translation()[0] == 0.1
    assert trajectory.value(1.5).translation()[0] == pytest.approx(0.05)  # symmetric blend
    assert trajectory.value(1.25).translation()[0] == pytest.approx(0.1 * (10 * 0.25**3 - 15 * 0.25**4 + 6 * 0.25**5))
    with pytest.raises(ValueError):
        KeyframeTrajectory([Keyframe(1.0, a), Keyframe(1.0, b)])


def test_task_scenarios_reject_a_mismatched_tool_and_an_unknown_task():
    with pytest.raises(ConfigError, match="tool"):
        Scenario(task="hammer", tool="spoon").validate()
    with pytest.raises(ConfigError, match="task"):
        Scenario(task="juggling").validate()
    with pytest.raises(ConfigError, match="policy.source"):
        replace(Scenario(), policy=replace(Scenario().policy, source="demonstrator")).validate()
    assert set(WORKING) <= set(TASKS)


def test_scene_view_positions():
    view = SceneView(0.0, {"a": RigidTransform([1.0, 2.0, 3.0])})
    np.testing.assert_array_equal(view.position("a"), [1.0, 2.0, 3.0])


def test_oracle_table_counts_a_diverged_episode_as_failed_and_says_why():
    from tia_drake.oracle import Episode, table

    episodes = [Episode("flip_egg", "ur5e", "pan_tiny", 0, True, 1.2, 0.6, 4.0),
                Episode("flip_egg", "ur5e", "pan_tiny", 1, False, None, 0.0, 0.0, "SceneGraph: non-finite pose")]
    text = table(episodes)
    assert "1/2 (50%)" in text and "1.20 s" in text and "0.60" in text
    assert "not simulated to the end: flip_egg/ur5e/pan_tiny/seed 1: SceneGraph: non-finite pose" in text
