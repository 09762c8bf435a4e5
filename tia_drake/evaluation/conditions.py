"""The robustness conditions of an evaluation, applied to a scenario: where the camera stands, how it and the
robot's base shake, whether a person perturbs the task, and which of the task's tools is used.

A condition is data; `apply` writes it into a copy of the scenario's typed fields (the camera's `eye`, the
cameras' and the base's `disturbance`, `task_options.perturb_time`), so a condition can equally be written
into a scenario YAML by hand and every run records the scenario it really ran.
"""

from __future__ import annotations

import copy
from dataclasses import asdict, dataclass

import numpy as np

from tia_drake.config import ConfigError
from tia_drake.scenario import ACTION_FRAMES, AxisMotion, Disturbance, Scenario


@dataclass(frozen=True)
class Conditions:
    camera_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)  # metres added to each policy camera's eye (task)
    camera_yaw_deg: float = 0.0  # each camera orbited about its target, about the task z axis
    camera_shake_deg: float = 0.0  # sinusoidal roll / pitch / yaw of the camera mount, amplitude (degrees)
    camera_shake_hz: float = 1.0
    base_shake_m: float = 0.0  # sinusoidal x / y motion of the robot's base, amplitude (metres)
    base_shake_hz: float = 1.0
    perturb_time: float | None = None  # the task's human perturbation at this time (s); None: the scenario's
    tool: str | None = None  # another tool of the task's (e.g. one of the five pans); None: the scenario's
    action_frame: str | None = None  # task | base | camera (scenario control.action_frame); None: the scenario's
    stabilise: bool | None = None  # warp the cameras' images back into their still views (camera.stabilise)

    def __post_init__(self):
        if len(self.camera_offset) != 3 or not np.all(np.isfinite(self.camera_offset)):
            raise ConfigError(f"camera offset: expected 3 finite numbers (metres), got {self.camera_offset!r}")
        for name in ("camera_shake_deg", "base_shake_m"):
            if not getattr(self, name) >= 0:
                raise ConfigError(f"{name.replace('_', ' ')}: expected an amplitude >= 0, got {getattr(self, name)!r}")
        if self.action_frame is not None and self.action_frame not in ACTION_FRAMES:
            raise ConfigError(f"action frame {self.action_frame!r}: expected one of {', '.join(ACTION_FRAMES)}")
        for name in ("camera_shake_hz", "base_shake_hz"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"{name.replace('_', ' ')}: expected a frequency > 0 Hz, got {getattr(self, name)!r}")

    def label(self) -> str:
        """A short name for tables and plots: the knobs that differ from none."""
        parts = []
        if any(self.camera_offset):
            parts.append("cam+" + ",".join(f"{v * 100:g}" for v in self.camera_offset) + "cm")
        if self.camera_yaw_deg:
            parts.append(f"cam yaw {self.camera_yaw_deg:g}deg")
        if self.camera_shake_deg:
            parts.append(f"cam shake {self.camera_shake_deg:g}deg@{self.camera_shake_hz:g}Hz")
        if self.base_shake_m:
            parts.append(f"base shake {self.base_shake_m * 100:g}cm@{self.base_shake_hz:g}Hz")
        if self.perturb_time is not None and self.perturb_time >= 0:
            parts.append(f"perturb@{self.perturb_time:g}s")
        if self.tool is not None:
            parts.append(self.tool)
        if self.action_frame is not None:
            parts.append(f"{self.action_frame} frame")
        if self.stabilise is not None:
            parts.append("stabilised" if self.stabilise else "unstabilised")
        return " ".join(parts) or "nominal"

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "Conditions":
        return cls(**{**d, "camera_offset": tuple(d.get("camera_offset", (0.0, 0.0, 0.0)))})

    def apply(self, scenario: Scenario) -> Scenario:
        """A copy of `scenario` under these conditions (shakes replace the scenario's own where set)."""
        s = copy.deepcopy(scenario)
        for camera in s.cameras:
            eye, target = np.array(camera.eye, float), np.array(camera.target, float)
            if self.camera_yaw_deg:
                a = np.radians(self.camera_yaw_deg)
                R = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
                eye = target + R @ (eye - target)
            camera.eye = (eye + np.array(self.camera_offset)).tolist()
            if self.stabilise is not None:
                camera.stabilise = bool(self.stabilise)
            if self.camera_shake_deg:
                camera.disturbance = Disturbance("sinusoid", {
                    axis: AxisMotion(self.camera_shake_deg, self.camera_shake_hz, phase)
                    for axis, phase in (("roll", 0.0), ("pitch", 60.0), ("yaw", 120.0))})
        if self.base_shake_m:
            s.base.disturbance = Disturbance("sinusoid", {"x": AxisMotion(self.base_shake_m, self.base_shake_hz, 0.0),
                                                          "y": AxisMotion(self.base_shake_m, self.base_shake_hz, 90.0)})
        if self.perturb_time is not None:
            s.task_options.perturb_time = float(self.perturb_time)
        if self.tool is not None:
            s.tool = self.tool
        if self.action_frame is not None:
            s.control.action_frame = self.action_frame
        return s.validate()


def parse_shake(text: str | None, unit: str) -> tuple[float, float]:
    """'AMPLITUDE' or 'AMPLITUDE@HZ' (e.g. '2@1.5') -> (amplitude, frequency; 1 Hz unless given)."""
    if text is None:
        return 0.0, 1.0
    try:
        amplitude, _, hz = text.partition("@")
        return float(amplitude), float(hz) if hz else 1.0
    except ValueError:
        raise ConfigError(f"shake {text!r}: expected AMPLITUDE[@HZ], amplitude in {unit} (e.g. 2@1.5)") from None


def parse_offset(text: str | None) -> tuple[float, float, float]:
    """'DX,DY,DZ' in metres -> a tuple."""
    if text is None:
        return 0.0, 0.0, 0.0
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3:
        raise ConfigError(f"camera offset {text!r}: expected DX,DY,DZ in metres (e.g. 0.05,0,0)")
    return values


def parse_eye_target(text: str, option: str) -> tuple[list[float], list[float]]:
    """'EX,EY,EZ:TX,TY,TZ' (a camera's eye and the point it looks at, task frame, metres) -> (eye, target)."""
    try:
        eye, target = ([float(v) for v in part.split(",")] for part in text.split(":"))
        if len(eye) == 3 and len(target) == 3:
            return eye, target
    except ValueError:
        pass
    raise ConfigError(f"{option} {text!r}: expected EX,EY,EZ:TX,TY,TZ (eye and target in the task frame, metres)")
