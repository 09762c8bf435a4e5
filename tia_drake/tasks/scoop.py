"""Meatball scooping (paper, appendix B): scoop a meatball out of a pan and drop it into a bowl.

Scene (models/scenes/): a wide pan (260 mm, 30 mm walls) and a serving bowl (140 mm, 50 mm
walls), both a bottom disc plus a ring of wall boxes, rigid hydroelastic; a compliant
hydroelastic meatball (38 mm across, 32 mm high, 30 g); the spoon's shallow bowl is a rigid hydroelastic
mesh (models/tools/spoon). Hydroelastic contact sees the spoon's true concave bowl — point
contact would see its convex hull and the meatball would ride on an invisible lid
(Drake gives point contact a mesh's convex hull). The spoon's own contact with the pan is rigid–rigid, which falls back
to point contact on the spoon's hull: harmless, because the demonstrator keeps the spoon 3 mm
off the pan floor.

Variation: the meatball's spot in the pan (up to 45 mm from its centre, any direction).
Success: every meatball inside the bowl (within its wall, below its rim). Completion time: the first such instant.
Perturbation: a new meatball is thrown into the pan (it waits on a saucer at the side of the
table until then); the demonstrator, seeing a meatball in the pan, scoops again.

The demonstrator pushes the spoon along the pan floor from the pan's centre outwards, opening
towards the meatball and tipped 8 degrees down so that its lip skims the floor and slides under
the meatball (trapped against the wall if it rolls away); turns the spoon up about the lip, so
the meatball rolls into the bowl of the spoon; lifts; carries it over the bowl; tips it out.
"""

from __future__ import annotations

import functools

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from tia_drake.tasks.base import ObjectState, PlanBuilder, SceneView, Task, TaskScene, frame_from_axes
from tia_drake.tools import tool_part_vertices

PAN_XY, PAN_RADIUS, PAN_FLOOR = np.array([0.0, -0.09]), 0.13, 0.006
BOWL_XY, BOWL_RADIUS, BOWL_WALL = np.array([0.02, 0.17]), 0.07, 0.05
SAUCER_XY = np.array([-0.28, 0.32])
MEATBALL_RADIUS, MEATBALL_HEIGHT = 0.019, 0.016  # half-axes of the (slightly flat) meatball
SPOON_RADIUS = 0.04  # the spoon bowl's radius (tools/spoon)
SPOT_RANGE = 0.045  # meatball up to this far from the pan centre (m)
# Push headings a person's wrist (and both arms) reach comfortably: towards the robot's left, +- 40 deg.
PUSH_HEADING, PUSH_CONE = np.radians(60.0), np.radians(40.0)
_UP = np.array([0.0, 0.0, 1.0])


def _spoon_on_floor(u: np.ndarray, tilt_deg: float, lip: np.ndarray, clearance: float) -> RigidTransform:
    """The spoon tilted `tilt_deg`, its front-most point over `lip`'s x, y along `u`, and its
    lowest point `clearance` above `lip`'s z. Worked out on the spoon bowl's own vertices."""
    R = _spoon(u, tilt_deg, np.zeros(3)).rotation().matrix()
    points = _bowl_vertices() @ R.T
    u3 = np.array([u[0], u[1], 0.0]) / np.linalg.norm(u[:2])
    front = points[np.argmax(points @ u3)]
    c_xy = lip[:2] - front[:2]  # puts the front point exactly over the lip target
    c_z = lip[2] + clearance - points[:, 2].min()
    return RigidTransform(RotationMatrix(R), np.array([*c_xy, c_z]))


@functools.cache
def _bowl_vertices() -> np.ndarray:
    return tool_part_vertices("spoon", "bowl")


def _spoon(u: np.ndarray, tilt_deg: float, c: np.ndarray, roll_deg: float = 0.0) -> RigidTransform:
    """Spoon with its opening facing horizontal `u` tilted `tilt_deg` up from it (90 = level, opening
    up, handle pointing back along -u), rim centre at `c`, then rolled about the handle by `roll_deg`."""
    u = np.array([u[0], u[1], 0.0]) / np.linalg.norm(u[:2])
    a, r = np.radians(tilt_deg), np.radians(roll_deg)
    z = np.cos(a) * u + np.sin(a) * _UP
    x = -np.sin(a) * u + np.cos(a) * _UP
    y = np.cross(z, x)
    z = np.cos(r) * z + np.sin(r) * y  # roll about the handle (x) axis
    return frame_from_axes(x, z, c)


