"""Typed scenarios: every knob of the deployment diagram, loaded from diagrams/*.yaml.

One loading mechanism (``load_config``) reads any of the project's config dataclasses with
``pydrake.common.yaml.yaml_load_typed``; every field has a default and a comment, and
``validate()`` rejects bad values by field name at load time.
"""

import copy
import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.common.schema import Transform
from pydrake.multibody.plant import MultibodyPlantConfig

from tia_drake.config import check, check_finite, load_config
from tia_drake.disturbance import DisturbanceProfile
from tia_drake.robots import ROBOTS
from tia_drake.tasks import TASKS
from tia_drake.tools import available_tools

BASE_AXES = ("x", "y", "yaw")
CAMERA_AXES = ("x", "y", "z", "roll", "pitch", "yaw")
DISTURBANCE_KINDS = ("none", "sinusoid", "noise")


@dataclass
class AxisMotion:
    amplitude: float = 0.0  # metres for x/y/z, degrees for roll/pitch/yaw
    frequency: float = 1.0  # Hz (sinusoid only)
    phase: float = 0.0  # degrees (sinusoid only)


@dataclass
class Disturbance:
    kind: str = "none"  # none | sinusoid (per axis) | noise (band-limited, seeded)
    axes: dict[str, AxisMotion] = field(default_factory=dict)  # axis name -> motion
    band: list[float] = field(default_factory=lambda: [0.5, 2.0])  # noise pass band [low, high] in Hz
    seed: int = 0  # noise seed, combined with the scenario seed

    def validate(self, where: str, allowed_axes: tuple[str, ...]) -> None:
        check(self.kind in DISTURBANCE_KINDS, f"{where}.kind", f"one of {DISTURBANCE_KINDS}", self.kind)
        for axis, motion in self.axes.items():
            check(axis in allowed_axes, f"{where}.axes", f"axis names from {allowed_axes}", axis)
            check(motion.amplitude >= 0, f"{where}.axes.{axis}.amplitude", ">= 0", motion.amplitude)
            check(motion.frequency > 0, f"{where}.axes.{axis}.frequency", "> 0 Hz", motion.frequency)
        check(0 <= self.seed < 2**32, f"{where}.seed", "0 <= seed < 2^32", self.seed)
        check(len(self.band) == 2 and 0 < self.band[0] < self.band[1], f"{where}.band",
               "[low, high] with 0 < low < high (Hz)", self.band)


@dataclass
class CameraScenario:
    name: str = "camera0"  # port and frame prefix
    eye: list[float] = field(default_factory=lambda: [0.55, -0.55, 0.60])  # camera position in the task frame (m)
    target: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.15])  # point it looks at, task frame (m)
    width: int = 128  # image width (px)
    height: int = 128  # image height (px)
    fov_y: float = 50.0  # vertical field of view (degrees)
    # rendered at supersample x width/height and area-resized: a camera whose image is cut out of a finer one
    # (the human video's policy view: ~242 px of a 640x480 frame per 128) looks as soft as that one
    supersample: int = 1
    rate: float = 10.0  # frames per second; 0 follows the policy rate
    label: bool = True  # render the label image too (needed by the embodiment masker)
    mask_fill: list[int] = field(default_factory=lambda: [0, 0, 0])  # RGB written over masked pixels
    disturbance: Disturbance = field(default_factory=Disturbance)  # camera shake (mount motion)
    # warp each image back into the view the camera was set up with, by its orientation measured in the task
    # frame (systems/view_stabiliser.py): a camera shaking about its centre then shows the policy a still view
    stabilise: bool = False

    def validate(self, where: str) -> None:
        check(len(self.eye) == 3 and len(self.target) == 3, f"{where}.eye/target", "3 numbers each",
               (self.eye, self.target))
        check(self.eye != self.target, f"{where}.eye", "a point different from target", self.eye)
        check(16 <= self.width <= 4096 and 16 <= self.height <= 4096, f"{where}.width/height",
               "16..4096 pixels", (self.width, self.height))
        check(1.0 < self.fov_y < 170.0, f"{where}.fov_y", "1..170 degrees", self.fov_y)
        check(isinstance(self.supersample, int) and 1 <= self.supersample <= 8, f"{where}.supersample",
               "an integer 1..8", self.supersample)
        check(self.rate >= 0, f"{where}.rate", ">= 0 Hz", self.rate)
        check(isinstance(self.stabilise, bool), f"{where}.stabilise", "true or false", self.stabilise)
        check(len(self.mask_fill) == 3 and all(0 <= c <= 255 for c in self.mask_fill), f"{where}.mask_fill",
               "3 integers in 0..255", self.mask_fill)
        self.disturbance.validate(f"{where}.disturbance", CAMERA_AXES)


