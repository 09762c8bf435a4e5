"""Replans at the policy rate from a pluggable ActionSource and plays the chunk back smoothly."""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

from tia_drake.frames import interpolate_pose, pose_to_vector9, vector9_to_pose
from tia_drake.policy.source import ActionChunk, ActionSource, Observation


def sample_chunk(chunk: ActionChunk, t: float, poses: list[RigidTransform] | None = None) -> RigidTransform:
    """Pose at time t: linear/SLERP between neighbouring steps, held beyond either end.

    `poses` are the chunk's poses already converted (the player converts once per replan).
    """
    times = chunk.times
    pose = (lambda k: poses[k]) if poses is not None else (lambda k: vector9_to_pose(chunk.poses[k]))
    if t <= times[0]:
        return pose(0)
    if t >= times[-1]:
        return pose(len(times) - 1)
    k = int(np.searchsorted(times, t, side="right")) - 1
    s = (t - times[k]) / (times[k + 1] - times[k])
    return interpolate_pose(pose(k), pose(k + 1), s)


class ActionChunkPlayer(LeafSystem):
    """Asks its source for a new chunk every ``period`` and outputs the interpolated action.

    .. pydrake_system::
        name: ActionChunkPlayer
        input_ports:
        - X_TaskTool_measured
        - image (optional)
        - objects (optional)
        output_ports:
        - X_TaskTool

    The chunk and the source's memory are abstract state, changed only by the periodic
    update (and once at initialisation), so evaluating the output never runs the source.
    A source that uses images is not asked at initialisation: every system's initialisation
    event reads the others' state from before theirs, so the camera's first frame would still be
    blank (a policy shown a black first frame acts on no image at all). The player holds the
    measured pose until the periodic update at t = 0,
    which sees the first rendered frame — the frame a robot-demo recording stores for t = 0.
    The image port is read only when the source uses images, so a scripted source does not
    make the camera render; the objects port (visible objects' task-frame poses) only when the
    source uses objects.
    """

    def __init__(self, source: ActionSource, period: float, image_shape=(128, 128, 3)):
        super().__init__()
        self._source = source
        self._proprio_port = self.DeclareAbstractInputPort("X_TaskTool_measured", AbstractValue.Make(RigidTransform()))
        self._image_port = self.DeclareAbstractInputPort("image", AbstractValue.Make(np.zeros(image_shape, np.uint8)))
        self._objects_port = self.DeclareAbstractInputPort("objects", AbstractValue.Make({}))
        self._chunk_index = self.DeclareAbstractState(AbstractValue.Make((None, source.initial_state(), None)))
        self.DeclareInitializationUnrestrictedUpdateEvent(self._Initialize)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._Replan)
        self.DeclareAbstractOutputPort(
            "X_TaskTool", lambda: AbstractValue.Make(RigidTransform()), self._CalcX_TaskTool,
            prerequisites_of_calc={self.abstract_state_ticket(self._chunk_index), self.time_ticket()})

    def _Initialize(self, context, state) -> None:
        if not self._source.uses_image:
            return self._Replan(context, state)
        X_now = pose_to_vector9(self._proprio_port.Eval(context))
        t = context.get_time()
        hold = ActionChunk(np.array([t, t + 1.0]), np.stack([X_now, X_now]))
        source_state = context.get_abstract_state(self._chunk_index).get_value()[1]
        state.get_mutable_abstract_state(self._chunk_index).set_value(
            (hold, source_state, [vector9_to_pose(v) for v in hold.poses]))

    def _Replan(self, context, state) -> None:
        source_state = context.get_abstract_state(self._chunk_index).get_value()[1]
        image = self._image_port.Eval(context) if self._source.uses_image else None
        objects = self._objects_port.Eval(context) if getattr(self._source, "uses_objects", False) else None
        observation = Observation(context.get_time(), self._proprio_port.Eval(context), image, objects)
        chunk, source_state = self._source.plan(observation, source_state)
        poses = [vector9_to_pose(v) for v in chunk.poses]
        state.get_mutable_abstract_state(self._chunk_index).set_value((chunk, source_state, poses))

    def _CalcX_TaskTool(self, context, output) -> None:
        chunk, _, poses = context.get_abstract_state(self._chunk_index).get_value()
        output.set_value(sample_chunk(chunk, context.get_time(), poses))
