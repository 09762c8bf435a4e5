"""Proprio through the task frame the controller believes: the robot's own kinematics, not the marker's."""

from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Body
from pydrake.systems.framework import LeafSystem


class ToolPoseInBelievedTask(LeafSystem):
    """``X_TaskTool = X_BaseTask⁻¹ · X_BaseTool`` with ``X_BaseTool`` the arm's forward kinematics (the
    tool's pose in the robot base frame) and ``X_BaseTask`` the task frame the controller believes (a
    once-calibrated one, see TaskPoseThroughCamera): what a policy whose actions go through that frame
    gets as proprio. With the measured task frame it is the true ``X_TaskTool``.

    .. pydrake_system::
        name: ToolPoseInBelievedTask
        input_ports:
        - body_poses
        - X_BaseTask
        output_ports:
        - X_TaskTool
    """

    def __init__(self, plant: MultibodyPlant, base_body: Body, tool_body: Body):
        super().__init__()
        self._base, self._tool = base_body.index(), tool_body.index()
        self._poses_port = self.DeclareAbstractInputPort("body_poses", plant.get_body_poses_output_port().Allocate())
        self._X_BaseTask_port = self.DeclareAbstractInputPort("X_BaseTask", AbstractValue.Make(RigidTransform()))
        self.DeclareAbstractOutputPort("X_TaskTool", lambda: AbstractValue.Make(RigidTransform()), self._CalcX_TaskTool)

    def _CalcX_TaskTool(self, context, output) -> None:
        poses = self._poses_port.Eval(context)
        X_BaseTool = poses[int(self._base)].InvertAndCompose(poses[int(self._tool)])
        output.set_value(self._X_BaseTask_port.Eval(context).InvertAndCompose(X_BaseTool))
