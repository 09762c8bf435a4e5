"""The task interface: a scene, seeded starts, a demonstrator, a success detector, a perturbation.

A task is data plus a few small functions. The shared mechanism lives here:

* ``KeyframeTrajectory`` — a human-like tool motion: minimum-jerk segments between task-frame
  tool poses ``X_TaskTool`` (position by the minimum-jerk blend, rotation by SLERP with the same
  blend), at rest at every keyframe. Strikes and kicks aim *through* the object, so the tool
  meets it at speed, as a person's does.
* ``SceneView`` — what a camera could see at one instant: the task-frame poses of the visible
  objects. Demonstrators receive only these (never joint states, masses, or velocities), so the
  same demonstrator can later drive a simulated human whose video is all the pipeline sees.
* ``Task`` — the base class; subclasses provide the scene, the sampled episode, the plan and
  the success predicate. Everything random draws from a generator seeded by the episode seed.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant

from tia_drake.frames import interpolate_pose, minimum_jerk, pose_to_vector9


@dataclass(frozen=True)
class Keyframe:
    time: float  # seconds (absolute simulation time)
    X_TaskTool: RigidTransform


class KeyframeTrajectory:
    """X_TaskTool(t) through keyframes: minimum-jerk in between, held before the first and after the last."""

    def __init__(self, keyframes: list[Keyframe]):
        if not keyframes:
            raise ValueError("a keyframe trajectory needs at least one keyframe")
        times = np.array([k.time for k in keyframes])
        if np.any(np.diff(times) <= 0):
            raise ValueError(f"keyframe times must increase strictly, got {times}")
        self.keyframes = list(keyframes)
        self._times = times

    @property
    def start_time(self) -> float:
        return float(self._times[0])

    @property
    def end_time(self) -> float:
        return float(self._times[-1])

    def value(self, t: float) -> RigidTransform:
        if t <= self._times[0]:
            return self.keyframes[0].X_TaskTool
        if t >= self._times[-1]:
            return self.keyframes[-1].X_TaskTool
        k = int(np.searchsorted(self._times, t, side="right")) - 1
        a, b = self.keyframes[k], self.keyframes[k + 1]
        s = float(minimum_jerk((t - a.time) / (b.time - a.time)))
        return interpolate_pose(a.X_TaskTool, b.X_TaskTool, s)

    def sample(self, times: np.ndarray) -> np.ndarray:
        """[N, 9] pose vectors at `times`."""
        return np.stack([pose_to_vector9(self.value(float(t))) for t in times])


@dataclass(frozen=True)
class Step:
    """One minimum-jerk change of `amount` in one channel over [start, start + duration] (s, absolute)."""

    start: float
    duration: float
    amount: float


class LayeredMotion(KeyframeTrajectory):
    """X_TaskTool(t) = X0 · offset(t): each channel of the offset (translation x, y, z in X0's frame;
    tilt about an axis through a pivot) is a sum of minimum-jerk steps with its own timing.

    Keyframe segments stop the tool at every keyframe; a flick does not stop: the tool pulls back
    while it starts to rise and tip, so channels overlap in time. Subclasses KeyframeTrajectory
    for ``sample`` and the time span (the keyframes are the motion's start and end).
    """

    def __init__(self, X0: RigidTransform, channels: dict[str, list[Step]], pivot=np.zeros(3),
                 tilt_axis=np.array([0.0, 1.0, 0.0])):
        unknown = set(channels) - {"x", "y", "z", "tilt"}
        if unknown:
            raise ValueError(f"unknown motion channels {sorted(unknown)}; expected x, y, z, tilt")
        steps = [step for c in channels.values() for step in c]
        if not steps or min(step.duration for step in steps) <= 0:
            raise ValueError("a layered motion needs steps of positive duration")
        self.X0, self.channels = X0, channels
        self._pivot, self._axis = np.asarray(pivot, float), np.asarray(tilt_axis, float)
        t0, t1 = min(s.start for s in steps), max(s.start + s.duration for s in steps)
        super().__init__([Keyframe(t0, X0), Keyframe(t1, self._pose(t1))])

    def _channel(self, name: str, t: float) -> float:
        return sum(s.amount * float(minimum_jerk(np.clip((t - s.start) / s.duration, 0.0, 1.0)))
                   for s in self.channels.get(name, []))

    def _pose(self, t: float) -> RigidTransform:
        p = np.array([self._channel(a, t) for a in "xyz"])
        X_Pivot = RigidTransform(self._pivot)
        tilt = RigidTransform(RotationMatrix(AngleAxis(self._channel("tilt", t), self._axis)))
        return self.X0 @ RigidTransform(p) @ X_Pivot @ tilt @ X_Pivot.inverse()

    def value(self, t: float) -> RigidTransform:
        return self._pose(float(np.clip(t, self.start_time, self.end_time)))


class PlanBuilder:
    """Appends keyframes one segment at a time: ``to(X, duration)`` then ``hold(duration)``."""

    def __init__(self, t0: float, X0: RigidTransform):
        self.keyframes = [Keyframe(float(t0), X0)]

    @property
    def time(self) -> float:
        return self.keyframes[-1].time

    @property
    def pose(self) -> RigidTransform:
        return self.keyframes[-1].X_TaskTool

    def to(self, X: RigidTransform, duration: float) -> "PlanBuilder":
        self.keyframes.append(Keyframe(self.time + max(float(duration), 1e-3), X))
        return self

    def hold(self, duration: float) -> "PlanBuilder":
        return self.to(self.pose, duration)

    def build(self) -> KeyframeTrajectory:
        return KeyframeTrajectory(self.keyframes)


def frame_from_axes(x: np.ndarray, z: np.ndarray, p: np.ndarray) -> RigidTransform:
    """A pose whose z axis is `z` and whose x axis is `x` made orthogonal to it (right-handed)."""
    z = np.asarray(z, float) / np.linalg.norm(z)
    x = np.asarray(x, float) - np.dot(x, z) * z
    x /= np.linalg.norm(x)
    return RigidTransform(RotationMatrix(np.column_stack([x, np.cross(z, x), z])), np.asarray(p, float))


@dataclass(frozen=True)
class SceneView:
    """What a camera could see at `time`: task-frame poses of the visible objects, by name."""

    time: float
    objects: dict[str, RigidTransform]

    def position(self, name: str) -> np.ndarray:
        return self.objects[name].translation()


@dataclass
class TaskScene:
    """Handles to what a task added to the plant."""

    bodies: dict[str, object]  # visible objects (name -> Body) reported to demonstrators and the referee
    joints: dict[str, object] = field(default_factory=dict)  # joints the task sets (initial state, perturbation)
    instances: list = field(default_factory=list)  # model instances of the scene
    exclude_collisions: list = field(default_factory=list)  # (bodies, bodies) pairs that never touch


@dataclass(frozen=True)
class ObjectState:
    """The referee's view of one object: pose and spatial velocity in the task frame."""

    X_TaskObject: RigidTransform
    v: np.ndarray  # translational velocity in the task frame (m/s)
    w: np.ndarray  # angular velocity in the task frame (rad/s)


class Task:
    """Base class. Subclasses set the class attributes and implement the marked methods."""

    name: str = ""
    tool: str = ""  # the tool the task is done with by default
    tools: tuple[str, ...] = ()  # every tool it can be done with (empty: just `tool`)
    paper: dict = {}  # the paper's numbers for this task (success, completion time, human demo time)
    duration: float = 10.0  # default episode length (s)
    hold_time: float = 0.0  # success: ``succeeded`` must hold this long without a break (s)
    # the human video's frames per second (`tia collect`'s default): a motion over in a few tenths of a second
    # (a kick, a flick) is filmed at the D415's 30 Hz, where the tracker follows it from frame to frame
    frame_rate_hz: float = 10.0

    def allowed_tools(self) -> tuple[str, ...]:
        return self.tools or (self.tool,)

    def with_tool(self, tool: str) -> "Task":
        """The task done with `tool` (a person knows the tool in their hand: the pan's size, say)."""
        if tool not in self.allowed_tools():
            raise ValueError(f"task {self.name!r} is done with {' | '.join(self.allowed_tools())}, not {tool!r}")
        if tool == self.tool:
            return self
        bound = copy.copy(self)  # tasks are data: a shallow copy with the other tool; the registry stays as it is
        bound.tool = tool
        return bound

    # ---- the episode -----------------------------------------------------------------------
    def sample(self, seed: int) -> dict:
        """Seeded initial conditions (plain numbers, saved in result.json)."""
        raise NotImplementedError

    def start_pose(self, episode: dict) -> RigidTransform:
        """X_TaskTool where the episode starts (the robot's posture is solved from it)."""
        raise NotImplementedError

    # ---- the scene -------------------------------------------------------------------------
    def add_scene(self, plant: MultibodyPlant, parser, X_WTask: RigidTransform, episode: dict) -> TaskScene:
        raise NotImplementedError

    def set_default_state(self, plant: MultibodyPlant, scene: TaskScene, X_WTask: RigidTransform,
                          episode: dict) -> None:
        """After Finalize: default positions of the scene's joints and free bodies."""

    def set_initial_state(self, plant: MultibodyPlant, plant_context, scene: TaskScene, X_WTask: RigidTransform,
                          episode: dict) -> None:
        """On a fresh context: what defaults cannot hold (initial velocities)."""

    def perturb(self, plant: MultibodyPlant, plant_context, scene: TaskScene, X_WTask: RigidTransform,
                rng: np.random.Generator) -> dict:
        """The robustness experiments' perturbation, applied mid-episode; returns what it did."""
        raise NotImplementedError(f"task {self.name} has no perturbation")

    # ---- the demonstrator ------------------------------------------------------------------
    def demonstrate(self, views: list[SceneView], X_TaskTool: RigidTransform, rng: np.random.Generator,
                    speed: float = 1.0) -> KeyframeTrajectory | None:
        """A person's tool motion from what they saw (`views`, oldest first, the last is now) and
        the tool's current pose; None to wait for another view. `speed` scales human tempo."""
        raise NotImplementedError

    def needs_replan(self, planned_on: SceneView, now: SceneView, plan_done: bool = False) -> bool:
        """A person re-plans when an object they act on moved (the perturbation; default: by 15 mm).
        `plan_done`: the current plan has been played to its end."""
        return any(np.linalg.norm(now.position(k) - planned_on.position(k)) > 0.015
                   for k in self.replan_objects(planned_on) if k in now.objects)

    def replan_objects(self, view: SceneView) -> list[str]:
        return list(view.objects)

    # ---- the referee -----------------------------------------------------------------------
    def succeeded(self, objects: dict[str, ObjectState]) -> bool:
        """The paper's success condition on the true object states (the referee may read the simulator)."""
        raise NotImplementedError

    def metrics(self, objects: dict[str, ObjectState]) -> dict:
        """Task-specific numbers for result.json at the end of the episode."""
        return {}
