"""Generates the tool models (OBJ visuals with normals, SDF, mount YAML) with trimesh.

Every tool frame follows one convention so that the mount is one formula:
  origin  the tool's functional point (documented per tool below),
  +x      along the handle, from the functional point towards the grip end,
  +z      the tool's working normal (strike direction, bowl/pan up, club face normal).
The robot grips the handle at its end: the flange frame Eef sits at the grip end with
z_Eef = -x_Tool (the tool sticks straight out of the flange) and x_Eef = z_Tool, so
X_ToolEef = [Ry(-90 deg), p_ToolGrip]. Both robots' flanges (UR5e tool0, Gen3 tool0)
follow the ISO 9409 convention (z out of the plate), so they share the mount.

Run from the repository root:  python models/tools/make_tools.py
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

_HERE = Path(__file__).parent
_STEEL = (0.62, 0.64, 0.68, 1.0)
_WOOD = (0.55, 0.36, 0.18, 1.0)
_BLACK = (0.12, 0.12, 0.13, 1.0)
_RUBBER = (0.85, 0.32, 0.10, 1.0)
_DENSITY = {"steel": 7800.0, "wood": 700.0, "aluminium": 2700.0, "plastic": 1100.0}


@dataclass
class Part:
    """One rigid piece of a tool: a mesh in the tool frame, and how it collides."""

    name: str
    mesh: trimesh.Trimesh
    rgba: tuple[float, float, float, float]
    material: str
    # ("box", size) | ("cylinder", radius, length) | ("mesh",): collision primitive, posed by X
    collision: tuple = ("mesh",)
    X: np.ndarray = field(default_factory=lambda: np.eye(4))


@dataclass
class Tool:
    name: str
    description: str
    frame: str
    grip_length: float  # p_ToolGrip = [grip_length, 0, grip_z]
    grip_z: float
    parts: list[Part]


def _pose(xyz=(0.0, 0.0, 0.0), axis_to: str = "z") -> np.ndarray:
    """4x4 pose whose z axis points along the named tool axis (x, y or z)."""
    X = np.eye(4)
    if axis_to == "x":
        X[:3, :3] = trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0])[:3, :3]
    elif axis_to == "y":
        X[:3, :3] = trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0])[:3, :3]
    X[:3, 3] = xyz
    return X


def _cylinder_part(name, radius, length, xyz, axis, rgba, material) -> Part:
    X = _pose(xyz, axis)
    mesh = trimesh.creation.cylinder(radius=radius, height=length, sections=32, transform=X)
    return Part(name, mesh, rgba, material, ("cylinder", radius, length), X)


def _box_part(name, size, xyz, rgba, material) -> Part:
    X = _pose(xyz)
    mesh = trimesh.creation.box(extents=size, transform=X)
    return Part(name, mesh, rgba, material, ("box", tuple(size)), X)


def hammer() -> Tool:
    head_len, head_r, handle_len, handle_r = 0.10, 0.016, 0.28, 0.013
    zc = -head_len / 2
    return Tool(
        "hammer", "Claw-less carpenter's hammer: steel head, wooden handle (0.10 x 0.30 m).",
        "origin at the centre of the striking face; +z out of the face (strike direction); "
        "+x along the handle towards the grip",
        handle_len, zc,
        [_cylinder_part("head", head_r, head_len, (0, 0, zc), "z", _STEEL, "steel"),
         _cylinder_part("handle", handle_r, handle_len - head_r, (head_r + (handle_len - head_r) / 2, 0, zc),
                        "x", _WOOD, "wood")])


def spoon() -> Tool:
    # A shallow bowl: a spherical cap (55 mm curvature radius) cut 38 mm round, 15 mm deep, 1.5 mm
    # shell, so its front lip is a thin wedge that slides under food on a pan floor.
    rim, curvature, t, handle_len = 0.038, 0.055, 0.0015, 0.24
    centre = (0.0, 0.0, float(np.sqrt(curvature**2 - rim**2)))
    outer = trimesh.creation.icosphere(subdivisions=4, radius=curvature).apply_translation(centre)
    inner = trimesh.creation.icosphere(subdivisions=4, radius=curvature - t).apply_translation(centre)
    below = trimesh.creation.box(extents=[3 * rim, 3 * rim, rim], transform=_pose((0, 0, -rim / 2)))
    bowl = outer.difference(inner).intersection(below)
    return Tool(
        "spoon", "Serving spoon: a shallow steel bowl (76 mm across, 15 mm deep, 1.5 mm thin) on a flat handle.",
        "origin at the centre of the bowl's rim circle; +z up out of the bowl; +x along the handle "
        "towards the grip",
        rim + handle_len, 0.0,
        [Part("bowl", bowl, _STEEL, "steel"),
         _box_part("handle", (handle_len, 0.016, 0.004), (rim - 0.002 + handle_len / 2, 0, -0.002), _STEEL, "steel")])


def _lip_profile(floor_radius: float, lip_width: float, lip_height: float, t: float, flare_deg: float) -> np.ndarray:
    """(r, z) outline of a pan's shell, counter-clockwise, from the axis under the floor to the axis on it.

    The cooking surface is flat out to `floor_radius`, then curves up as a quarter ellipse
    (`lip_width` out, `lip_height` up) whose tangent starts level and ends `flare_deg` from the
    horizontal: food sliding outwards meets a ramp that turns its leading edge up, which is what
    flips it. The shell is `t` thick, offset along the outward normal.
    """
    phi = np.radians(np.linspace(0.0, flare_deg, 12))
    inner = np.column_stack([floor_radius + lip_width * np.sin(phi), lip_height * (1.0 - np.cos(phi))])
    normal = np.column_stack([lip_height * np.sin(phi), -lip_width * np.cos(phi)])
    outer = inner + t * normal / np.linalg.norm(normal, axis=1, keepdims=True)
    return np.vstack([[0.0, -t], outer, inner[::-1], [0.0, 0.0]])


def make_pan(name: str, label: str, floor: float, lip_width: float, lip_height: float, handle_len: float,
             square: bool = False) -> Tool:
    """A frying pan: a flat floor (radius, or half side for the square pan, `floor`) and a curved lip."""
    t, flare = 0.003, 75.0
    rim = floor + lip_width * np.sin(np.radians(flare))
    height = lip_height * (1.0 - np.cos(np.radians(flare)))
    if square:  # a griddle: square floor, four flat walls sloping out at 50 degrees (shallow edges)
        slope = np.radians(50.0)
        wall_len = height / np.sin(slope)
        rim = floor + wall_len * np.cos(slope)
        parts = [_box_part("floor", (2 * floor, 2 * floor, t), (0, 0, -t / 2), _BLACK, "aluminium")]
        for k, (dx, dy) in enumerate([(1, 0), (0, 1), (-1, 0), (0, -1)]):
            X = trimesh.transformations.rotation_matrix(np.pi / 2 * k, [0, 0, 1]) @ \
                trimesh.transformations.translation_matrix([floor + 0.5 * wall_len * np.cos(slope), 0,
                                                            0.5 * wall_len * np.sin(slope) - t / 2]) @ \
                trimesh.transformations.rotation_matrix(-(np.pi / 2 - slope), [0, 1, 0])
            size = (t, 2 * rim, wall_len + t)
            parts.append(Part(f"wall{k}", trimesh.creation.box(extents=size, transform=X), _BLACK, "aluminium",
                              ("box", size), X))
        shape = f"square, {2 * floor * 1000:.0f} mm floor, {height * 1000:.0f} mm walls at 50 deg"
    else:
        body = trimesh.creation.revolve(_lip_profile(floor, lip_width, lip_height, t, flare), sections=48)
        parts = [Part("body", body, _BLACK, "aluminium")]
        shape = (f"round, {2 * floor * 1000:.0f} mm floor, {2 * rim * 1000:.0f} mm across the rim, "
                 f"{height * 1000:.0f} mm curved lip")
    handle_z = height * 0.8
    parts.append(_cylinder_part("handle", 0.011, handle_len, (rim + handle_len / 2 - 0.005, 0, handle_z), "x",
                                _BLACK, "plastic"))
    return Tool(
        name, f"Frying pan ({label}): {shape}, black handle.",
        "origin at the centre of the cooking surface; +z up; +x along the handle towards the grip",
        rim + handle_len - 0.005, handle_z, parts)


# The paper's five pans: large, medium, small, tiny and a square one with shallow edges.
PANS = {"pan_large": dict(label="large", floor=0.085, lip_width=0.030, lip_height=0.040, handle_len=0.17),
        "pan_medium": dict(label="medium", floor=0.072, lip_width=0.026, lip_height=0.036, handle_len=0.16),
        "pan_small": dict(label="small", floor=0.060, lip_width=0.022, lip_height=0.032, handle_len=0.15),
        "pan_tiny": dict(label="tiny", floor=0.048, lip_width=0.018, lip_height=0.028, handle_len=0.14),
        "pan_square": dict(label="square", floor=0.085, lip_width=0.0, lip_height=0.018, handle_len=0.17,
                           square=True)}


def hook() -> Tool:
    # A bottle hook bent into a broad U: a 120-degree cradle (inner radius 40 mm, 60 mm wide, 3 mm
    # steel) that slides under a lying wine bottle at its balance point and carries it level, on a
    # 300 mm rod. The cradle's axis is the tool's y axis; the rod leaves its rim along +x.
    radius, t, width, arc_deg, rod_r, shaft_len = 0.040, 0.003, 0.06, 120.0, 0.005, 0.30
    axis_z = radius  # the cradle's axis above the origin (its inner bottom)
    turn_y = _pose((0.0, 0.0, axis_z), "y")
    tube = trimesh.creation.cylinder(radius=radius + t, height=width, sections=64, transform=turn_y).difference(
        trimesh.creation.cylinder(radius=radius, height=width + 0.01, sections=64, transform=turn_y))
    rim_z = axis_z - radius * np.cos(np.radians(arc_deg / 2))  # the cradle's rims, above the origin
    below = trimesh.creation.box(extents=[3 * radius, 2 * width, rim_z + t], transform=_pose((0, 0, (rim_z - t) / 2)))
    bend = tube.intersection(below)
    rim_x = float(np.sqrt((radius + t / 2) ** 2 - (axis_z - rim_z) ** 2))
    zc = rim_z - rod_r
    return Tool(
        "hook", "Steel bottle hook: a 300 mm rod ending in a broad U-bend, a 120-degree cradle (80 mm across, "
        "60 mm wide) that carries a wine bottle level at its balance point.",
        "origin at the inner bottom of the U-bend (where the bottle rests); +z up; +y along the cradle's axis; "
        "+x along the rod towards the grip",
        shaft_len, zc,
        [Part("bend", bend, _STEEL, "steel"),
         _cylinder_part("shaft", rod_r, shaft_len - rim_x, (rim_x + (shaft_len - rim_x) / 2, 0, zc), "x",
                        _STEEL, "steel"),
         _cylinder_part("grip", 0.014, 0.10, (shaft_len - 0.05, 0, zc), "x", _RUBBER, "plastic")])


def golf_club() -> Tool:
    head = (0.035, 0.10, 0.045)  # x (along shaft), y (toe-heel), z (face normal)
    shaft_len = 0.40
    zc = -head[2] / 2
    return Tool(
        "golf_club", "Short putter-style club for kicking a ball: a 100 mm steel head on a 400 mm shaft.",
        "origin at the centre of the club face; +z out of the face (hitting direction); +x along the "
        "shaft towards the grip",
        shaft_len, zc,
        [_box_part("head", head, (head[0] / 2, 0, zc), _STEEL, "aluminium"),
         _cylinder_part("shaft", 0.007, shaft_len - head[0], (head[0] + (shaft_len - head[0]) / 2, 0, zc),
                        "x", _BLACK, "aluminium"),
         _cylinder_part("grip", 0.013, 0.12, (shaft_len - 0.06, 0, zc), "x", _RUBBER, "plastic")])


TOOLS = [hammer, spoon, hook, golf_club] + [
    (lambda name=name, kw=kw: make_pan(name, **kw)) for name, kw in PANS.items()]


def _inertial(parts: list[Part]) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, centre of mass and rotational inertia about the COM, all in the tool frame."""
    mass, moment, I_origin = 0.0, np.zeros(3), np.zeros((3, 3))
    for part in parts:
        m = part.mesh.volume * _DENSITY[part.material]
        c = part.mesh.center_mass
        I_c = part.mesh.moment_inertia * _DENSITY[part.material]
        mass += m
        moment += m * c
        I_origin += I_c + m * (c @ c * np.eye(3) - np.outer(c, c))
    com = moment / mass
    I_com = I_origin - mass * (com @ com * np.eye(3) - np.outer(com, com))
    return mass, com, I_com


