import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from tia_drake.robots import get_robot
from tia_drake.station import MakeControlPlant
from tia_drake.systems.gravity_feedforward import GravityFeedforward
from tia_drake.tools import X_ToolEef_for


@pytest.mark.parametrize("robot_name", ["ur5e", "gen3"])
def test_feedforward_holds_the_arm_still_against_gravity(robot_name):
    """With u = -tau_g and nothing else, a continuous plant released at rest stays at rest."""
    robot = get_robot(robot_name)
    control_plant = MakeControlPlant(robot, "hammer", X_ToolEef_for("hammer", robot_name))
    builder = DiagramBuilder()
    plant = builder.AddSystem(MakeControlPlant(robot, "hammer", X_ToolEef_for("hammer", robot_name)))
    gravity = builder.AddSystem(GravityFeedforward(control_plant))
    builder.Connect(plant.get_state_output_port(), gravity.get_input_port())
    builder.Connect(gravity.get_output_port(), plant.get_actuation_input_port())
    diagram = builder.Build()
    assert gravity.get_output_port().size() == robot.num_joints
    simulator = Simulator(diagram)
    plant_context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    q0 = np.array(robot.home) + 0.1
    plant.SetPositions(plant_context, q0)
    simulator.AdvanceTo(0.5)
    assert np.max(np.abs(plant.GetPositions(plant_context) - q0)) < 1e-6
    tau = gravity.get_output_port().Eval(gravity.GetMyContextFromRoot(simulator.get_context()))
    assert np.max(np.abs(tau)) > 1.0  # gravity is not trivially zero for this pose


def test_without_feedforward_the_arm_falls():
    robot = get_robot("ur5e")
    plant = MakeControlPlant(robot, "hammer", X_ToolEef_for("hammer", "ur5e"))
    context = plant.CreateDefaultContext()
    plant.get_actuation_input_port().FixValue(context, np.zeros(6))
    plant.SetPositions(context, np.array(robot.home))
    simulator = Simulator(plant, context)
    simulator.AdvanceTo(0.2)
    assert np.max(np.abs(plant.GetPositions(context) - robot.home)) > 1e-2
