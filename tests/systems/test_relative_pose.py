import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import SpatialInertia

from tia_drake.systems.relative_pose import RelativePose, TaskPoseInBase, ToolPoseInTask


@pytest.fixture
def plant_and_poses():
    plant = MultibodyPlant(0.0)
    a = plant.AddRigidBody("a", SpatialInertia.SolidSphereWithMass(1.0, 0.1))
    b = plant.AddRigidBody("b", SpatialInertia.SolidSphereWithMass(1.0, 0.1))
    plant.Finalize()
    rng = np.random.default_rng(5)
    poses = [RigidTransform(), RigidTransform(RollPitchYaw(rng.uniform(-1, 1, 3)), rng.normal(size=3)),
             RigidTransform(RollPitchYaw(rng.uniform(-1, 1, 3)), rng.normal(size=3))]
    return plant, a, b, poses


def evaluate(system, poses):
    context = system.CreateDefaultContext()
    system.get_input_port().FixValue(context, AbstractValue.Make(poses))
    return system.get_output_port().Eval(context)


def test_tool_pose_in_task_against_matrices(plant_and_poses):
    plant, _, tool, poses = plant_and_poses
    X_WTask = RigidTransform(RollPitchYaw(0, 0, 0.3), [0.45, 0.1, 0.0])
    system = ToolPoseInTask(plant, tool, X_WTask)
    assert system.get_output_port().get_name() == "X_TaskTool"
    X = evaluate(system, poses)
    expected = np.linalg.inv(X_WTask.GetAsMatrix4()) @ poses[int(tool.index())].GetAsMatrix4()
    np.testing.assert_allclose(X.GetAsMatrix4(), expected, atol=1e-12)


def test_task_pose_in_base_against_matrices(plant_and_poses):
    plant, base, _, poses = plant_and_poses
    X_WTask = RigidTransform([0.45, 0.0, 0.0])
    system = TaskPoseInBase(plant, base, X_WTask)
    assert system.get_output_port().get_name() == "X_BaseTask"
    expected = np.linalg.inv(poses[int(base.index())].GetAsMatrix4()) @ X_WTask.GetAsMatrix4()
    np.testing.assert_allclose(evaluate(system, poses).GetAsMatrix4(), expected, atol=1e-12)


def test_needs_exactly_one_spec_per_side(plant_and_poses):
    plant, a, _, _ = plant_and_poses
    with pytest.raises(ValueError):
        RelativePose(plant, "X", body_A=a, X_WA=RigidTransform(), body_B=a)
