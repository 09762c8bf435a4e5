"""Pan flipping (paper, appendix B): flip an egg, a burger bun or a meat patty over in a pan.

The pan is the tool (models/tools/pan_*: large, medium, small, tiny and square, each with its
own X_ToolEef); the food lies in it at a seeded spot and heading. One mechanism serves the three
foods; only the food's data differ (tia_drake/scene_data.py FOODS: shape, mass, friction).

Physics: the food is compliant hydroelastic (a thin disc with a yolk bump, a convex dome, a
firm disc) and the pan's shell a rigid hydroelastic mesh with a curved lip, so contact sees the
true lip — point contact would see the pan's convex hull, a lid. The foods are soft (3e4-1e5
Pa): light food on a stiffer field sticks to an accelerating pan at the station's 2 ms SAP step
(see make_scenes.py). The flick lasts 0.2 s, so the flip scenarios send actions every 20 ms
(diagrams/flip_*: 10 Hz linear interpolation flattened the pull to a third of its speed).

How a person flips (and the demonstrator, from the food's and pan's visible poses only): one
flick, ``FlipMotion`` as overlapping minimum-jerk channels (``LayeredMotion``): pull the pan
back towards oneself, so the food slides into the far lip; while it does, lift and tip the far
side up about the hand, so the lip throws the food's leading edge up and over; go on back under
the flying food and bring the pan level and down to catch it. The rotation comes from the lip's
push on the edge (about 10 rad/s), not from spinning the pan.

Success: the food's up axis points down (turned over, cos < -0.7), it lies in the pan (within
the rim, on the floor) and has settled. Completion time: the first instant all of that holds.
Perturbation: the food is put back the right way up (the paper's "egg put back"); the
demonstrator, seeing it unflipped and settled, flips again.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from tia_drake import scene_data
from tia_drake.tasks.base import (
    LayeredMotion,
    ObjectState,
    PlanBuilder,
    SceneView,
    Step,
    Task,
    TaskScene,
    frame_from_axes,
)
from tia_drake.tools import tool_part_vertices

PANS = ("pan_large", "pan_medium", "pan_small", "pan_tiny", "pan_square")
PAN_CENTRE = np.array([0.12, 0.0, 0.25])  # start: the pan level here (task frame)
_HANDLE = np.array([-1.0, -1.0, 0.0]) / np.sqrt(2.0)  # the pan's +x (to its grip) in the task frame: back, right


@dataclass(frozen=True)
class Food:
    name: str  # the scene model (models/scenes/<name>.sdf) and its body
    radius: float  # m, the footprint
    height: float  # m
    paper: dict


FOODS = {key: Food(model, scene_data.FOODS[model]["radius"], scene_data.food_height(model), {"success": success})
         for key, model, success in (("egg", "egg", "12/12"), ("bun", "burger_bun", "9/12"),
                                     ("patty", "patty", "10/12"))}


@dataclass(frozen=True)
class FlipMotion:
    """The demonstrator's flip, in the pan's own frame at the start (x towards the handle, z up),
    as overlapping minimum-jerk channels (times from the start of the flick, s; tilt > 0: far side up)."""

    back: float = 0.12  # m, the pan pulled back towards the handle: the food slides into the far lip ...
    back_time: float = 0.25
    up: float = 0.06  # m, ... and lifted while it does, throwing the food ...
    up_start: float = 0.12
    up_time: float = 0.18
    tilt_deg: float = 30.0  # ... and tipped far side up about the hand, so the lip launches the far edge
    tilt_start: float = 0.12
    tilt_time: float = 0.18
    follow: float = 0.34  # m, then the pan goes on back under the flying food ...
    catch_start: float = 0.30
    catch_time: float = 0.35  # ... comes level and down again to catch it ...
    drop: float = 0.0  # m, ... this far below where it started (a longer fall turns the food further)
    rest_time: float = 1.0


@functools.cache
def pan_rim_radius(tool: str) -> float:
    """The largest horizontal distance of the pan's shell from its centre (square: the half side)."""
    parts = ("floor", "wall0") if tool == "pan_square" else ("body",)
    v = np.vstack([tool_part_vertices(tool, p) for p in parts])
    return float(np.abs(v[:, 0]).max() if tool == "pan_square" else np.linalg.norm(v[:, :2], axis=1).max())


@functools.cache
def pan_grip(tool: str) -> np.ndarray:
    """Where the hand holds the pan (the handle's end), in the pan frame: the wrist tilts the pan about it."""
    v = tool_part_vertices(tool, "handle")
    return np.array([v[:, 0].max(), 0.0, v[:, 2].mean()])


