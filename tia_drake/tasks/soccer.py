"""Soccer-ball kicking (paper, appendix B): intercept a rolling ball and kick it past the players into the goal.

Scene (models/scenes/soccer_*.sdf): a pitch on the table, a goal 380 mm beyond the task origin
(260 mm wide, net walls that keep the ball in), two players welded in a row 200 mm out, and a
30 mm toy ball (45 g) — all point contact on primitives, which is exact for spheres, boxes and
cylinders and keeps the 2 ms step fast.

Variation: the ball enters from the robot's left at a seeded x offset and velocity (it is
given the matching rolling spin, so it does not skid), and the players' row shifts sideways.
Success: the ball's centre crosses the goal line between the posts. Completion time: that
instant. Perturbation: a second push of the ball (a person nudges it) at the perturbation time.

The demonstrator watches the ball for two frames (0.1 s) to see where it rolls, picks the
point on its path from which a straight kick goes through the gap between the players to the
goal's centre, and swings the club face through that point when the ball arrives there,
turning the face so that the ball's sideways roll plus the kick add up to the aimed direction.
"""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialVelocity

from tia_drake.tasks.base import ObjectState, PlanBuilder, SceneView, Task, TaskScene, frame_from_axes

BALL_RADIUS = 0.03
GOAL_X, GOAL_HALF_WIDTH, GOAL_HEIGHT = 0.38, 0.13, 0.10  # goal line x, half mouth width, height (task frame)
PLAYER_ROW_X, PLAYER_HALF_GAP = 0.20, 0.08  # players stand at y_row +- half gap
SOLE_HEIGHT = 0.005  # the club's sole above the table while swinging
KICK_SPEED = 0.85  # club face speed through the ball (m/s)
SWING_HALF = 0.10  # the swing starts and ends this far from the contact point (m)
_UP = np.array([0.0, 0.0, 1.0])


def _set_ball_rolling(plant, plant_context, ball, X_WTask: RigidTransform, v_xy: np.ndarray) -> None:
    """Sets the ball rolling without slipping at task-frame velocity `v_xy`: w = z x v / r."""
    v = np.array([v_xy[0], v_xy[1], 0.0])
    R = X_WTask.rotation()
    plant.SetFreeBodySpatialVelocity(plant_context, ball,
                                     SpatialVelocity(R @ (np.cross(_UP, v) / BALL_RADIUS), R @ v))


def _club_pose(face_normal: np.ndarray, p_face: np.ndarray) -> RigidTransform:
    """Club face normal along `face_normal` (horizontal), shaft leaning 15 degrees back from vertical."""
    n = np.array([face_normal[0], face_normal[1], 0.0]) / np.linalg.norm(face_normal[:2])
    shaft = _UP * np.cos(np.radians(15.0)) - n * np.sin(np.radians(15.0))
    return frame_from_axes(shaft, n, p_face)


