"""HandTargets: the hand rig's joint set points that put the held tool at the commanded X_TaskTool."""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.framework import BasicVector, LeafSystem


def hand_joint_positions(X_RootHand: RigidTransform) -> np.ndarray:
    """[x, y, z, yaw, pitch, roll] of a chain x, y, z, then yaw about z, pitch about the new y,
    roll about the newest x (R = Rz Ry Rx), all at the root frame's origin."""
    rpy = RollPitchYaw(X_RootHand.rotation())
    return np.concatenate([X_RootHand.translation(), [rpy.yaw_angle(), rpy.pitch_angle(), rpy.roll_angle()]])


class HandTargets(LeafSystem):
    """X_TaskTool -> q of the hand chain: X_RootHand = X_WRoot⁻¹ · X_WTask · X_TaskTool · X_ToolHand.

    .. pydrake_system::
        name: HandTargets
        input_ports:
        - X_TaskTool
        output_ports:
        - q

    The chain's root sits at the hand's start pose, so its angles start at zero and stay far
    from the pitch = ±90° singularity for the turns a hand makes in a demonstration.
    """

    def __init__(self, X_WRoot: RigidTransform, X_WTask: RigidTransform, X_ToolHand: RigidTransform):
        super().__init__()
        self._X_RootTask = X_WRoot.inverse() @ X_WTask
        self._X_ToolHand = X_ToolHand
        self.DeclareAbstractInputPort("X_TaskTool", AbstractValue.Make(RigidTransform()))
        self.DeclareVectorOutputPort("q", 6, self._Calc)

    def _Calc(self, context, output: BasicVector) -> None:
        X_TaskTool = self.get_input_port().Eval(context)
        output.SetFromVector(hand_joint_positions(self._X_RootTask @ X_TaskTool @ self._X_ToolHand))
