"""Pan flipping: the five pans, the foods, and the referee's verdict on known states."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RotationMatrix

from tia_drake.scenario import Scenario
from tia_drake.tasks import get_task
from tia_drake.tasks.base import ObjectState
from tia_drake.tasks.flip import PANS, pan_grip, pan_rim_radius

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
