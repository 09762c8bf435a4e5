"""Wine-bottle balancing (paper, appendix B): lift a wine bottle with a hook and put its neck into
a gravity "balancing" wine holder, deep enough that holder and bottle stand on their own.

Scene (models/scenes/, dimensions in tia_drake/scene_data.py WINE): a full 750 ml bottle (1.25
kg) lying on a rest of two small cradles; the holder — a 50 mm pine board with a square hole
(38 mm) for the neck, on a foot that reaches 130 mm under the bottle, standing on four rubber
pads — free on the table, with six screws at the foot's edges that stop it sliding (not
tipping). Alone it stands; with the bottle in it, the pair stands only while their joint centre
of mass is over the foot, i.e. only when the neck is in deep enough: left in the hole with the
shoulder up to 25 mm from the board it stands, at 30 mm the holder tips over, and shallower the
neck no longer spans the board and slips out (tests/tasks/test_wine.py checks all three).

Physics: the bottle's glass is compliant hydroelastic (body, shoulder frustum, neck; E 1e7 Pa,
hunt-crossley dissipation 5 s/m) against the rigid hydroelastic hook cradle, rest rods and
board, so the neck's two-point bearing in the hole (it tilts 9-14 degrees nose-up, the body
hanging out) and the cradle's hold are the true shapes' contacts. The pads and screws use point
contact. Stable at the station's 2 ms SAP step.

Variation: the rest's spot (+-30 mm, +-20 mm; beside the holder's line) and heading (+-10
degrees), the holder's spot along the table (+-30 mm). Success: the neck in the hole, the holder
upright (within 2 degrees), the bottle off the table, the hook away from it, and both bottle and
holder still — for 3 s without a break (``hold_time``). Completion time: the first instant of
those 3 s.
Perturbation: the bottle is put back on its rest (wherever it was); the demonstrator, seeing it
there, lifts it again.

The demonstrator (from the bottle's, holder's and hook's visible poses only), in two looks:
(1) slide the hook's cradle under the lying bottle's balance point, between the cradles, lift it,
carry it in front of the hole with the neck pointing in; (2) look again at how the bottle
actually sits on the hook, line the neck up with the hole, push it in until the shoulder is 10
mm from the board, lower the hook away (the neck settles on the hole's edges) and draw it back.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.math import SpatialVelocity

from tia_drake.scene_data import WINE
from tia_drake.tasks.base import ObjectState, PlanBuilder, SceneView, Task, TaskScene, frame_from_axes

# task frame; the rest stands clear of where the bottle ends up in the holder
REST_XY, RACK_XY = np.array([0.12, -0.10]), np.array([-0.02, 0.17])
NECK_TIP = WINE["body_length"] + WINE["shoulder_length"] + WINE["neck_length"]  # along the bottle's axis
SHOULDER_TOP = WINE["body_length"] + WINE["shoulder_length"]
DEPTH_GAP = -0.003  # the demonstrator's aim: shoulder 3 mm into the hole (it slides ~1 cm back as the neck settles)
CRADLE_RADIUS = 0.040  # the hook's cradle (models/tools/make_tools.py hook)
HOOK_PITCH = np.radians(30.0)  # the hook's rod rises this much towards the hand (the wrist stays off the table)
_UP = np.array([0.0, 0.0, 1.0])


def _rotation_taking(a: np.ndarray, b: np.ndarray) -> RotationMatrix:
    """The smallest rotation that turns unit vector a onto unit vector b."""
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    axis, c = np.cross(a, b), float(a @ b)
    s = np.linalg.norm(axis)
    if s < 1e-9:
        return RotationMatrix()
    return RotationMatrix(AngleAxis(np.arctan2(s, c), axis / s))


def bottle_point(X_TaskBottle: RigidTransform, z: float) -> np.ndarray:
    """The point `z` along the bottle's axis from the centre of its base, in the task frame."""
    return X_TaskBottle.translation() + z * X_TaskBottle.rotation().col(2)


def cradle_centre(X_TaskHook: RigidTransform) -> np.ndarray:
    """Where a bottle's axis lies in the hook's cradle (resting in its lowest part)."""
    return X_TaskHook @ np.array([0.0, 0.0, CRADLE_RADIUS]) - (CRADLE_RADIUS - WINE["body_radius"]) * _UP


