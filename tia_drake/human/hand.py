"""The demonstrator's hand and forearm, generated per episode (skin tone and sleeve colour by seed).

Hand frame H: origin on the handle's axis at the middle of the grip, x along the handle towards
its end (the tool's +x), z the tool's +z. The fist closes round the handle: a palm block on the
-y side, four fingers curling over the handle to the +y side, the thumb across; the wrist and a
forearm in a sleeve go on along +x, rising 25 degrees towards -z (away from the tool's working
side), 0.45 m long so that it leaves a camera's view. Visual only (a person's hand may pass
close to a pan's rim or a bottle without physics getting in the way), so it never changes the
task's contact dynamics; the tool it holds collides as it does on the robot.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw

from tia_drake.tools import get_tool

# Skin tones (Fitzpatrick-like range) and sleeve colours, drawn by seed.
SKIN_TONES = ((0.96, 0.80, 0.69), (0.91, 0.72, 0.57), (0.80, 0.60, 0.45), (0.66, 0.46, 0.32), (0.47, 0.32, 0.22),
              (0.33, 0.22, 0.15))
SLEEVES = ((0.15, 0.25, 0.55), (0.55, 0.12, 0.12), (0.20, 0.42, 0.25), (0.25, 0.25, 0.28), (0.85, 0.85, 0.80),
           (0.50, 0.38, 0.22))
FOREARM_RISE = np.radians(25.0)
FOREARM_LENGTH = 0.45


@dataclass(frozen=True)
class HandLook:
    skin: tuple[float, float, float]
    sleeve: tuple[float, float, float]

    @staticmethod
    def from_seed(seed: int) -> "HandLook":
        rng = np.random.default_rng([seed, 31337])
        skin = np.clip(np.array(SKIN_TONES[rng.integers(len(SKIN_TONES))]) + rng.uniform(-0.03, 0.03, 3), 0, 1)
        sleeve = np.clip(np.array(SLEEVES[rng.integers(len(SLEEVES))]) + rng.uniform(-0.05, 0.05, 3), 0, 1)
        return HandLook(tuple(float(c) for c in skin.round(3)), tuple(float(c) for c in sleeve.round(3)))


def X_ToolHand(tool: str) -> RigidTransform:
    """Where the hand holds `tool`: 55 mm in from the handle's end (the robot's flange holds the end)."""
    grip = get_tool(tool).X_ToolEef["ur5e"].translation  # [grip_length, 0, grip_z] by the tools' convention
    return RigidTransform([grip[0] - 0.055, 0.0, grip[2]])


def handle_radius(tool: str) -> float:
    return {"hammer": 0.013, "spoon": 0.008, "hook": 0.014, "golf_club": 0.013}.get(tool, 0.011)


def _visual(name: str, geometry: str, X: RigidTransform, rgb) -> str:
    rpy = RollPitchYaw(X.rotation()).vector()
    pose = " ".join(f"{v:.6g}" for v in (*X.translation(), *rpy))
    rgba = " ".join(f"{c:g}" for c in (*rgb, 1.0))
    return (f'      <visual name="{name}"><pose>{pose}</pose><geometry>{geometry}</geometry>'
            f"<material><diffuse>{rgba}</diffuse></material></visual>")


def _cylinder(r: float, length: float) -> str:
    return f"<cylinder><radius>{r:g}</radius><length>{length:g}</length></cylinder>"


def _box(x: float, y: float, z: float) -> str:
    return f"<box><size>{x:g} {y:g} {z:g}</size></box>"


def hand_sdf(tool: str, look: HandLook, name: str = "human_hand") -> str:
    """SDF of the hand body (frame H) for a grip on `tool`'s handle."""
    r = handle_radius(tool)
    along_x = RigidTransform(RollPitchYaw(0.0, np.pi / 2, 0.0), np.zeros(3))  # a cylinder's axis along x
    parts = [_visual("palm", _box(0.085, 0.028, 0.075), RigidTransform([0.0, -(r + 0.014), 0.0]), look.skin)]
    for k, x in enumerate(np.linspace(-0.032, 0.032, 4)):  # fingers: round the handle from -y over +z... to +y
        for j, a in enumerate(np.radians([70.0, 150.0, 220.0])):
            c = (r + 0.009) * np.array([0.0, -np.cos(a), np.sin(a)])
            X = RigidTransform(RollPitchYaw(a, 0.0, 0.0), c) @ along_x
            parts.append(_visual(f"finger{k}_{j}", _cylinder(0.0095, 0.019), X, look.skin))
    thumb = RigidTransform(RollPitchYaw(0.0, 0.0, np.radians(-20.0)), [0.04, -0.004, -(r + 0.008)]) @ \
        RigidTransform(RollPitchYaw(0.0, np.pi / 2, 0.0), np.zeros(3))
    parts.append(_visual("thumb", _cylinder(0.0105, 0.05), thumb, look.skin))
    # wrist and forearm: from the back of the fist on along +x, rising towards -z
    u = np.array([np.cos(FOREARM_RISE), 0.0, -np.sin(FOREARM_RISE)])
    R_arm = RollPitchYaw(0.0, np.pi / 2 + FOREARM_RISE, 0.0)  # cylinder axis along u
    wrist = np.array([0.05, -(r + 0.010), 0.0])
    parts.append(_visual("wrist", _cylinder(0.028, 0.07), RigidTransform(R_arm, wrist + 0.035 * u), look.skin))
    sleeve_length = FOREARM_LENGTH - 0.07
    parts.append(_visual("sleeve", _cylinder(0.042, sleeve_length),
                         RigidTransform(R_arm, wrist + (0.07 + sleeve_length / 2) * u), look.sleeve))
    body = "\n".join(parts)
    return f"""<?xml version="1.0"?>
<sdf version="1.9">
  <model name="{name}">
    <link name="{name}">
      <inertial><mass>0.45</mass><inertia><ixx>0.002</ixx><iyy>0.004</iyy><izz>0.004</izz>
        <ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial>
{body}
    </link>
  </model>
</sdf>
"""