class Scoop(Task):
    name = "scoop"
    tool = "spoon"
    paper = {"success": "10/12", "completion_time_s": 12.4, "human_demo_s_per_episode": 6.8}
    duration = 14.0

    def sample(self, seed: int) -> dict:
        rng = np.random.default_rng([seed, 303])
        d, a = SPOT_RANGE * np.sqrt(rng.uniform()), rng.uniform(0, 2 * np.pi)
        return {"meatball_xy": (PAN_XY + d * np.array([np.cos(a), np.sin(a)])).tolist()}

    def start_pose(self, episode: dict) -> RigidTransform:
        u = np.array([np.cos(PUSH_HEADING), np.sin(PUSH_HEADING)])
        return _spoon(u, 60.0, np.array([-0.04, -0.10, 0.20]))

    def add_scene(self, plant, parser, X_WTask, episode) -> TaskScene:
        bodies, instances = {}, []
        for name, xy in (("cooking_pan", PAN_XY), ("serving_bowl", BOWL_XY), ("saucer", SAUCER_XY)):
            if name == "saucer" and not episode.get("perturbation"):
                continue
            (instance,) = parser.AddModels(url=f"package://tia_drake/scenes/{name}.sdf")
            plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(name, instance),
                             X_WTask @ RigidTransform([*xy, 0.0]))
            bodies[name] = plant.GetBodyByName(name, instance)
            instances.append(instance)
        for k in range(2 if episode.get("perturbation") else 1):
            (ball,) = parser.AddModels(url="package://tia_drake/scenes/meatball.sdf")
            plant.RenameModelInstance(ball, f"meatball{k}")
            bodies[f"meatball{k}"] = plant.GetBodyByName("meatball", ball)
            instances.append(ball)
        return TaskScene(bodies=bodies, instances=instances)

    def set_default_state(self, plant, scene, X_WTask, episode) -> None:
        spots = [(episode["meatball_xy"], PAN_FLOOR), (SAUCER_XY.tolist(), 0.004)]
        for k, (xy, floor) in enumerate(spots[:len(self._meatballs(scene.bodies))]):
            plant.SetDefaultFloatingBaseBodyPose(scene.bodies[f"meatball{k}"],
                                                 X_WTask @ RigidTransform([*xy, floor + MEATBALL_HEIGHT + 1e-4]))

    def perturb(self, plant, plant_context, scene, X_WTask, rng) -> dict:
        if "meatball1" not in scene.bodies:
            raise RuntimeError("scoop perturbation: the spare meatball exists only when task_options.perturb_time >= 0")
        d, a = SPOT_RANGE * np.sqrt(rng.uniform()), rng.uniform(0, 2 * np.pi)
        xy = PAN_XY + d * np.array([np.cos(a), np.sin(a)])
        plant.SetFreeBodyPose(plant_context, scene.bodies["meatball1"], X_WTask @ RigidTransform([*xy, 0.08]))
        return {"meatball1_thrown_to_xy": xy.tolist()}

    @staticmethod
    def _meatballs(objects) -> list[str]:
        return sorted(k for k in objects if k.startswith("meatball"))

    @staticmethod
    def _in_pan(p: np.ndarray, pan_xy: np.ndarray) -> bool:
        return bool(np.linalg.norm(p[:2] - pan_xy) < PAN_RADIUS and p[2] < 0.05)

    # ---- demonstrator ----------------------------------------------------------------------
    def _pan_meatballs(self, view: SceneView) -> list[str]:
        pan_xy = view.position("cooking_pan")[:2]
        return [k for k in self._meatballs(view.objects) if self._in_pan(view.position(k), pan_xy)]

    def demonstrate(self, views: list[SceneView], X_TaskTool, rng, speed: float = 1.0):
        view = views[-1]
        plan = PlanBuilder(view.time, X_TaskTool)
        todo = self._pan_meatballs(view)
        if not todo:
            return plan.hold(0.1).build()  # nothing to scoop: stay
        T = lambda seconds: seconds * rng.uniform(0.9, 1.1) / speed  # noqa: E731
        ball = view.position(todo[0])
        pan_xy, bowl_xy = view.position("cooking_pan")[:2], view.position("serving_bowl")[:2]
        # Push outwards (centre to meatball) when that heading is comfortable, else the nearest one that is.
        out = ball[:2] - pan_xy
        heading = np.arctan2(out[1], out[0]) if np.linalg.norm(out) > 0.01 else PUSH_HEADING
        offset = (heading - PUSH_HEADING + np.pi) % (2 * np.pi) - np.pi
        heading = PUSH_HEADING + np.clip(offset, -PUSH_CONE, PUSH_CONE) + rng.uniform(-0.05, 0.05)
        u = np.array([np.cos(heading), np.sin(heading)])
        u3 = np.array([*u, 0.0])
        floor = view.position("cooking_pan")[2] + PAN_FLOOR
        lip_pre = np.array([*ball[:2], floor]) - u3 * (MEATBALL_RADIUS + 0.006)
        # Push all the way to the wall: a meatball that rolls ahead is trapped there and climbs on.
        b = ball[:2] - pan_xy  # |b + t u| = R - margin, t > 0: where the push meets the wall
        reach = PAN_RADIUS - 0.006
        t = -b @ u + np.sqrt((b @ u) ** 2 - b @ b + reach**2)
        lip_end = np.array([*(ball[:2] + t * u), floor])
        # The bowl tipped forward past its rim's half-angle (44 deg): the lip is its lowest point and
        # the inside rises gently behind it, a ramp the meatball rolls up.
        tilt = 40.0 + rng.uniform(-2.0, 2.0)
        plan.to(_spoon_on_floor(u, tilt, lip_pre, 0.12), T(1.8))  # over the pan, spoon ready
        plan.to(_spoon_on_floor(u, tilt, lip_pre, 0.0005), T(0.8))  # down: the lip skims the floor
        plan.to(_spoon_on_floor(u, tilt, lip_end, 0.0005), T(1.3))  # push the lip under the meatball
        for level in (60.0, 80.0):  # turn the spoon level: the meatball rolls into the middle
            plan.to(_spoon_on_floor(u, level, lip_end, 0.004), T(0.4))
        lifted = plan.pose.translation() + [0.0, 0.0, 0.10]
        over_bowl = np.array([*bowl_xy, view.position("serving_bowl")[2] + BOWL_WALL + 0.06])
        plan.to(_spoon(u, 90.0, lifted), T(0.8))  # level, lifted
        home = np.array([np.cos(PUSH_HEADING), np.sin(PUSH_HEADING)])  # turn the handle back to the comfortable heading
        plan.to(_spoon(home, 90.0, over_bowl), T(1.6))  # carry over the bowl
        plan.hold(T(0.2))
        plan.to(_spoon(home, 90.0, over_bowl - [0, 0, 0.03], roll_deg=120.0), T(0.8))  # tip it out
        plan.hold(T(0.6))
        plan.to(_spoon(home, 90.0, over_bowl + [0, 0, 0.05]), T(0.8))
        return plan.build()

    def needs_replan(self, planned_on: SceneView, now: SceneView, plan_done: bool = False) -> bool:
        # A person finishes the scoop in hand, then goes for any meatball (still or newly) in the pan.
        return plan_done and bool(self._pan_meatballs(now))

    # ---- referee ---------------------------------------------------------------------------
    def _in_bowl(self, state: ObjectState, bowl_xy: np.ndarray) -> bool:
        p = state.X_TaskObject.translation()
        # Inside the bowl: within its wall and below its rim (it cannot get out of a 50 mm deep bowl).
        return bool(np.linalg.norm(p[:2] - bowl_xy) < BOWL_RADIUS - 0.5 * MEATBALL_RADIUS and p[2] < BOWL_WALL)

    def succeeded(self, objects: dict[str, ObjectState]) -> bool:
        bowl_xy = objects["serving_bowl"].X_TaskObject.translation()[:2]
        return all(self._in_bowl(objects[k], bowl_xy) for k in self._meatballs(objects))

    def metrics(self, objects) -> dict:
        bowl_xy = objects["serving_bowl"].X_TaskObject.translation()[:2]
        balls = self._meatballs(objects)
        return {"meatballs_in_bowl": sum(self._in_bowl(objects[k], bowl_xy) for k in balls), "meatballs": len(balls),
                "meatball_xyz": {k: objects[k].X_TaskObject.translation().round(4).tolist() for k in balls},
                "meatball_speed": {k: round(float(np.linalg.norm(objects[k].v)), 4) for k in balls}}