@dataclass
class BaseScenario:
    X_WBase: Transform = field(default_factory=Transform)  # nominal robot base pose in the world
    disturbance: Disturbance = field(default_factory=Disturbance)  # base shake on x, y, yaw
    kp: list[float] = field(default_factory=lambda: [2.0e5, 2.0e5, 2.0e4])  # PD gains x, y (N/m), yaw (N·m/rad)
    kd: list[float] = field(default_factory=lambda: [4.0e3, 4.0e3, 4.0e2])  # damping x, y, yaw

    def validate(self, where: str) -> None:
        self.disturbance.validate(f"{where}.disturbance", BASE_AXES)
        check(len(self.kp) == 3 and len(self.kd) == 3 and min(self.kp + self.kd) > 0, f"{where}.kp/kd",
               "3 positive numbers each (x, y, yaw)", (self.kp, self.kd))


TRAJECTORY_KINDS = ("figure_eight", "hold")


@dataclass
class TrajectoryScenario:
    kind: str = "figure_eight"  # figure_eight | hold (stay at the first observed pose)
    center: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.20])  # figure-eight centre, task frame (m)
    size: list[float] = field(default_factory=lambda: [0.24, 0.12])  # full extent along task x and y (m)
    speed: float = 0.2  # tool speed along the path (m/s)
    approach_time: float = 2.0  # minimum-jerk move from the first observed pose to the path (s)

    def validate(self, where: str) -> None:
        check(self.kind in TRAJECTORY_KINDS, f"{where}.kind", f"one of {TRAJECTORY_KINDS}", self.kind)
        check(len(self.center) == 3, f"{where}.center", "3 numbers", self.center)
        check(len(self.size) == 2 and min(self.size) > 0, f"{where}.size", "2 positive numbers", self.size)
        check(self.speed > 0, f"{where}.speed", "> 0 m/s", self.speed)
        check(self.approach_time > 0, f"{where}.approach_time", "> 0 s", self.approach_time)


POLICY_SOURCES = ("scripted", "demonstrator", "checkpoint")
ACTION_FRAMES = ("task", "base", "camera")


@dataclass
class PolicyScenario:
    source: str = "scripted"  # scripted (a task-frame trajectory) | demonstrator (the task's oracle) | checkpoint
    checkpoint: str = ""  # for source: checkpoint — a trained policy's folder (model.safetensors, config.json)
    device: str = "cpu"  # for source: checkpoint — where it infers: cpu | cuda | auto (cuda where torch sees one)
    trajectory: TrajectoryScenario = field(default_factory=TrajectoryScenario)  # for source: scripted
    rate: float = 10.0  # replans per second (Hz)
    chunk_steps: int = 8  # action steps executed per replan
    chunk_dt: float = 0.1  # time between action steps (s)

    def validate(self, where: str) -> None:
        check(self.source in POLICY_SOURCES, f"{where}.source", f"one of {POLICY_SOURCES}", self.source)
        self.trajectory.validate(f"{where}.trajectory")
        check(self.source != "checkpoint" or bool(self.checkpoint), f"{where}.checkpoint",
               "a checkpoint folder for source: checkpoint", self.checkpoint)
        check(self.device in ("cpu", "cuda", "auto"), f"{where}.device", "cpu | cuda | auto", self.device)
        check(self.rate > 0, f"{where}.rate", "> 0 Hz", self.rate)
        check(self.chunk_steps >= 1, f"{where}.chunk_steps", ">= 1", self.chunk_steps)
        check(self.chunk_dt > 0, f"{where}.chunk_dt", "> 0 s", self.chunk_dt)
        check(self.chunk_steps * self.chunk_dt >= 1.0 / self.rate - 1e-9, f"{where}.chunk_steps",
               "a chunk that lasts at least one replan period", self.chunk_steps * self.chunk_dt)


