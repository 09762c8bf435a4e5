"""Nail hammering (paper, appendix B): locate the nail, draw the hammer back, strike the head.

Scene (models/scenes/nail_board.sdf): a 240 x 240 x 40 mm board welded on the task frame and a
nail whose head (15.5 mm across) stands 30 mm proud. The nail rides on ``nail_x`` / ``nail_y``
(heavily damped slides that place it on the board) and ``nail_drive``, a prismatic joint with
1000 N·s/m damping: it resists insertion (a blow drives it about a third of the
way) and creeps under 0.2 mm/s under its own weight (a fifth of that damping lets it sink). Point contact
between the hammer's cylinder face and the head's cylinder is stable at the 2 ms SAP step.

Variation: the nail's position over the board (±60 mm each way). Success: the nail driven at
least 22 mm (head within 8 mm of the board). Completion time: the first instant that holds.
Perturbation: the nail jumps to another spot on the board (at least 40 mm away), as when the
paper's experimenter moved it mid-episode; the demonstrator re-plans on seeing it move.
"""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from tia_drake.tasks.base import ObjectState, PlanBuilder, SceneView, Task, TaskScene, frame_from_axes

BOARD = (0.24, 0.24, 0.04)
PROTRUSION = 0.030  # head top above the board at the start (m); matches models/scenes/make_scenes.py
DRIVE_DEPTH = 0.022  # success: driven at least this far (m)
NAIL_RANGE = 0.06  # nail x, y on the board drawn from [-range, range] (m)
_GRIP = 0.28  # hammer grip along the tool x axis (tools/hammer/tool.yaml)
_HANDLE = np.array([-1.0, 1.0, 0.0]) / np.sqrt(2.0)  # the handle points back and to the left (task frame)


class Hammer(Task):
    name = "hammer"
    tool = "hammer"
    paper = {"success": "13/13", "completion_time_s": 11.0, "human_demo_s_per_episode": 4.5}
    duration = 8.0

    def sample(self, seed: int) -> dict:
        rng = np.random.default_rng([seed, 101])
        return {"nail_xy": rng.uniform(-NAIL_RANGE, NAIL_RANGE, 2).tolist()}

    def start_pose(self, episode: dict) -> RigidTransform:
        return self._face_down(np.array([-0.06, 0.0]), 0.22)

    def add_scene(self, plant, parser, X_WTask, episode) -> TaskScene:
        (instance,) = parser.AddModels(url="package://tia_drake/scenes/nail_board.sdf")
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("board", instance), X_WTask)
        return TaskScene(bodies={"nail": plant.GetBodyByName("nail", instance),
                                 "board": plant.GetBodyByName("board", instance)},
                         joints={k: plant.GetJointByName(f"nail_{k}", instance) for k in ("x", "y", "drive")},
                         instances=[instance],
                         # the shank passes through the board; only the head collides
                         exclude_collisions=[([plant.GetBodyByName("nail", instance)],
                                              [plant.GetBodyByName("board", instance)])])

    def set_default_state(self, plant, scene, X_WTask, episode) -> None:
        for axis, value in zip("xy", episode["nail_xy"]):
            scene.joints[axis].set_default_translation(value)

    def perturb(self, plant, plant_context, scene, X_WTask, rng) -> dict:
        old = np.array([scene.joints[a].get_translation(plant_context) for a in "xy"])
        new = old
        while np.linalg.norm(new - old) < 0.04:
            new = rng.uniform(-NAIL_RANGE, NAIL_RANGE, 2)
        for axis, value in zip("xy", new):
            scene.joints[axis].set_translation(plant_context, float(value))
        return {"nail_xy_from": old.tolist(), "nail_xy_to": new.tolist()}

    # ---- demonstrator ----------------------------------------------------------------------
    @staticmethod
    def _face_down(nail_xy: np.ndarray, height: float) -> RigidTransform:
        """Face down over `nail_xy`, the handle level, back and to the left (towards the holder's hand)."""
        return frame_from_axes(_HANDLE, np.array([0.0, 0.0, -1.0]), np.array([*nail_xy, height]))

    @staticmethod
    def _drawn_back(X_strike: RigidTransform, lift: float, angle: float) -> RigidTransform:
        """The strike pose lifted by `lift` and tipped back about the grip by `angle` (head up)."""
        X_ToolGrip = RigidTransform([_GRIP, 0.0, 0.0])
        X_TaskGrip = X_strike @ X_ToolGrip
        for sign in (1.0, -1.0):  # tip about the grip's y axis in whichever sense raises the head
            X = X_TaskGrip @ RigidTransform(RotationMatrix.MakeYRotation(sign * angle)) @ X_ToolGrip.inverse()
            if X.translation()[2] > X_strike.translation()[2]:
                break
        return RigidTransform(X.rotation(), X.translation() + [0.0, 0.0, lift])

    def demonstrate(self, views: list[SceneView], X_TaskTool, rng, speed: float = 1.0):
        view = views[-1]
        head = view.position("nail")
        board_top = view.position("board")[2] + BOARD[2]
        jitter = lambda s: rng.uniform(-s, s)  # noqa: E731 — a person's small variation
        T = lambda seconds: seconds * rng.uniform(0.9, 1.1) / speed  # noqa: E731
        strikes = 3
        plan = PlanBuilder(view.time, X_TaskTool)
        if X_TaskTool.translation()[2] < head[2] + 0.05:  # mid-strike when re-planning: lift clear first
            plan.to(RigidTransform(X_TaskTool.rotation(), X_TaskTool.translation() + [0, 0, 0.08]), T(0.35))
        for k in range(strikes):
            aim = head[:2] + [jitter(0.002), jitter(0.002)]
            # Aim through the head: each blow is meant to drive the nail a third of the way, so it aims
            # 12 mm deeper than that; the last one aims into the board, which stops the hammer.
            depth = PROTRUSION * (k + 1) / strikes + 0.012
            X_strike = self._face_down(aim, max(head[2] - depth, board_top - 0.006))
            X_back = self._drawn_back(X_strike, 0.05 + jitter(0.01), np.radians(25.0 + jitter(4.0)))
            plan.to(X_back, T(1.3) if k == 0 else T(0.45))  # locate the nail / swing back up
            plan.hold(T(0.15))
            plan.to(X_strike, T(0.35))  # a swing the arms' rated joint speeds can follow
            plan.hold(T(0.25))
        plan.to(self._drawn_back(plan.pose, 0.10, 0.0), T(0.6))
        return plan.build()

    def replan_objects(self, view):
        return ["nail"]

    def needs_replan(self, planned_on: SceneView, now: SceneView, plan_done: bool = False) -> bool:
        # Only a sideways move is news; the nail going down is the hammering itself.
        d = now.position("nail")[:2] - planned_on.position("nail")[:2]
        return bool(np.linalg.norm(d) > 0.015)

    # ---- referee ---------------------------------------------------------------------------
    def _driven(self, objects: dict[str, ObjectState]) -> float:
        board_top = objects["board"].X_TaskObject.translation()[2] + BOARD[2]
        return board_top + PROTRUSION - objects["nail"].X_TaskObject.translation()[2]

    def succeeded(self, objects) -> bool:
        return self._driven(objects) >= DRIVE_DEPTH

    def metrics(self, objects) -> dict:
        return {"nail_driven_mm": 1000.0 * self._driven(objects), "required_mm": 1000.0 * DRIVE_DEPTH}