def _rpy(X: np.ndarray) -> str:
    r, p, y = trimesh.transformations.euler_from_matrix(X, axes="sxyz")
    return f"{X[0, 3]:.6g} {X[1, 3]:.6g} {X[2, 3]:.6g} {r:.9g} {p:.9g} {y:.9g}"


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(path)


def write_tool(tool: Tool) -> None:
    folder = _HERE / tool.name
    folder.mkdir(exist_ok=True)
    mass, com, inertia = _inertial(tool.parts)
    elements = []
    for part in tool.parts:
        obj = folder / f"{part.name}.obj"
        _write_atomic(obj, trimesh.exchange.obj.export_obj(part.mesh, include_normals=True, include_texture=False))
        rgba = " ".join(f"{c:g}" for c in part.rgba)
        kind = part.collision[0]
        if kind == "box":
            geometry, pose = f"<box><size>{' '.join(f'{s:g}' for s in part.collision[1])}</size></box>", _rpy(part.X)
        elif kind == "cylinder":
            radius, length = part.collision[1], part.collision[2]
            geometry = f"<cylinder><radius>{radius:g}</radius><length>{length:g}</length></cylinder>"
            pose = _rpy(part.X)
        else:  # concave shapes (bowl, pan, hook bend): rigid hydroelastic sees the true surface,
            # point contact would see only the convex hull
            geometry, pose = f"<mesh><uri>{part.name}.obj</uri></mesh>", "0 0 0 0 0 0"
        properties = ("\n        <drake:proximity_properties><drake:rigid_hydroelastic/></drake:proximity_properties>"
                      if kind == "mesh" else "")
        elements.append(f"""      <visual name="{part.name}">
        <geometry><mesh><uri>{part.name}.obj</uri></mesh></geometry>
        <material><diffuse>{rgba}</diffuse></material>
      </visual>
      <collision name="{part.name}">
        <pose>{pose}</pose>
        <geometry>{geometry}</geometry>{properties}
      </collision>""")
    sdf = f"""<?xml version="1.0"?>
<!-- Generated by models/tools/make_tools.py. Do not edit by hand. -->
<!-- {tool.description} -->
<!-- Tool frame (the body frame "{tool.name}"): {tool.frame}. -->
<sdf version="1.9" xmlns:drake="http://drake.mit.edu">
  <model name="{tool.name}">
    <link name="{tool.name}">
      <inertial>
        <pose>{com[0]:.6g} {com[1]:.6g} {com[2]:.6g} 0 0 0</pose>
        <mass>{mass:.6g}</mass>
        <inertia>
          <ixx>{inertia[0, 0]:.6g}</ixx><ixy>{inertia[0, 1]:.6g}</ixy><ixz>{inertia[0, 2]:.6g}</ixz>
          <iyy>{inertia[1, 1]:.6g}</iyy><iyz>{inertia[1, 2]:.6g}</iyz><izz>{inertia[2, 2]:.6g}</izz>
        </inertia>
      </inertial>
{chr(10).join(elements)}
    </link>
  </model>
</sdf>
"""
    _write_atomic(folder / f"{tool.name}.sdf", sdf)
    grip = f"[{tool.grip_length:.6g}, 0.0, {tool.grip_z:.6g}]"
    mount = f"""# Generated by models/tools/make_tools.py. Do not edit by hand.
# X_ToolEef: the robot flange frame (tool0) expressed in the tool frame; the flange grips
# the handle's end with its z axis pointing along the handle into the tool.
description: "{tool.description}"
frame: "{tool.frame}"
mass: {mass:.6g}
X_ToolEef:
  ur5e:
    translation: {grip}
    rotation: !Rpy {{ deg: [0.0, -90.0, 0.0] }}
  gen3:
    translation: {grip}
    rotation: !Rpy {{ deg: [0.0, -90.0, 0.0] }}
"""
    _write_atomic(folder / "tool.yaml", mount)
    print(f"wrote {folder}: mass {mass:.3f} kg, {sum(len(p.mesh.faces) for p in tool.parts)} faces")


def main() -> None:
    for make in TOOLS:
        write_tool(make())


if __name__ == "__main__":
    main()
