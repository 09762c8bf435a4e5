"""Joint speeds a task's demonstrated tool motion asks of a robot, against its rated limits.

Takes the demonstrator's first plan from the episode's start (what the oracle will command),
and follows it with the robot's kinematics alone (q' = J⁺ V of the tool, from the start
posture, 2 ms steps; no dynamics, no limits), printing each joint's peak speed and the worst
ratio to the model's velocity limit. A ratio above 1 means the robot cannot move the tool as
the person did: the differential IK will clip it and the tool lags.

    python benchmarks/demo_joint_speeds.py --tasks flip_egg wine --robots ur5e gen3
"""

import argparse
import logging

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable

from tia_drake.oracle import scenario_for
from tia_drake.scenario import replace
from tia_drake.station import MakeStation
from tia_drake.tasks.base import SceneView


def peak_joint_speeds(task: str, robot: str, seed: int = 0, dt: float = 0.002) -> tuple[np.ndarray, np.ndarray, float]:
    scenario = replace(scenario_for(task, robot), seed=seed, cameras=[])
    scenario.meshcat.enabled = False
    station = MakeStation(scenario=scenario)
    context = station.diagram.CreateDefaultContext()
    station.SetInitialState(context)
    objects = station.monitor.object_states(station.monitor.GetMyContextFromRoot(context))
    view = SceneView(0.0, {name: state.X_TaskObject for name, state in objects.items()})
    X_TaskTool0 = station.task.start_pose(station.episode)
    plan = station.task.demonstrate([view], X_TaskTool0, np.random.default_rng([seed, 7919, 0]))
    plant = station.control_plant
    tool = plant.GetFrameByName(scenario.tool)
    plant_context = station.plant.GetMyContextFromRoot(context)
    q = station.plant.GetPositions(plant_context, station.robot_instance)
    control_context = plant.CreateDefaultContext()
    X_BaseTask = station.plant.EvalBodyPoseInWorld(plant_context, station.base.end_body).InvertAndCompose(
        station.X_WTask)
    peak = np.zeros(len(q))
    for t in np.arange(plan.start_time, plan.end_time, dt):
        Xa, Xb = X_BaseTask @ plan.value(t), X_BaseTask @ plan.value(t + dt)
        turn = (Xb.rotation() @ Xa.rotation().inverse()).ToAngleAxis()
        V = np.concatenate([turn.axis() * turn.angle() / dt, (Xb.translation() - Xa.translation()) / dt])
        plant.SetPositions(control_context, q)
        J = plant.CalcJacobianSpatialVelocity(control_context, JacobianWrtVariable.kV, tool, np.zeros(3),
                                              plant.world_frame(), plant.world_frame())
        qdot = np.linalg.lstsq(J, V, rcond=None)[0]
        peak = np.maximum(peak, np.abs(qdot))
        q = q + qdot * dt
    limits = plant.GetVelocityUpperLimits()
    return peak, limits, float(plan.end_time - plan.start_time)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", default=["flip_egg", "wine"])
    parser.add_argument("--robots", nargs="+", default=["ur5e", "gen3"])
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    logging.getLogger("drake").setLevel(logging.ERROR)
    for task in args.tasks:
        for robot in args.robots:
            peak, limits, span = peak_joint_speeds(task, robot, args.seed)
            ratio = peak / limits
            print(f"{task:10} {robot:5} plan {span:4.1f} s  peak rad/s {np.array2string(peak, precision=2)}  "
                  f"limits {np.array2string(limits, precision=2)}  "
                  f"worst ratio {ratio.max():.2f} (joint {ratio.argmax() + 1})")


if __name__ == "__main__":
    main()
