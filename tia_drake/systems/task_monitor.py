"""TaskMonitor: the referee — evaluates a task's success condition on the true object states."""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialVelocity
from pydrake.systems.framework import LeafSystem

from tia_drake.tasks.base import ObjectState, Task


class TaskMonitor(LeafSystem):
    """Checks ``task.succeeded`` every `period` and latches the first success time.

    A task with ``hold_time`` > 0 (wine balancing: "still for 3 s") succeeds once its condition
    has held that long without a break; its completion time is the start of that unbroken span.

    .. pydrake_system::
        name: TaskMonitor
        input_ports:
        - body_poses
        - body_spatial_velocities
        output_ports:
        - status

    ``status`` = [succeeded (0/1), first success time (s; -1 before), succeeding now (0/1),
    since when the condition has held without a break (s; -1 while it does not)], kept in
    discrete state so the result is part of the Context (resets with it).
    """

    CLEARED = np.array([0.0, -1.0, 0.0, -1.0])  # the state before any success

    def __init__(self, task: Task, bodies: dict, X_WTask: RigidTransform, period: float = 0.02):
        super().__init__()
        self._task = task
        self._indices = {name: int(body.index()) for name, body in bodies.items()}
        self._X_TaskW = X_WTask.inverse()
        self._poses = self.DeclareAbstractInputPort("body_poses", AbstractValue.Make([RigidTransform()]))
        self._velocities = self.DeclareAbstractInputPort("body_spatial_velocities",
                                                         AbstractValue.Make([SpatialVelocity()]))
        self._state = self.DeclareDiscreteState(self.CLEARED)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._Update)
        self.DeclareStateOutputPort("status", self._state)

    def object_states(self, context) -> dict[str, ObjectState]:
        poses, velocities = self._poses.Eval(context), self._velocities.Eval(context)
        R_TaskW = self._X_TaskW.rotation()
        return {name: ObjectState(self._X_TaskW @ poses[i], R_TaskW @ velocities[i].translational(),
                                  R_TaskW @ velocities[i].rotational())
                for name, i in self._indices.items()}

    def _Update(self, context, discrete_state) -> None:
        done, first, _, since = context.get_discrete_state(self._state).value()
        t = context.get_time()
        now = bool(self._task.succeeded(self.object_states(context)))
        since = (since if since >= 0 else t) if now else -1.0
        if now and not done and t - since >= self._task.hold_time - 1e-9:
            done, first = 1.0, since
        discrete_state.set_value(self._state, np.array([done, first, float(now), since]))
