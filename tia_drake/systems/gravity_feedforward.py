"""Gravity torques of the arm (and its tool), fed forward through the plant's actuation port."""

from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import BasicVector, LeafSystem


class GravityFeedforward(LeafSystem):
    """``u = Bᵀ (−τ_g(q))`` from the robot-only control plant (base welded, tool attached).

    .. pydrake_system::
        name: GravityFeedforward
        input_ports:
        - robot_state
        output_ports:
        - actuation

    The base only shakes in x, y and yaw, so gravity in the base frame is the world's and the
    welded-base model gives the right torques.
    """

    def __init__(self, control_plant: MultibodyPlant):
        super().__init__()
        self._plant = control_plant
        self._context = control_plant.CreateDefaultContext()
        self._B_T = control_plant.MakeActuationMatrix().T
        n = control_plant.num_positions()
        self._state_port = self.DeclareVectorInputPort("robot_state", 2 * n)
        self.DeclareVectorOutputPort("actuation", control_plant.num_actuators(), self._CalcActuation)

    def _CalcActuation(self, context, output: BasicVector) -> None:
        n = self._plant.num_positions()
        q = self._state_port.Eval(context)[:n]
        # A scratch context for a pure function of q; nothing here outlives the call.
        self._plant.SetPositions(self._context, q)
        tau_g = self._plant.CalcGravityGeneralizedForces(self._context)
        output.SetFromVector(self._B_T @ (-tau_g))