class Soccer(Task):
    name = "soccer"
    tool = "golf_club"
    paper = {"success": "6/10", "completion_time_s": 2.0, "human_demo_s_per_episode": 3.9}
    duration = 4.0
    frame_rate_hz = 30.0  # the kick: at 10 Hz the club moves up to 8 cm between frames

    def sample(self, seed: int) -> dict:
        rng = np.random.default_rng([seed, 202])
        return {"ball_xy": [float(rng.uniform(-0.04, 0.02)), 0.45],
                "ball_velocity": [float(rng.uniform(-0.02, 0.02)), float(rng.uniform(-0.34, -0.26))],
                "player_row_y": float(rng.uniform(-0.05, 0.05))}

    def start_pose(self, episode: dict) -> RigidTransform:
        return _club_pose(np.array([1.0, 0.0]), np.array([-0.20, 0.0, 0.05]))

    def add_scene(self, plant, parser, X_WTask, episode) -> TaskScene:
        (goal,) = parser.AddModels(url="package://tia_drake/scenes/soccer_goal.sdf")
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("soccer_goal", goal), X_WTask)
        bodies = {"goal": plant.GetBodyByName("soccer_goal", goal)}
        instances = [goal]
        for k, side in enumerate((-1.0, 1.0)):
            (player,) = parser.AddModels(url="package://tia_drake/scenes/soccer_player.sdf")
            plant.RenameModelInstance(player, f"soccer_player{k}")
            X_TaskPlayer = RigidTransform([PLAYER_ROW_X, episode["player_row_y"] + side * PLAYER_HALF_GAP, 0.0])
            plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("soccer_player", player), X_WTask @ X_TaskPlayer)
            bodies[f"player{k}"] = plant.GetBodyByName("soccer_player", player)
            instances.append(player)
        (ball,) = parser.AddModels(url="package://tia_drake/scenes/soccer_ball.sdf")
        bodies["ball"] = plant.GetBodyByName("soccer_ball", ball)
        return TaskScene(bodies=bodies, instances=instances + [ball])

    def set_default_state(self, plant, scene, X_WTask, episode) -> None:
        x, y = episode["ball_xy"]
        plant.SetDefaultFloatingBaseBodyPose(scene.bodies["ball"], X_WTask @ RigidTransform([x, y, BALL_RADIUS]))

    def set_initial_state(self, plant, plant_context, scene, X_WTask, episode) -> None:
        _set_ball_rolling(plant, plant_context, scene.bodies["ball"], X_WTask, np.array(episode["ball_velocity"]))

    def perturb(self, plant, plant_context, scene, X_WTask, rng) -> dict:
        ball = scene.bodies["ball"]
        V = plant.EvalBodySpatialVelocityInWorld(plant_context, ball)
        R_TaskW = X_WTask.rotation().inverse()
        dv = np.array([rng.uniform(-0.05, 0.05), rng.uniform(-0.08, 0.0)])
        _set_ball_rolling(plant, plant_context, ball, X_WTask, (R_TaskW @ V.translational())[:2] + dv)
        return {"ball_velocity_change": dv.tolist()}

    # ---- demonstrator ----------------------------------------------------------------------
    def demonstrate(self, views: list[SceneView], X_TaskTool, rng, speed: float = 1.0):
        a, b = views[0], views[-1]
        if b.time - a.time < 0.09:
            return None  # a person watches the ball for a moment to see where it rolls
        p = b.position("ball")[:2]
        v = (p - a.position("ball")[:2]) / (b.time - a.time)
        gap = 0.5 * (b.position("player0")[:2] + b.position("player1")[:2])
        goal = b.position("goal")[:2] + [GOAL_X, 0.0]
        u = (goal - gap) / np.linalg.norm(goal - gap)
        u = u + rng.normal(0.0, 0.01, 2)  # a person's aim is not perfect
        u /= np.linalg.norm(u)
        # Where the ball's path meets the aiming line through the gap: p + v s = gap + u l.
        s, _ = np.linalg.solve(np.column_stack([v, -u]), gap - p)
        T = 2.0 * SWING_HALF * 1.875 / KICK_SPEED  # min-jerk peak speed 1.875 d / T at mid-swing
        earliest = 0.6 / speed + T / 2
        if s < earliest:
            s = earliest
        p_hit = p + v * s
        t_hit = b.time + s
        # Face normal: the kick plus the ball's sideways roll should leave along u.
        n = u.copy()
        for _ in range(5):
            tangential = v - np.dot(v, n) * n
            n = KICK_SPEED * u - tangential
            n /= np.linalg.norm(n)
        contact = np.array([*(p_hit - BALL_RADIUS * n), SOLE_HEIGHT])
        n3 = np.array([*n, 0.0])
        plan = PlanBuilder(b.time, X_TaskTool)
        swing_start = t_hit - T / 2
        plan.to(_club_pose(n, contact - SWING_HALF * n3 + [0, 0, 0.03]), (swing_start - b.time) * 0.6)
        plan.to(_club_pose(n, contact - SWING_HALF * n3), swing_start - plan.time)
        plan.to(_club_pose(n, contact + SWING_HALF * n3), T)
        plan.hold(0.2)
        plan.to(_club_pose(n, contact + SWING_HALF * n3 + [0, 0, 0.06]), 0.6 / speed)
        return plan.build()

    def replan_objects(self, view):
        return ["ball"]

    def needs_replan(self, planned_on: SceneView, now: SceneView, plan_done: bool = False) -> bool:
        return False  # the swing is committed once planned; a late nudge is the robustness test

    # ---- referee ---------------------------------------------------------------------------
    def succeeded(self, objects: dict[str, ObjectState]) -> bool:
        goal = objects["goal"].X_TaskObject.translation()
        p = objects["ball"].X_TaskObject.translation() - goal
        return bool(p[0] > GOAL_X and abs(p[1]) < GOAL_HALF_WIDTH and p[2] < GOAL_HEIGHT)

    def metrics(self, objects) -> dict:
        p = objects["ball"].X_TaskObject.translation()
        return {"ball_final_xy": p[:2].tolist(), "ball_speed": float(np.linalg.norm(objects["ball"].v))}