@dataclass
class TaskOptions:
    perturb_time: float = -1.0  # when the task's perturbation happens (s); < 0: never
    stop_after_success: float = 1.0  # end the episode this long after success (s); < 0: run the full duration
    demo_speed: float = 1.0  # demonstrator tempo (1 = the task's robot timing; humans are faster)

    def validate(self, where: str) -> None:
        check(self.demo_speed > 0, f"{where}.demo_speed", "> 0", self.demo_speed)


@dataclass
class ControlScenario:
    ik_rate: float = 200.0  # differential IK rate (Hz)
    compensate_base_motion: bool = True  # feed the measured base pose (False: the nominal one)
    # the frame the policy's actions are taken in (the paper's action-frame ablation): task — through the
    # task frame measured every step (the marker); base — the robot base frame, the task frame where it
    # was calibrated once; camera — the policy camera's frame, through a once-calibrated camera extrinsic
    action_frame: str = "task"
    gravity_feedforward: bool = True  # add gravity torques through the actuation port
    joint_velocity_scale: float = 1.0  # fraction of the model's joint velocity limits IK may use
    max_tool_speed: float = 1.5  # end-effector translational speed limit (m/s)
    max_tool_angular_speed: float = 6.0  # end-effector angular speed limit (rad/s)

    def validate(self, where: str) -> None:
        check(20.0 <= self.ik_rate <= 2000.0, f"{where}.ik_rate", "20..2000 Hz", self.ik_rate)
        check(0 < self.joint_velocity_scale <= 2.0, f"{where}.joint_velocity_scale", "in (0, 2]",
               self.joint_velocity_scale)
        check(self.max_tool_speed > 0 and self.max_tool_angular_speed > 0, f"{where}.max_tool_speed",
               "positive limits", (self.max_tool_speed, self.max_tool_angular_speed))
        check(self.action_frame in ACTION_FRAMES, f"{where}.action_frame", " | ".join(ACTION_FRAMES),
               self.action_frame)


@dataclass
class MeshcatScenario:
    enabled: bool = True  # build a meshcat visualiser (no browser is opened)
    port: int = 0  # 0 picks a free port; meshcat always binds localhost
    record: bool = True  # record the run for playback.html
    publish_period: float = 0.04  # seconds between recorded frames


def _default_plant() -> MultibodyPlantConfig:
    return MultibodyPlantConfig(time_step=0.002, discrete_contact_approximation="lagged")


def _default_task_frame() -> Transform:
    X = Transform()
    X.translation = [0.45, 0.0, 0.0]
    return X


