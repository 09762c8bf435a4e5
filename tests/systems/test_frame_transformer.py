import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RollPitchYaw

from tia_drake.systems.frame_transformer import FrameTransformer


def test_ports_and_composition_against_matrices():
    rng = np.random.default_rng(3)
    X_ToolEef = RigidTransform(RollPitchYaw(0.0, -np.pi / 2, 0.0), [0.28, 0.0, -0.05])
    X_BaseTask = RigidTransform(RollPitchYaw(0.0, 0.0, 0.1), [0.45, 0.02, 0.0])
    X_TaskTool = RigidTransform(RollPitchYaw(rng.uniform(-1, 1, 3)), rng.uniform(-0.2, 0.2, 3))
    system = FrameTransformer(X_ToolEef)
    assert [system.get_input_port(i).get_name() for i in range(2)] == ["X_TaskTool", "X_BaseTask"]
    assert system.get_output_port().get_name() == "X_BaseEef"
    context = system.CreateDefaultContext()
    system.GetInputPort("X_TaskTool").FixValue(context, AbstractValue.Make(X_TaskTool))
    system.GetInputPort("X_BaseTask").FixValue(context, AbstractValue.Make(X_BaseTask))
    X_BaseEef = system.get_output_port().Eval(context)
    expected = X_BaseTask.GetAsMatrix4() @ X_TaskTool.GetAsMatrix4() @ X_ToolEef.GetAsMatrix4()
    np.testing.assert_allclose(X_BaseEef.GetAsMatrix4(), expected, atol=1e-12)
