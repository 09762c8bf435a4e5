"""Poses of one frame in another, read from the plant's body poses (proprio and X_BaseTask)."""

from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Body
from pydrake.systems.framework import LeafSystem


class RelativePose(LeafSystem):
    """``X_AB = X_WA⁻¹ · X_WB`` where A and B are each a plant body (with a fixed offset) or a
    fixed world frame.

    .. pydrake_system::
        name: RelativePose
        input_ports:
        - body_poses
        output_ports:
        - X_AB (named by the caller, e.g. X_TaskTool)
    """

    def __init__(self, plant: MultibodyPlant, output_name: str, *, body_A: Body | None = None,
                 X_WA: RigidTransform | None = None, body_B: Body | None = None, X_WB: RigidTransform | None = None,
                 X_BodyB: RigidTransform | None = None):
        """`X_BodyB`: frame B's fixed pose in body_B (default: body_B's own frame)."""
        super().__init__()
        if (body_A is None) == (X_WA is None) or (body_B is None) == (X_WB is None):
            raise ValueError("give each of A and B either a body or a fixed world pose")
        self._A = body_A.index() if body_A is not None else RigidTransform(X_WA)
        self._B = body_B.index() if body_B is not None else RigidTransform(X_WB)
        self._X_BodyB = RigidTransform(X_BodyB) if X_BodyB is not None else None
        self._poses_port = self.DeclareAbstractInputPort("body_poses", plant.get_body_poses_output_port().Allocate())
        self.DeclareAbstractOutputPort(output_name, lambda: AbstractValue.Make(RigidTransform()), self._CalcX_AB)

    def _pose(self, spec, poses) -> RigidTransform:
        return spec if isinstance(spec, RigidTransform) else poses[int(spec)]

    def _CalcX_AB(self, context, output) -> None:
        poses = self._poses_port.Eval(context)
        X_WB = self._pose(self._B, poses)
        if self._X_BodyB is not None:
            X_WB = X_WB @ self._X_BodyB
        output.set_value(self._pose(self._A, poses).InvertAndCompose(X_WB))


def ToolPoseInTask(plant: MultibodyPlant, tool_body: Body, X_WTask: RigidTransform) -> RelativePose:
    """Proprio: the tool's pose in the task frame, ``X_TaskTool``."""
    system = RelativePose(plant, "X_TaskTool", X_WA=X_WTask, body_B=tool_body)
    system.set_name("tool_pose_in_task")
    return system


def TaskPoseInBase(plant: MultibodyPlant, base_body: Body, X_WTask: RigidTransform) -> RelativePose:
    """The task frame in the (moving) robot base frame, ``X_BaseTask``, from the measured base pose."""
    system = RelativePose(plant, "X_BaseTask", body_A=base_body, X_WB=X_WTask)
    system.set_name("task_pose_in_base")
    return system


def CameraPoseInTask(plant: MultibodyPlant, mount_body: Body, X_MountCamera: RigidTransform,
                     X_WTask: RigidTransform) -> RelativePose:
    """The camera's pose in the task frame, ``X_TaskCamera``, as the marker in its image gives it."""
    return RelativePose(plant, "X_TaskCamera", X_WA=X_WTask, body_B=mount_body, X_BodyB=X_MountCamera)
