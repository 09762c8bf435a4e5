"""Turns a task-frame tool action into the flange command for differential IK."""

from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem


def CalcX_BaseEef(X_BaseTask: RigidTransform, X_TaskTool: RigidTransform, X_ToolEef: RigidTransform) -> RigidTransform:
    """X_BaseEef = X_BaseTask · X_TaskTool · X_ToolEef (the paper's deployment equation)."""
    return X_BaseTask @ X_TaskTool @ X_ToolEef


class FrameTransformer(LeafSystem):
    """``X_BaseEef = X_BaseTask · X_TaskTool · X_ToolEef``.

    .. pydrake_system::
        name: FrameTransformer
        input_ports:
        - X_TaskTool
        - X_BaseTask
        output_ports:
        - X_BaseEef

    ``X_BaseTask`` is the *measured* task frame in the robot base frame, so a shaking base
    is compensated at the IK rate; ``X_ToolEef`` is the fixed mount.
    """

    def __init__(self, X_ToolEef: RigidTransform):
        super().__init__()
        self._X_ToolEef = RigidTransform(X_ToolEef)
        self._X_TaskTool_port = self.DeclareAbstractInputPort("X_TaskTool", AbstractValue.Make(RigidTransform()))
        self._X_BaseTask_port = self.DeclareAbstractInputPort("X_BaseTask", AbstractValue.Make(RigidTransform()))
        self.DeclareAbstractOutputPort("X_BaseEef", lambda: AbstractValue.Make(RigidTransform()), self._CalcX_BaseEef)

    def _CalcX_BaseEef(self, context, output) -> None:
        output.set_value(CalcX_BaseEef(self._X_BaseTask_port.Eval(context), self._X_TaskTool_port.Eval(context),
                                       self._X_ToolEef))
