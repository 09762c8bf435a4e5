"""Distance between the commanded and the achieved tool pose, for logging and result.json."""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import BasicVector, LeafSystem

from tia_drake.frames import pose_error


class TrackingError(LeafSystem):
    """``[|p_desired - p_actual| (m), angle(R_desiredᵀ R_actual) (rad)]``.

    .. pydrake_system::
        name: TrackingError
        input_ports:
        - X_desired
        - X_actual
        output_ports:
        - error
    """

    def __init__(self):
        super().__init__()
        self._desired_port = self.DeclareAbstractInputPort("X_desired", AbstractValue.Make(RigidTransform()))
        self._actual_port = self.DeclareAbstractInputPort("X_actual", AbstractValue.Make(RigidTransform()))
        self.DeclareVectorOutputPort("error", 2, self._CalcError)

    def _CalcError(self, context, output: BasicVector) -> None:
        output.SetFromVector(np.array(pose_error(self._desired_port.Eval(context), self._actual_port.Eval(context))))
