"""The robot's start posture: joint angles that put the tool at a task-frame pose."""

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import BodyIndex
from pydrake.solvers import Solve

from tia_drake.errors import TiaError
from tia_drake.robots import RobotSpec


class PostureError(TiaError, RuntimeError):
    """No joint posture holds the tool where the task begins."""


def SolveStartPosture(control_plant: MultibodyPlant, robot: RobotSpec, tool_frame, X_BaseTool: RigidTransform,
                      tolerance: float = 1e-4, clearance: float = 0.08) -> np.ndarray:
    """Joint angles nearest the robot's home posture with the tool at `X_BaseTool` (base frame).

    Every joint stays within 170 degrees of home and every link origin `clearance` above the base plane
    (the table), which keeps the solution on the home posture's branch (elbow up). Raises
    PostureError naming the pose when it is out of reach.
    """
    ik = InverseKinematics(control_plant)
    q = ik.q()
    home = np.array(robot.home)
    span = np.radians(170.0)
    ik.prog().AddBoundingBoxConstraint(home - span, home + span, q)
    fixed = {int(b.index()) for b in control_plant.GetBodiesWeldedTo(control_plant.world_body())}
    tool = {int(b.index()) for b in control_plant.GetBodiesWeldedTo(tool_frame.body())}
    for k in range(control_plant.num_bodies()):
        if k in fixed or k in tool:
            continue
        ik.AddPositionConstraint(control_plant.get_body(BodyIndex(k)).body_frame(), np.zeros(3),
                                 control_plant.world_frame(),
                                 [-np.inf, -np.inf, clearance], [np.inf, np.inf, np.inf])
    ik.AddPositionConstraint(tool_frame, np.zeros(3), control_plant.world_frame(),
                             X_BaseTool.translation() - tolerance, X_BaseTool.translation() + tolerance)
    ik.AddOrientationConstraint(tool_frame, RigidTransform().rotation(), control_plant.world_frame(),
                                X_BaseTool.rotation(), 1e-3)
    ik.prog().AddQuadraticErrorCost(np.eye(len(home)), home, q)
    rng = np.random.default_rng(0)  # deterministic restarts around home (the solver is local); keep the nearest
    best = None
    for guess in [home] + [home + rng.uniform(-0.8, 0.8, len(home)) for _ in range(12)]:
        ik.prog().SetInitialGuess(q, guess)
        result = Solve(ik.prog())
        if result.is_success() and (best is None or result.get_optimal_cost() < best.get_optimal_cost()):
            best = result
    result = best
    if result is None:
        raise PostureError(f"{robot.name}: no joint posture puts the tool at {X_BaseTool.translation().round(3)} "
                           f"(base frame) with the requested orientation")
    return result.GetSolution(q)