def hook_holding(u: np.ndarray, axis_point: np.ndarray) -> RigidTransform:
    """The hook (rod rising HOOK_PITCH towards the hand) whose cradle holds a bottle lying along
    horizontal `u` with its axis through `axis_point`: the inverse of ``cradle_centre``."""
    u = np.array([u[0], u[1], 0.0]) / np.linalg.norm(u[:2])
    R = frame_from_axes(np.cross(-u, _UP), _UP, np.zeros(3)).rotation() @ RotationMatrix.MakeYRotation(-HOOK_PITCH)
    centre = axis_point + (CRADLE_RADIUS - WINE["body_radius"]) * _UP
    return RigidTransform(R, centre - CRADLE_RADIUS * R.col(2))


class WineBalance(Task):
    name = "wine"
    tool = "hook"
    paper = {"success": "8/10", "completion_time_s": 30.9, "human_demo_s_per_episode": 14.9}
    duration = 22.0
    hold_time = 3.0
    depth_gap = DEPTH_GAP  # the demonstrator's aim for the shoulder's distance from the board (m)

    def sample(self, seed: int) -> dict:
        rng = np.random.default_rng([seed, 505])
        return {"rest_xy": (REST_XY + rng.uniform(-1, 1, 2) * [0.03, 0.02]).tolist(),
                "rest_yaw": float(np.radians(rng.uniform(-10.0, 10.0))),
                "rack_xy": (RACK_XY + [rng.uniform(-0.03, 0.03), 0.0]).tolist()}

    def start_pose(self, episode: dict) -> RigidTransform:
        return hook_holding(np.array([0.0, 1.0, 0.0]), np.array([-0.08, -0.10, 0.20]))

    def _X_TaskRest(self, episode: dict) -> RigidTransform:
        return RigidTransform(RotationMatrix.MakeZRotation(episode["rest_yaw"]), [*episode["rest_xy"], 0.0])

    def add_scene(self, plant, parser, X_WTask, episode) -> TaskScene:
        welded = {"bottle_rest": self._X_TaskRest(episode), "wine_screws": RigidTransform([*episode["rack_xy"], 0.0])}
        instances, bodies = [], {}
        for name, X_TaskModel in welded.items():
            (instance,) = parser.AddModels(url=f"package://tia_drake/scenes/{name}.sdf")
            plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(name, instance), X_WTask @ X_TaskModel)
            instances.append(instance)
        for key, name in (("bottle", "wine_bottle"), ("rack", "wine_rack")):
            (instance,) = parser.AddModels(url=f"package://tia_drake/scenes/{name}.sdf")
            bodies[key] = plant.GetBodyByName(name, instance)
            instances.append(instance)
        bodies["hook"] = plant.GetBodyByName(self.tool)
        return TaskScene(bodies=bodies, instances=instances)

    def _X_TaskBottleOnRest(self, episode: dict) -> RigidTransform:
        # lying along the rest's +y, neck forward, the balance point over the rest's origin
        R = RotationMatrix.MakeZRotation(episode["rest_yaw"]) @ RotationMatrix.MakeXRotation(-np.pi / 2)
        p_com = np.array([*episode["rest_xy"], WINE["rest_axis_height"] + 5e-4])
        return RigidTransform(R, p_com - WINE["com_z"] * R.col(2))

    def set_default_state(self, plant, scene, X_WTask, episode) -> None:
        plant.SetDefaultFloatingBaseBodyPose(scene.bodies["bottle"], X_WTask @ self._X_TaskBottleOnRest(episode))
        plant.SetDefaultFloatingBaseBodyPose(scene.bodies["rack"], X_WTask @ RigidTransform([*episode["rack_xy"], 0.0]))

    def perturb(self, plant, plant_context, scene, X_WTask, rng) -> dict:
        X_TaskRest = X_WTask.inverse() @ plant.EvalBodyPoseInWorld(plant_context, plant.GetBodyByName("bottle_rest"))
        x = X_TaskRest.rotation().col(0)
        episode = {"rest_xy": X_TaskRest.translation()[:2].tolist(), "rest_yaw": float(np.arctan2(x[1], x[0]))}
        plant.SetFreeBodyPose(plant_context, scene.bodies["bottle"], X_WTask @ self._X_TaskBottleOnRest(episode))
        plant.SetFreeBodySpatialVelocity(plant_context, scene.bodies["bottle"],
                                         SpatialVelocity(np.zeros(3), np.zeros(3)))
        return {"bottle_put_back_on_rest_at": episode["rest_xy"]}

    # ---- what a person sees ----------------------------------------------------------------
    @staticmethod
    def _in_hook(view_objects) -> bool:
        p_com = bottle_point(_pose(view_objects["bottle"]), WINE["com_z"])
        return bool(np.linalg.norm(p_com - cradle_centre(_pose(view_objects["hook"]))) < 0.03)

    @staticmethod
    def _neck_in_hole(X_TaskBottle: RigidTransform, X_TaskRack: RigidTransform) -> bool:
        p = X_TaskRack.inverse() @ bottle_point(X_TaskBottle, SHOULDER_TOP + 0.04)
        return bool(abs(p[0]) < 0.03 and abs(p[1]) < 0.06 and abs(p[2] - WINE["hole_height"]) < 0.03)

    @staticmethod
    def _lying(X_TaskBottle: RigidTransform) -> bool:
        return bool(abs(X_TaskBottle.rotation().col(2)[2]) < 0.3 and X_TaskBottle.translation()[2] < 0.12)

    # ---- demonstrator ----------------------------------------------------------------------
    def demonstrate(self, views: list[SceneView], X_TaskTool, rng, speed: float = 1.0):
        view = views[-1]
        plan = PlanBuilder(view.time, X_TaskTool)
        X_B, X_R = view.objects["bottle"], view.objects["rack"]
        T = lambda seconds: seconds * rng.uniform(0.9, 1.1) / speed  # noqa: E731
        if self._in_hook(view.objects):
            return self._insert(plan, view, X_TaskTool, rng, T)
        if self._neck_in_hole(X_B, X_R) or not self._lying(X_B):
            return plan.hold(0.1).build()  # done (or the bottle is somewhere a hook cannot take it): stay
        moving = len(views) >= 2 and np.linalg.norm(X_B.translation() - views[-2].position("bottle")) > 0.003
        if moving:
            return None  # settling: wait for the next look
        return self._lift(plan, X_B, X_R, rng, T)

    def _hook_under(self, X_TaskBottle: RigidTransform, below: float) -> RigidTransform:
        """The hook's cradle along the bottle's axis under its balance point, `below` m under the glass."""
        return hook_holding(X_TaskBottle.rotation().col(2), bottle_point(X_TaskBottle, WINE["com_z"]) - below * _UP)

    def _aligned(self, X_TaskBottle, X_TaskRack, tip_before_face: float) -> RigidTransform:
        """The bottle turned (least) so its axis runs along the hole's, its neck tip `tip_before_face`
        m in front of the board's near face (negative: through it)."""
        axis = X_TaskRack.rotation().col(1)
        R = _rotation_taking(X_TaskBottle.rotation().col(2), axis) @ X_TaskBottle.rotation()
        hole = X_TaskRack @ np.array([0.0, -WINE["board"][1] / 2, WINE["hole_height"]])
        return RigidTransform(R, hole - (tip_before_face + NECK_TIP) * axis)

    def _lift(self, plan: PlanBuilder, X_B, X_R, rng, T):
        j = lambda s: rng.uniform(-s, s, 3) * [1, 1, 0.3]  # noqa: E731 — a person's small misses
        under = self._hook_under(X_B, 0.025)
        approach = RigidTransform(under.rotation(), under.translation() + 0.12 * under.rotation().col(0) + j(0.004))
        plan.to(approach, T(1.8))  # down beside the bottle, the cradle low
        plan.to(RigidTransform(under.rotation(), under.translation() + j(0.004)), T(1.0))  # in under it
        lifted = self._hook_under(X_B, -0.10)
        plan.to(lifted, T(1.3))  # lift it off the rest
        # carry: the bottle as it should sit in the cradle, turned and moved in front of the hole
        X_HookBottle = under.inverse() @ RigidTransform(X_B.rotation(), X_B.translation() - 0.025 * _UP)
        target = self._aligned(lifted @ X_HookBottle, X_R, 0.03)
        plan.to(target @ X_HookBottle.inverse(), T(2.0))
        plan.hold(T(0.3))
        return plan.build()

    def _insert(self, plan: PlanBuilder, view: SceneView, X_TaskTool, rng, T):
        X_B, X_R, X_H = view.objects["bottle"], view.objects["rack"], view.objects["hook"]
        X_HookBottle = X_H.inverse() @ X_B  # how the bottle really sits on the hook
        lag = X_H.inverse() @ X_TaskTool  # where the hand is asked to be vs where the hook is seen
        hook_for = lambda X_TaskBottle: X_TaskBottle @ X_HookBottle.inverse() @ lag  # noqa: E731
        gap = self.depth_gap + rng.uniform(-0.003, 0.003)
        plan.to(hook_for(self._aligned(X_B, X_R, 0.02)), T(0.9))  # lined up, the tip just outside
        inserted = hook_for(self._aligned(X_B, X_R, -(NECK_TIP - SHOULDER_TOP - gap)))
        plan.to(inserted, T(1.6))  # push the neck in
        plan.hold(T(0.3))
        low = RigidTransform(inserted.rotation(), inserted.translation() - 0.07 * _UP)
        plan.to(low, T(1.0))  # lower the hook away: the neck settles on the hole's edges
        # back towards the hand until the low far rim is out from under the glass, then up
        back = low.translation() + 0.08 * _horizontal(low.rotation().col(0))
        plan.to(RigidTransform(low.rotation(), back), T(0.8))
        plan.to(RigidTransform(low.rotation(), back + 0.12 * _UP), T(0.9))
        plan.hold(T(0.2))
        return plan.build()

    def needs_replan(self, planned_on: SceneView, now: SceneView, plan_done: bool = False) -> bool:
        # look again when the hand stops: the bottle on the hook (insert it), or still on the rest (lift again)
        if not plan_done:
            return False
        X_B = now.objects["bottle"]
        return self._in_hook(now.objects) or (self._lying(X_B) and not self._neck_in_hole(X_B, now.objects["rack"]))

    # ---- referee ---------------------------------------------------------------------------
    def _state(self, objects: dict[str, ObjectState]) -> dict:
        X_B, X_R = objects["bottle"].X_TaskObject, objects["rack"].X_TaskObject
        p_com = bottle_point(X_B, WINE["com_z"])
        return {"neck_in_hole": self._neck_in_hole(X_B, X_R),
                "rack_tilt_deg": float(np.degrees(np.arccos(np.clip(X_R.rotation().col(2)[2], -1, 1)))),
                "bottle_com_height": float(p_com[2]),
                "hook_distance": float(np.linalg.norm(p_com - cradle_centre(objects["hook"].X_TaskObject))),
                "speed": float(max(np.linalg.norm(objects[k].v) for k in ("bottle", "rack"))),
                "turn_rate": float(max(np.linalg.norm(objects[k].w) for k in ("bottle", "rack"))),
                "shoulder_gap": float(-(X_R.inverse() @ bottle_point(X_B, SHOULDER_TOP))[1] - WINE["board"][1] / 2)}

    def succeeded(self, objects) -> bool:
        s = self._state(objects)
        return (s["neck_in_hole"] and s["rack_tilt_deg"] < 2.0 and s["bottle_com_height"] > 0.06
                and s["hook_distance"] > 0.07 and s["speed"] < 0.01 and s["turn_rate"] < 0.1)

    def metrics(self, objects) -> dict:
        return {k: (v if isinstance(v, bool) else round(v, 4)) for k, v in self._state(objects).items()}


def _pose(X) -> RigidTransform:
    return X.X_TaskObject if isinstance(X, ObjectState) else X


def _horizontal(v: np.ndarray) -> np.ndarray:
    v = np.array([v[0], v[1], 0.0])
    return v / np.linalg.norm(v)

