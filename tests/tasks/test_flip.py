"""Pan flipping: the flip on the robot, the five pans, the foods, the referee, the layered flick."""

import logging

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix

from tia_drake.oracle import scenario_for
from tia_drake.scenario import Scenario, replace
from tia_drake.simulate import run_scenario
from tia_drake.tasks import get_task
from tia_drake.tasks.base import LayeredMotion, ObjectState, Step
from tia_drake.tasks.flip import PANS, pan_grip, pan_rim_radius

logging.getLogger("drake").setLevel(logging.ERROR)


def _scenario(task: str, seed: int = 0) -> Scenario:
    s = replace(scenario_for(task, "ur5e"), seed=seed, cameras=[], duration=3.0)
    s.meshcat.enabled = False
    return s


@pytest.mark.parametrize("food", ["egg", "bun", "patty"])
def test_ur5e_flips_the_food_and_a_pan_held_still_does_not(food):
    ok = run_scenario(_scenario(f"flip_{food}")).summary
    assert ok["success"] is True and 0.5 < ok["completion_time_s"] < 3.0
    assert ok["task_metrics"]["food_up_cos"] < -0.9  # still turned over a second later (a bun rocks on its dome)
    still = _scenario(f"flip_{food}")
    still.task_options.stop_after_success = -1.0
    still.policy.source, still.policy.trajectory.kind = "scripted", "hold"
    failed = run_scenario(still).summary
    assert failed["success"] is False and failed["task_metrics"]["food_up_cos"] > 0.9


def test_same_seed_same_flip():
    a, b = (run_scenario(_scenario("flip_egg", seed=4)) for _ in range(2))
    state = [r.station.plant.GetPositionsAndVelocities(r.station.plant.GetMyContextFromRoot(r.context)) for r in (a, b)]
    np.testing.assert_array_equal(state[0], state[1])
    assert get_task("flip_egg").sample(4) == get_task("flip_egg").sample(4) != get_task("flip_egg").sample(5)


def test_layered_motion_overlaps_channels_and_rests_at_the_ends():
    X0 = RigidTransform([0.0, 0.0, 0.2])
    motion = LayeredMotion(X0, {"x": [Step(1.0, 0.2, 0.1)], "z": [Step(1.1, 0.2, 0.05), Step(1.5, 0.2, -0.05)],
                                "tilt": [Step(1.1, 0.2, 0.3)]}, pivot=np.array([0.3, 0.0, 0.0]))
    assert motion.start_time == 1.0 and motion.end_time == pytest.approx(1.7)
    np.testing.assert_allclose(motion.value(0.0).GetAsMatrix4(), X0.GetAsMatrix4())
    mid = motion.value(1.2)  # x done by half, z and the tilt under way at once
    assert 0.0 < mid.translation()[0] and motion.value(1.15).translation()[2] > 0.2 - 1e-9
    end = motion.value(1.7)
    np.testing.assert_allclose(end.rotation().ToAngleAxis().angle(), 0.3, atol=1e-12)
    # tilted about the pivot: the pivot ends where the translation alone puts it
    np.testing.assert_allclose((end @ RigidTransform([0.3, 0.0, 0.0])).translation(), [0.4, 0.0, 0.2], atol=1e-12)
    with pytest.raises(ValueError, match="channels"):
        LayeredMotion(X0, {"roll": [Step(0.0, 1.0, 0.1)]})

ZERO = np.zeros(3)


def _objects(X_TaskPan: RigidTransform, X_PanFood: RigidTransform, v_food=ZERO) -> dict:
    return {"pan": ObjectState(X_TaskPan, ZERO, ZERO), "food": ObjectState(X_TaskPan @ X_PanFood, v_food, ZERO)}


@pytest.mark.parametrize("food", ["egg", "bun", "patty"])
def test_referee_wants_the_food_turned_over_in_the_pan_and_settled(food):
    task = get_task(f"flip_{food}")
    X_TaskPan = RigidTransform(RotationMatrix.MakeZRotation(0.7), [0.1, 0.0, 0.2])
    over = RotationMatrix.MakeXRotation(np.pi)
    assert task.succeeded(_objects(X_TaskPan, RigidTransform(over, [0.01, 0.02, 0.012])))
    assert not task.succeeded(_objects(X_TaskPan, RigidTransform([0.01, 0.02, 0.0])))  # right way up
    assert not task.succeeded(_objects(X_TaskPan, RigidTransform(over, [0.2, 0.0, -0.18])))  # on the table
    assert not task.succeeded(_objects(X_TaskPan, RigidTransform(over, [0.05, 0.0, -0.18])))  # under the pan
    assert not task.succeeded(_objects(X_TaskPan, RigidTransform(over, [0.0, 0.0, 0.012]), np.array([0, 0, -1.0])))
    tilted = RotationMatrix.MakeYRotation(np.radians(100.0))  # on its edge against the lip
    assert not task.succeeded(_objects(X_TaskPan, RigidTransform(tilted, [0.06, 0.0, 0.03])))


def test_every_pan_is_a_tool_of_every_flip_task_and_nothing_else():
    for food in ("egg", "bun", "patty"):
        for pan in PANS:
            Scenario(task=f"flip_{food}", tool=pan).validate()
            assert get_task(f"flip_{food}").with_tool(pan).tool == pan
        with pytest.raises(ValueError, match="pan_large"):
            get_task(f"flip_{food}").with_tool("hammer")
    assert get_task("flip_egg").tool == "pan_large"  # binding a tool never changes the registered task


def test_pans_differ_in_size_and_their_grip_is_on_the_handle():
    rims = [pan_rim_radius(p) for p in ("pan_large", "pan_medium", "pan_small", "pan_tiny")]
    assert rims == sorted(rims, reverse=True) and rims[-1] > 0.05 and rims[0] < 0.13
    for pan in PANS:
        grip = pan_grip(pan)
        assert grip[0] > pan_rim_radius(pan) + 0.1  # the hand is beyond the rim, on the handle