@dataclass
class Scenario:
    robot: str = "ur5e"  # ur5e | gen3
    tool: str = "hammer"  # a folder of models/tools with tool.yaml
    task: str = "none"  # none (table and task frame only) | a task of tia_drake.tasks (hammer, soccer, scoop, flip_*)
    task_options: TaskOptions = field(default_factory=TaskOptions)  # perturbation and episode end
    X_WTask: Transform = field(default_factory=_default_task_frame)  # task frame on the table top (z = 0)
    task_board: bool = False  # the human demos' ChArUco board marks the task frame, not the axes (as they saw it)
    base: BaseScenario = field(default_factory=BaseScenario)  # shaking robot base
    cameras: list[CameraScenario] = field(default_factory=lambda: [CameraScenario()])  # policy cameras
    policy: PolicyScenario = field(default_factory=PolicyScenario)  # where actions come from
    control: ControlScenario = field(default_factory=ControlScenario)  # IK and actuation
    plant: MultibodyPlantConfig = field(default_factory=_default_plant)  # discrete plant settings
    meshcat: MeshcatScenario = field(default_factory=MeshcatScenario)  # visualisation and recording
    duration: float = 10.0  # simulated seconds
    metrics_start: float = 2.5  # tracking statistics ignore the first seconds (approach)
    seed: int = 0  # seeds every random choice of the episode

    def validate(self):
        check_finite(self)
        check(self.robot in ROBOTS, "robot", f"one of {sorted(ROBOTS)}", self.robot)
        check(self.tool in available_tools(), "tool", f"one of {available_tools()}", self.tool)
        check(self.task == "none" or self.task in TASKS, "task", f"'none' or one of {sorted(TASKS)}", self.task)
        if self.task != "none":
            allowed = TASKS[self.task].allowed_tools()
            check(self.tool in allowed, "tool", f"{' | '.join(allowed)} for task {self.task!r}", self.tool)
        check(self.policy.source != "demonstrator" or self.task != "none", "policy.source",
               "a task (the demonstrator belongs to a task)", self.policy.source)
        self.task_options.validate("task_options")
        self.base.validate("base")
        names = [c.name for c in self.cameras]
        check(len(set(names)) == len(names), "cameras", "unique camera names", names)
        for i, camera in enumerate(self.cameras):
            camera.validate(f"cameras[{i}]")
        self.policy.validate("policy")
        self.control.validate("control")
        check(self.control.action_frame != "camera" or bool(self.cameras), "control.action_frame",
               "a camera for action_frame: camera (the first camera's frame)", self.control.action_frame)
        check(0 <= self.meshcat.port <= 65535, "meshcat.port", "0..65535", self.meshcat.port)
        check(self.meshcat.publish_period > 0, "meshcat.publish_period", "> 0 s", self.meshcat.publish_period)
        check(5e-4 <= self.plant.time_step <= 5e-3, "plant.time_step", "0.0005..0.005 s (discrete SAP)",
               self.plant.time_step)
        check(self.plant.discrete_contact_approximation in ("sap", "lagged", "similar"),
               "plant.discrete_contact_approximation", "sap | lagged | similar (TAMSI diverges with PD actuators)",
               self.plant.discrete_contact_approximation)
        check(0 <= self.seed < 2**32, "seed", "0 <= seed < 2^32", self.seed)
        check(self.duration > 0, "duration", "> 0 s", self.duration)
        self._check_base_followable()
        check(self.metrics_start >= 0, "metrics_start", ">= 0 s", self.metrics_start)
        return self

    def _check_base_followable(self) -> None:
        """The base may not move faster than the arm may move the tool (the IK's end-effector limits), or the
        tool could not hold still in the task frame: its peak speed over the episode, every 2 ms."""
        if self.base.disturbance.kind == "none":
            return
        v = DisturbanceProfile(self.base.disturbance, BASE_AXES, self.seed).velocities(self.duration)
        speed, turn = float(np.max(np.hypot(v[:, 0], v[:, 1]))), float(np.max(np.abs(v[:, 2])))
        limit, turn_limit = self.control.max_tool_speed, self.control.max_tool_angular_speed
        check(speed <= limit, "base.disturbance",
              f"a base the arm can follow: peak speed <= control.max_tool_speed ({limit} m/s)", round(speed, 2))
        check(turn <= turn_limit, "base.disturbance",
              f"a base the arm can follow: peak yaw rate <= control.max_tool_angular_speed ({turn_limit} rad/s)",
              round(turn, 2))


def load_scenario(path: str | Path) -> Scenario:
    return load_config(Scenario, path=path)


def replace(scenario: Scenario, **changes) -> Scenario:
    """A deep copy of `scenario` with top-level fields changed (scenarios are never mutated)."""
    return dataclasses.replace(copy.deepcopy(scenario), **changes)
