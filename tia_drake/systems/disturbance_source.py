"""Prescribed shaking of the robot base or a camera mount: desired [q; v] as a function of time."""

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from tia_drake.disturbance import DisturbanceProfile


class DisturbanceSource(LeafSystem):
    """Desired state of a chain of shaking joints.

    .. pydrake_system::
        name: DisturbanceSource
        output_ports:
        - desired_state

    ``desired_state`` is ``[q (n); v (n)]`` for the chain's axes in order, in metres / radians.
    """

    def __init__(self, profile: DisturbanceProfile):
        super().__init__()
        self._profile = profile
        n = len(profile.axes)
        self.DeclareVectorOutputPort("desired_state", 2 * n, self._CalcDesiredState,
                                     prerequisites_of_calc={self.time_ticket()})

    def _CalcDesiredState(self, context, output: BasicVector) -> None:
        q, v = self._profile(context.get_time())
        output.SetFromVector(np.concatenate([q, v]))
