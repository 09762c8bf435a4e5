import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix

from tia_drake.systems.tracking_error import TrackingError


def test_error_of_a_known_offset():
    system = TrackingError()
    context = system.CreateDefaultContext()
    system.GetInputPort("X_desired").FixValue(context, AbstractValue.Make(RigidTransform([0.1, 0.2, 0.3])))
    actual = RigidTransform(RotationMatrix.MakeXRotation(0.05), [0.1, 0.2, 0.303])
    system.GetInputPort("X_actual").FixValue(context, AbstractValue.Make(actual))
    np.testing.assert_allclose(system.get_output_port().Eval(context), [0.003, 0.05], atol=1e-12)