class PanFlip(Task):
    tools = PANS
    duration = 5.0
    frame_rate_hz = 30.0  # the flick: at 10 Hz the pan moves up to 19 cm and turns up to 25 degrees between frames

    def __init__(self, food: str, tool: str = "pan_large", motion: FlipMotion = FlipMotion()):
        self.food = FOODS[food]
        self.name = f"flip_{food}"
        self.tool = tool
        self.motion = motion
        self.paper = {**self.food.paper, "completion_time_s": None, "human_demo_s_per_episode": 1.3}

    def sample(self, seed: int) -> dict:
        rng = np.random.default_rng([seed, 404])
        spot = 0.25 * (pan_rim_radius(self.tool) - self.food.radius)
        d, a = max(spot, 0.0) * np.sqrt(rng.uniform()), rng.uniform(0, 2 * np.pi)
        return {"food_xy_in_pan": [d * np.cos(a), d * np.sin(a)], "food_yaw": float(rng.uniform(-np.pi, np.pi))}

    def start_pose(self, episode: dict) -> RigidTransform:
        return frame_from_axes(_HANDLE, np.array([0.0, 0.0, 1.0]), PAN_CENTRE)

    def add_scene(self, plant, parser, X_WTask, episode) -> TaskScene:
        (instance,) = parser.AddModels(url=f"package://tia_drake/scenes/{self.food.name}.sdf")
        return TaskScene(bodies={"food": plant.GetBodyByName(self.food.name, instance),
                                 "pan": plant.GetBodyByName(self.tool)}, instances=[instance])

    def set_default_state(self, plant, scene, X_WTask, episode) -> None:
        X_PanFood = RigidTransform(RotationMatrix.MakeZRotation(episode["food_yaw"]),
                                   [*episode["food_xy_in_pan"], 0.0005])
        plant.SetDefaultFloatingBaseBodyPose(scene.bodies["food"], X_WTask @ self.start_pose(episode) @ X_PanFood)

    def perturb(self, plant, plant_context, scene, X_WTask, rng) -> dict:
        X_WPan = plant.EvalBodyPoseInWorld(plant_context, scene.bodies["pan"])
        level = RigidTransform(RotationMatrix.MakeZRotation(float(rng.uniform(-np.pi, np.pi))),
                               [*(rng.uniform(-1, 1, 2) * 0.01), 0.03])
        X_WPanLevel = RigidTransform(frame_from_axes(X_WPan.rotation().col(0), [0, 0, 1], [0, 0, 0]).rotation(),
                                     X_WPan.translation())
        plant.SetFreeBodyPose(plant_context, scene.bodies["food"], X_WPanLevel @ level)
        plant.SetFreeBodySpatialVelocity(plant_context, scene.bodies["food"], plant.EvalBodySpatialVelocityInWorld(
            plant_context, scene.bodies["pan"]))
        return {"food_put_back_in_pan_at": level.translation().tolist()}

    # ---- demonstrator ----------------------------------------------------------------------
    @staticmethod
    def _up(X: RigidTransform) -> float:
        return float(X.rotation().col(2)[2])

    def demonstrate(self, views: list[SceneView], X_TaskTool, rng, speed: float = 1.0):
        view = views[-1]
        plan = PlanBuilder(view.time, X_TaskTool)
        moving = len(views) >= 2 and np.linalg.norm(view.position("food") - views[-2].position("food")) > 0.004
        if self._up(view.objects["food"]) < 0.0 or moving:
            return None if moving else plan.hold(0.1).build()  # flipped already, or still settling: wait
        m = self.motion
        T = lambda seconds: seconds * rng.uniform(0.95, 1.05) / speed  # noqa: E731 — a person's small variation
        j = lambda s: rng.uniform(-s, s)  # noqa: E731
        X0 = frame_from_axes(X_TaskTool.rotation().col(0), np.array([0.0, 0.0, 1.0]), X_TaskTool.translation())
        home = X0.inverse() @ PAN_CENTRE  # after a flip the pan is a third of a metre back: return first
        ready = T(0.8) if np.linalg.norm(home) > 0.01 else 0.0
        t0 = view.time + ready + T(0.3)  # level, the food at rest
        tilt = np.radians(m.tilt_deg + j(1.0))
        up = m.up + j(0.003)
        catch = t0 + T(m.catch_start)
        channels = {"x": [Step(t0, T(m.back_time), m.back + j(0.005)), Step(catch, T(m.catch_time), m.follow)],
                    "z": [Step(t0 + T(m.up_start), T(m.up_time), up), Step(catch, T(m.catch_time), -up - m.drop)],
                    "tilt": [Step(t0 + T(m.tilt_start), T(m.tilt_time), tilt), Step(catch, T(m.catch_time), -tilt)]}
        channels["y"] = [Step(catch + T(m.catch_time), T(m.rest_time), 0.0)]  # held while the food settles
        if ready:
            for axis, d in zip("xyz", home):
                channels[axis].insert(0, Step(view.time, ready, float(d)))
        return LayeredMotion(X0, channels, pivot=pan_grip(self.tool))  # (the pan is level between flips)

    def needs_replan(self, planned_on: SceneView, now: SceneView, plan_done: bool = False) -> bool:
        return plan_done and self._up(now.objects["food"]) > 0.0  # not turned over yet: again

    # ---- referee ---------------------------------------------------------------------------
    def _state(self, objects: dict[str, ObjectState]) -> dict:
        X_PanFood = objects["pan"].X_TaskObject.InvertAndCompose(objects["food"].X_TaskObject)
        p = X_PanFood.translation()
        up = float((objects["pan"].X_TaskObject.rotation().col(2)) @ objects["food"].X_TaskObject.rotation().col(2))
        speed = float(np.linalg.norm(objects["food"].v - objects["pan"].v))
        return {"food_up_cos": up, "food_radius_in_pan": float(np.linalg.norm(p[:2])),
                "food_height_in_pan": float(p[2]), "food_speed_in_pan": speed}

    def succeeded(self, objects) -> bool:
        s = self._state(objects)
        return (s["food_up_cos"] < -0.7 and s["food_radius_in_pan"] < pan_rim_radius(self.tool)
                and -0.01 < s["food_height_in_pan"] < self.food.height + 0.02 and s["food_speed_in_pan"] < 0.05)

    def metrics(self, objects) -> dict:
        return {**{k: round(v, 4) for k, v in self._state(objects).items()}, "pan": self.tool,
                "rim_radius": round(pan_rim_radius(self.tool), 4)}
