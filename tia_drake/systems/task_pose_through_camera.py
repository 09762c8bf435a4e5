"""The task frame in the robot base frame as a robot with a once-calibrated camera believes it."""

from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Body
from pydrake.systems.framework import LeafSystem


class TaskPoseThroughCamera(LeafSystem):
    """``X_BaseTask = X_BaseCamera_calibrated · X_CameraTask(t)``: the camera sees the task (the marker)
    every step, but its pose in the base frame is the one calibrated before the run. Exact while neither
    moves; a shaking camera or base puts the believed task frame off by the motion (the paper's
    camera-frame actions, which need that extrinsic).

    .. pydrake_system::
        name: TaskPoseThroughCamera
        input_ports:
        - body_poses
        output_ports:
        - X_BaseTask
    """

    def __init__(self, plant: MultibodyPlant, camera_body: Body, X_BodyCamera: RigidTransform,
                 X_WTask: RigidTransform, X_BaseCamera_calibrated: RigidTransform):
        super().__init__()
        self._camera = camera_body.index()
        self._X_BodyCamera = RigidTransform(X_BodyCamera)
        self._X_WTask = RigidTransform(X_WTask)
        self._X_BaseCamera = RigidTransform(X_BaseCamera_calibrated)
        self._poses_port = self.DeclareAbstractInputPort("body_poses", plant.get_body_poses_output_port().Allocate())
        self.DeclareAbstractOutputPort("X_BaseTask", lambda: AbstractValue.Make(RigidTransform()), self._CalcX_BaseTask)

    def _CalcX_BaseTask(self, context, output) -> None:
        X_WCamera = self._poses_port.Eval(context)[int(self._camera)] @ self._X_BodyCamera
        X_CameraTask = X_WCamera.InvertAndCompose(self._X_WTask)
        output.set_value(self._X_BaseCamera @ X_CameraTask)
