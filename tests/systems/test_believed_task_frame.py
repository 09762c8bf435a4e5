"""TaskPoseThroughCamera and ToolPoseInBelievedTask against plain 4x4 matrices."""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import SpatialInertia

from tia_drake.systems.task_pose_through_camera import TaskPoseThroughCamera
from tia_drake.systems.tool_pose_in_believed_task import ToolPoseInBelievedTask


def _plant_and_poses():
    plant = MultibodyPlant(0.0)
    bodies = [plant.AddRigidBody(name, SpatialInertia.SolidSphereWithMass(1.0, 0.1)) for name in ("base", "tool",
                                                                                                    "mount")]
    plant.Finalize()
    rng = np.random.default_rng(7)
    poses = [RigidTransform()] + [RigidTransform(RollPitchYaw(rng.uniform(-1, 1, 3)), rng.normal(size=3))
                                  for _ in bodies]
    return plant, bodies, poses


def M(X: RigidTransform) -> np.ndarray:
    return X.GetAsMatrix4()


def test_task_pose_through_camera_is_the_calibration_times_what_the_camera_sees():
    plant, (base, _, mount), poses = _plant_and_poses()
    X_MountCamera = RigidTransform(RollPitchYaw(0.1, -0.2, 0.3), [0.01, 0.02, 0.03])
    X_WTask = RigidTransform(RollPitchYaw(0, 0, 0.4), [0.45, 0.0, 0.0])
    X_BaseCamera = RigidTransform(RollPitchYaw(0.5, 0.1, -0.2), [0.3, -0.4, 0.6])
    system = TaskPoseThroughCamera(plant, mount, X_MountCamera, X_WTask, X_BaseCamera)
    context = system.CreateDefaultContext()
    system.get_input_port().FixValue(context, AbstractValue.Make(poses))
    X_WCamera = M(poses[int(mount.index())]) @ M(X_MountCamera)
    expected = M(X_BaseCamera) @ np.linalg.inv(X_WCamera) @ M(X_WTask)
    np.testing.assert_allclose(M(system.get_output_port().Eval(context)), expected, atol=1e-12)
    # calibrated where the camera and base really are: the true task frame in the base
    X_BaseCamera_true = RigidTransform(np.linalg.inv(M(poses[int(base.index())])) @ X_WCamera)
    exact = TaskPoseThroughCamera(plant, mount, X_MountCamera, X_WTask, X_BaseCamera_true)
    context = exact.CreateDefaultContext()
    exact.get_input_port().FixValue(context, AbstractValue.Make(poses))
    np.testing.assert_allclose(M(exact.get_output_port().Eval(context)),
                               np.linalg.inv(M(poses[int(base.index())])) @ M(X_WTask), atol=1e-12)


def test_tool_pose_in_believed_task_is_the_kinematics_through_the_believed_frame():
    plant, (base, tool, _), poses = _plant_and_poses()
    X_BaseTask = RigidTransform(RollPitchYaw(0.2, 0.0, 0.7), [0.5, 0.1, -0.1])
    system = ToolPoseInBelievedTask(plant, base, tool)
    context = system.CreateDefaultContext()
    system.GetInputPort("body_poses").FixValue(context, AbstractValue.Make(poses))
    system.GetInputPort("X_BaseTask").FixValue(context, AbstractValue.Make(X_BaseTask))
    X_BaseTool = np.linalg.inv(M(poses[int(base.index())])) @ M(poses[int(tool.index())])
    np.testing.assert_allclose(M(system.get_output_port().Eval(context)), np.linalg.inv(M(X_BaseTask)) @ X_BaseTool,
                               atol=1e-12)
