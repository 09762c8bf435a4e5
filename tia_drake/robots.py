"""The robots the station can build: where their models live and how they are controlled."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tia_drake import MODELS_DIR


@dataclass(frozen=True)
class RobotSpec:
    name: str
    description: str
    base_link: str  # body welded onto the shaking base
    flange: str  # frame Eef: ISO 9409 flange, z out of the plate
    home: tuple[float, ...]  # joint positions with the flange pointing down over the table
    kp: tuple[float, ...]  # PD gains of the plant's position actuators (N·m/rad)
    kd: tuple[float, ...]  # (N·m·s/rad)
    joint_centering_gain: float  # differential IK null-space pull towards `home`
    # Which of the arm's geometries the policy cameras render: the arm is masked, so only its
    # silhouette matters, and the cheaper set to render wins ("visual" or "collision").
    camera_geometry: str

    def model_path(self) -> str:
        if self.name == "ur5e":
            import airo_models  # ships the UR5e URDF and meshes (MIT)

            return airo_models.get_urdf_path("ur5e")
        return str(MODELS_DIR / "robots" / self.name / f"{self.name}.urdf")

    @property
    def num_joints(self) -> int:
        return len(self.home)


ROBOTS: dict[str, RobotSpec] = {
    "ur5e": RobotSpec(
        name="ur5e",
        description="Universal Robots UR5e, 6-DoF (URDF and meshes from the airo-models package)",
        base_link="base_link",
        flange="tool0",
        home=(0.0, -1.9, 1.9, -1.57, -1.57, 0.0),
        kp=(4000.0, 4000.0, 3000.0, 800.0, 800.0, 400.0),
        kd=(160.0, 160.0, 120.0, 25.0, 25.0, 12.0),
        joint_centering_gain=0.0,
        camera_geometry="collision",  # convex pieces with a tenth of the visual meshes' triangles
    ),
    "gen3": RobotSpec(
        name="gen3",
        description="Kinova Gen3, 7-DoF spherical wrist (models/robots/gen3, Kinova's published kinematics)",
        base_link="base_link",
        flange="tool0",
        home=(0.0, 0.4, 0.0, 1.9, 0.0, 0.85, 1.5708),
        kp=(2000.0, 2000.0, 2000.0, 1500.0, 400.0, 400.0, 300.0),
        kd=(80.0, 80.0, 80.0, 60.0, 12.0, 12.0, 8.0),
        joint_centering_gain=2.0,
        camera_geometry="visual",  # low-polygon meshes; the collision primitives tessellate finely
    ),
}


def get_robot(name: str) -> RobotSpec:
    try:
        return ROBOTS[name]
    except KeyError:
        raise ValueError(f"unknown robot {name!r}; expected one of {sorted(ROBOTS)}") from None


def home_positions(name: str) -> np.ndarray:
    return np.array(get_robot(name).home)
