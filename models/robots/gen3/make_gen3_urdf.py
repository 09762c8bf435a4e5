"""Writes gen3.urdf: the Kinova Gen3 7-DoF arm from Kinova's published kinematics.

The visuals are low-polygon OBJ meshes (meshes/*.obj, written beside the URDF): software
rendering of VTK's finely tessellated primitives cost twice the render time of the UR5e.
Collision stays with the exact primitives.

The joint origins, axes, position limits, masses and inertias are Kinova's published
numbers (the Gen3 7-DoF URDF, spherical wrist, no vision module). Velocity limits are the
actuators' rated speeds from Kinova's user guide (1.3963 rad/s for the large actuators 1-4,
1.2218 rad/s for the small ones 5-7). The geometry is ours: a cylinder along each link from
its joint to the next and a sphere at each joint, close enough to the real shells for
masking and collision in simulation.

Run from the repository root:  python models/robots/gen3/make_gen3_urdf.py
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

# (link name, mass, com xyz, inertia ixx ixy ixz iyy iyz izz, cylinder radius)
_LINKS = [
    ("base_link", 1.697, (-0.000648, -0.000166, 0.084487),
     (0.004622, 9e-06, 6e-05, 0.004495, 9e-06, 0.002079), 0.050),
    ("shoulder_link", 1.3773, (-2.3e-05, -0.010364, -0.07336),
     (0.00457, 1e-06, 2e-06, 0.004831, 0.000448, 0.001409), 0.046),
    ("half_arm_1_link", 1.1636, (-4.4e-05, -0.09958, -0.013278),
     (0.011088, 5e-06, 0.0, 0.001072, -0.000691, 0.011255), 0.046),
    ("half_arm_2_link", 1.1636, (-4.4e-05, -0.006641, -0.117892),
     (0.010932, 0.0, -7e-06, 0.011127, 0.000606, 0.001043), 0.046),
    ("forearm_link", 0.9302, (-1.8e-05, -0.075478, -0.015006),
     (0.008147, -1e-06, 0.0, 0.000631, -0.0005, 0.008316), 0.040),
    ("spherical_wrist_1_link", 0.6781, (1e-06, -0.009432, -0.063883),
     (0.001596, 0.0, 0.0, 0.001607, 0.000256, 0.000399), 0.036),
    ("spherical_wrist_2_link", 0.6781, (1e-06, -0.045483, -0.00965),
     (0.001641, 0.0, 0.0, 0.00041, -0.000278, 0.001641), 0.036),
    ("bracelet_link", 0.5006, (-0.000281, -0.011402, -0.029798),
     (0.000587, 3e-06, 3e-06, 0.000369, 0.000118, 0.000609), 0.036),
]

# (joint name, parent, child, origin xyz, origin rpy, lower, upper, effort, velocity)
# lower/upper None: continuous joint.
_JOINTS = [
    ("joint_1", "base_link", "shoulder_link", (0, 0, 0.15643), (3.1416, 0, 0),
     None, None, 39.0, 1.3963),
    ("joint_2", "shoulder_link", "half_arm_1_link", (0, 0.005375, -0.12838), (1.5708, 0, 0),
     -2.41, 2.41, 39.0, 1.3963),
    ("joint_3", "half_arm_1_link", "half_arm_2_link", (0, -0.21038, -0.006375), (-1.5708, 0, 0),
     None, None, 39.0, 1.3963),
    ("joint_4", "half_arm_2_link", "forearm_link", (0, 0.006375, -0.21038), (1.5708, 0, 0),
     -2.66, 2.66, 39.0, 1.3963),
    ("joint_5", "forearm_link", "spherical_wrist_1_link", (0, -0.20843, -0.006375), (-1.5708, 0, 0),
     None, None, 9.0, 1.2218),
    ("joint_6", "spherical_wrist_1_link", "spherical_wrist_2_link", (0, 0.00017505, -0.10593),
     (1.5708, 0, 0), -2.23, 2.23, 9.0, 1.2218),
    ("joint_7", "spherical_wrist_2_link", "bracelet_link", (0, -0.10593, -0.00017505), (-1.5708, 0, 0),
     None, None, 9.0, 1.2218),
]

# The flange ("tool0", Kinova's EndEffector_Link): z points out of the interface plate.
_FLANGE = ("bracelet_link", (0, 0, -0.061525), (math.pi, 0, 0))

_COLORS = {True: "0.78 0.79 0.80 1", False: "0.18 0.19 0.21 1"}


def _segment_origin(xyz: tuple[float, float, float]) -> tuple[np.ndarray, tuple[float, float, float], float]:
    """Pose (centre, rpy) and length of a z-aligned cylinder from the origin to xyz."""
    d = np.asarray(xyz, dtype=float)
    length = float(np.linalg.norm(d))
    u = d / length
    # Rotate z onto u: pitch about y, then yaw about z (URDF rpy applies roll, pitch, yaw).
    pitch = math.atan2(math.hypot(u[0], u[1]), u[2])
    yaw = math.atan2(u[1], u[0])
    return d / 2, (0.0, pitch, yaw), length


def _fmt(v) -> str:
    return " ".join(f"{x:.9g}" for x in v)


def _link_shapes(name: str, radius: float, child_offset):
    """(mesh file name, URDF primitive, origin xyz, origin rpy, (kind, dims)) of each part of a link."""
    shapes = [(f"{name}_0.obj", f'<sphere radius="{radius:.4f}"/>', "0 0 0", "0 0 0", ("sphere", (radius,)))]
    if child_offset is not None:
        centre, rpy, length = _segment_origin(child_offset)
        r = radius * 0.9
        shapes.append((f"{name}_1.obj", f'<cylinder radius="{r:.4f}" length="{length:.5f}"/>', _fmt(centre),
                       _fmt(rpy), ("cylinder", (r, length))))
    return shapes


def _child_offsets() -> dict:
    offsets = {parent: xyz for _, parent, _, xyz, *_ in _JOINTS}
    offsets["bracelet_link"] = _FLANGE[1]
    return offsets


def visual_meshes() -> dict:
    """Low-polygon meshes of every visual part, keyed by file name (URDF primitive conventions)."""
    import trimesh

    meshes = {}
    for name, _, _, _, radius in _LINKS:
        for filename, _, _, _, (kind, dims) in _link_shapes(name, radius, _child_offsets().get(name)):
            meshes[filename] = (trimesh.creation.icosphere(subdivisions=2, radius=dims[0]) if kind == "sphere" else
                                trimesh.creation.cylinder(radius=dims[0], height=dims[1], sections=20))
    return meshes


def _link_xml(index: int, name: str, mass, com, inertia, radius, child_offset) -> str:
    ixx, ixy, ixz, iyy, iyz, izz = inertia
    parts = []
    for k, (filename, shape, xyz, rpy, _) in enumerate(_link_shapes(name, radius, child_offset)):
        color = _COLORS[(index + k) % 2 == 0]
        parts.append(f"""    <visual name="{name}_visual_{k}">
      <origin xyz="{xyz}" rpy="{rpy}"/>
      <geometry><mesh filename="meshes/{filename}"/></geometry>
      <material name="{name}_material_{k}"><color rgba="{color}"/></material>
    </visual>
    <collision name="{name}_collision_{k}">
      <origin xyz="{xyz}" rpy="{rpy}"/>
      <geometry>{shape}</geometry>
    </collision>""")
    body = "\n".join(parts)
    return f"""  <link name="{name}">
    <inertial>
      <origin xyz="{_fmt(com)}" rpy="0 0 0"/>
      <mass value="{mass}"/>
      <inertia ixx="{ixx}" ixy="{ixy}" ixz="{ixz}" iyy="{iyy}" iyz="{iyz}" izz="{izz}"/>
    </inertial>
{body}
  </link>"""


def make_urdf() -> str:
    child_offset = _child_offsets()
    links = [_link_xml(i, name, m, com, inertia, r, child_offset.get(name))
             for i, (name, m, com, inertia, r) in enumerate(_LINKS)]
    joints = []
    for name, parent, child, xyz, rpy, lower, upper, effort, velocity in _JOINTS:
        kind = "continuous" if lower is None else "revolute"
        limit = (f'<limit effort="{effort}" velocity="{velocity}"/>' if lower is None else
                 f'<limit lower="{lower}" upper="{upper}" effort="{effort}" velocity="{velocity}"/>')
        joints.append(f"""  <joint name="{name}" type="{kind}">
    <parent link="{parent}"/>
    <child link="{child}"/>
    <origin xyz="{_fmt(xyz)}" rpy="{_fmt(rpy)}"/>
    <axis xyz="0 0 1"/>
    {limit}
  </joint>
  <transmission name="{name}_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="{name}"><hardwareInterface>hardware_interface/PositionJointInterface</hardwareInterface></joint>
    <actuator name="{name}_actuator"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>""")
    parent, xyz, rpy = _FLANGE
    flange = f"""  <link name="tool0"/>
  <joint name="tool0_joint" type="fixed">
    <parent link="{parent}"/>
    <child link="tool0"/>
    <origin xyz="{_fmt(xyz)}" rpy="{_fmt(rpy)}"/>
  </joint>"""
    return ("<?xml version=\"1.0\"?>\n"
            "<!-- Generated by make_gen3_urdf.py from Kinova's published Gen3 7-DoF kinematics. "
            "Do not edit by hand. -->\n"
            "<robot name=\"gen3\">\n" + "\n".join(links) + "\n" + "\n".join(joints) + "\n"
            + flange + "\n</robot>\n")


def main() -> None:
    import trimesh

    mesh_dir = Path(__file__).with_name("meshes")
    mesh_dir.mkdir(exist_ok=True)
    for filename, mesh in visual_meshes().items():
        tmp = mesh_dir / (filename + ".tmp")
        tmp.write_text(trimesh.exchange.obj.export_obj(mesh, include_normals=True, include_texture=False))
        tmp.replace(mesh_dir / filename)
    out = Path(__file__).with_name("gen3.urdf")
    tmp = out.with_suffix(".urdf.tmp")
    tmp.write_text(make_urdf())
    tmp.replace(out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
