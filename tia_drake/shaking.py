"""Prescribed-motion chains: a base or camera mount that shakes along named axes.

Drake has no prescribed-motion joint, so a shaking mount is a chain of one-DoF joints, each
PD-actuated inside the plant and driven by a DisturbanceSource (SAP keeps stiff gains stable).
"""

from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Box
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    Frame,
    JointActuator,
    ModelInstanceIndex,
    PdControllerGains,
    PrismaticJoint,
    RevoluteJoint,
    RigidBody,
    SpatialInertia,
    UnitInertia,
)
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from tia_drake.disturbance import DisturbanceProfile
from tia_drake.systems.disturbance_source import DisturbanceSource

_AXIS_VECTORS = {
    "x": (PrismaticJoint, (1.0, 0.0, 0.0)),
    "y": (PrismaticJoint, (0.0, 1.0, 0.0)),
    "z": (PrismaticJoint, (0.0, 0.0, 1.0)),
    "roll": (RevoluteJoint, (1.0, 0.0, 0.0)),
    "pitch": (RevoluteJoint, (0.0, 1.0, 0.0)),
    "yaw": (RevoluteJoint, (0.0, 0.0, 1.0)),
}


@dataclass
class ShakingChain:
    instance: ModelInstanceIndex
    axes: tuple[str, ...]
    joints: list  # one per axis, in order
    actuators: list[JointActuator]
    end_body: RigidBody  # the body everything else is welded to


def AddShakingChain(plant: MultibodyPlant, name: str, parent: Frame, X_PRoot: RigidTransform,
                    axes: tuple[str, ...], kp: list[float], kd: list[float], link_mass: float,
                    end_mass: float) -> ShakingChain:
    """Adds ``parent -> axis joints... -> end body`` in a new model instance called `name`.

    Each joint moves along / about its axis of the root frame (all joint frames coincide at
    X_PRoot with zero motion). With no axes the end body is welded at X_PRoot.
    """
    instance = plant.AddModelInstance(name)

    def body(body_name: str, mass: float) -> RigidBody:
        inertia = SpatialInertia(mass, np.zeros(3), UnitInertia.SolidBox(0.1, 0.1, 0.1))
        return plant.AddRigidBody(body_name, instance, inertia)

    joints, actuators = [], []
    frame = parent
    X_FJ = X_PRoot
    for k, axis in enumerate(axes):
        joint_type, vector = _AXIS_VECTORS[axis]
        last = k == len(axes) - 1
        child = body(f"{name}_end" if last else f"{name}_{axis}_link", end_mass if last else link_mass)
        joint_parent = plant.AddFrame(FixedOffsetFrame(f"{name}_{axis}_parent", frame, X_FJ))
        joint = plant.AddJoint(joint_type(f"{name}_{axis}", joint_parent, child.body_frame(), vector))
        actuator = plant.AddJointActuator(f"{name}_{axis}_actuator", joint, float("inf"))
        actuator.set_controller_gains(PdControllerGains(p=kp[k], d=kd[k]))
        joints.append(joint)
        actuators.append(actuator)
        frame, X_FJ = child.body_frame(), RigidTransform()
    if not axes:
        end = body(f"{name}_end", end_mass)
        plant.WeldFrames(parent, end.body_frame(), X_PRoot)
    else:
        end = plant.get_body(joints[-1].child_body().index())
    return ShakingChain(instance, tuple(axes), joints, actuators, end)


def SetChainPositions(plant: MultibodyPlant, chain: ShakingChain, q: np.ndarray) -> None:
    """Default joint positions (so a fresh context starts on the disturbance, without a transient)."""
    for joint, value in zip(chain.joints, q):
        if isinstance(joint, PrismaticJoint):
            joint.set_default_translation(float(value))
        else:
            joint.set_default_angle(float(value))


def DriveChain(builder: DiagramBuilder, plant: MultibodyPlant, chain: ShakingChain, profile: DisturbanceProfile,
               source_name: str, zero_name: str) -> None:
    """Starts `chain` on `profile` at t = 0 and drives its PD joints' set points from it (zero feedforward)."""
    SetChainPositions(plant, chain, profile(0.0)[0])
    source = builder.AddNamedSystem(source_name, DisturbanceSource(profile))
    builder.Connect(source.get_output_port(), plant.get_desired_state_input_port(chain.instance))
    zero = builder.AddNamedSystem(zero_name, ConstantVectorSource(np.zeros(len(chain.axes))))
    builder.Connect(zero.get_output_port(), plant.get_actuation_input_port(chain.instance))


def RegisterPlate(plant: MultibodyPlant, body: RigidBody, size, X_BG: RigidTransform, rgba) -> None:
    """A visual plate on a chain's end body (the robot's base plate), with no collision."""
    plant.RegisterVisualGeometry(body, X_BG, Box(*size), f"{body.name()}_plate", np.asarray(rgba))
