"""MakeStation: the deployment diagram — robot on a shaking base, tool welded, IK, cameras, masker.

::

    ActionChunkPlayer ──X_TaskTool──► FrameTransformer ──X_BaseEef──► DifferentialIK ──q──► interpolator
          ▲    ▲                          ▲ X_BaseTask (measured)                               │ [q; v]
          │    └─ masked rgb ◄─ EmbodimentMasker ◄─ CameraImage ◄─ RgbdSensor (shaking mount)   ▼
          └──── X_TaskTool (proprio) ◄─ ToolPoseInTask ◄──── body_poses ◄──── MultibodyPlant (PD actuators)
                                                                              ▲ base / camera DisturbanceSource

X_BaseTask is the measured one (TaskPoseInBase) for task-frame actions; `control.action_frame` base gives the
once-calibrated constant, camera gives TaskPoseThroughCamera (the camera's calibrated extrinsic times what it
sees), and then the policy's proprio comes through that frame too (ToolPoseInBelievedTask).
"""

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import (
    CollisionFilterDeclaration,
    Meshcat,
    MeshcatVisualizer,
    MeshcatVisualizerParams,
    Role,
)
from pydrake.math import RigidTransform
from pydrake.multibody.inverse_kinematics import (
    DifferentialInverseKinematicsIntegrator,
    DifferentialInverseKinematicsParameters,
)
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlant
from pydrake.multibody.tree import PdControllerGains
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import (
    ConstantValueSource,
    ConstantVectorSource,
    LogVectorOutput,
    StateInterpolatorWithDiscreteDerivative,
    VectorLogSink,
)

from tia_drake import MODELS_DIR
from tia_drake.disturbance import DisturbanceProfile
from tia_drake.policy.demonstrator import DemonstratorSource
from tia_drake.policy.scripted import ScriptedTrajectorySource
from tia_drake.posture import SolveStartPosture
from tia_drake.robots import RobotSpec, get_robot
from tia_drake.scenario import BASE_AXES, Scenario
from tia_drake.shaking import AddShakingChain, DriveChain, RegisterPlate, ShakingChain
from tia_drake.station_cameras import AddCameraMounts, AddCameras, CameraHandles, CameraMount
from tia_drake.systems.action_chunk_player import ActionChunkPlayer
from tia_drake.systems.diffusion_policy import DiffusionPolicySystem
from tia_drake.systems.frame_transformer import FrameTransformer
from tia_drake.systems.gravity_feedforward import GravityFeedforward
from tia_drake.systems.relative_pose import TaskPoseInBase, ToolPoseInTask
from tia_drake.systems.scene_observer import SceneObserver
from tia_drake.systems.task_monitor import TaskMonitor
from tia_drake.systems.task_pose_through_camera import TaskPoseThroughCamera
from tia_drake.systems.tool_pose_in_believed_task import ToolPoseInBelievedTask
from tia_drake.systems.tracking_error import TrackingError
from tia_drake.tasks import get_task
from tia_drake.tasks.base import Task, TaskScene
from tia_drake.tools import X_ToolEef_for, tool_model_url

_BASE_PLATE = (0.24, 0.24, 0.02)  # the robot stands on this plate, which slides on the table


@dataclass
class Station:
    """The built diagram and the handles a caller needs to run and inspect it."""

    diagram: Diagram
    plant: MultibodyPlant
    scene_graph: object
    control_plant: MultibodyPlant  # robot + tool, base welded at the origin (IK, gravity)
    robot: RobotSpec
    robot_instance: object
    tool_body: object
    base: ShakingChain
    X_WTask: RigidTransform
    X_ToolEef: RigidTransform
    player: ActionChunkPlayer
    ik: DifferentialInverseKinematicsIntegrator
    cameras: list[CameraHandles]
    tracking_log: VectorLogSink
    embodiment_labels: list[int]
    interpolator: StateInterpolatorWithDiscreteDerivative
    visualizer: MeshcatVisualizer | None = None
    task: Task | None = None
    episode: dict | None = None  # the task's seeded initial conditions
    task_scene: TaskScene | None = None
    monitor: TaskMonitor | None = None

    def SetInitialState(self, root_context) -> None:
        """Starts IK and the PD set points at the plant's arm posture (home by default).

        Call on a fresh root context before simulating: without it the set-point interpolator
        starts at q = 0 and the arm swings there.
        """
        plant_context = self.plant.GetMyContextFromRoot(root_context)
        q = self.plant.GetPositions(plant_context, self.robot_instance)
        self.ik.SetPositions(self.ik.GetMyMutableContextFromRoot(root_context), q)
        self.interpolator.set_initial_position(self.interpolator.GetMyMutableContextFromRoot(root_context), q)
        if self.task is not None:
            self.task.set_initial_state(self.plant, plant_context, self.task_scene, self.X_WTask, self.episode)

    def Perturb(self, root_context, rng) -> dict:
        """Applies the task's perturbation now (between simulator steps); returns what it did.

        Success counts from here on: the monitor's latch is cleared (an egg put back after the
        robot flipped it must be flipped again; a meatball thrown in must be served too)."""
        return ApplyPerturbation(self.task, self.plant, self.task_scene, self.X_WTask, self.monitor, root_context, rng)

    def TaskStatus(self, root_context) -> dict:
        """Success so far and its first time (the monitor's latched state)."""
        done, first = self.monitor.GetMyContextFromRoot(root_context).get_discrete_state(0).value()[:2]
        return {"success": bool(done), "completion_time_s": float(first) if done else None}


def MakeParser(plant: MultibodyPlant) -> Parser:
    """A parser that never reaches the network: no drake_models, our package registered."""
    parser = Parser(plant)
    package_map = parser.package_map()
    if package_map.Contains("drake_models"):
        package_map.Remove("drake_models")
    package_map.AddPackageXml(str(MODELS_DIR / "package.xml"))
    return parser


def AddRobotAndTool(plant: MultibodyPlant, robot: RobotSpec, tool: str, parent_frame, X_PBase: RigidTransform,
                    X_ToolEef: RigidTransform):
    """Robot welded to `parent_frame`, tool welded to its flange through X_ToolEef."""
    parser = MakeParser(plant)
    (robot_instance,) = parser.AddModels(robot.model_path())
    plant.WeldFrames(parent_frame, plant.GetFrameByName(robot.base_link, robot_instance), X_PBase)
    (tool_instance,) = parser.AddModels(url=tool_model_url(tool))
    tool_body = plant.GetBodyByName(tool, tool_instance)
    plant.WeldFrames(plant.GetFrameByName(robot.flange, robot_instance), tool_body.body_frame(), X_ToolEef.inverse())
    return robot_instance, tool_instance, tool_body


def MakeControlPlant(robot: RobotSpec, tool: str, X_ToolEef: RigidTransform) -> MultibodyPlant:
    plant = MultibodyPlant(0.0)
    AddRobotAndTool(plant, robot, tool, plant.world_frame(), RigidTransform(), X_ToolEef)
    plant.Finalize()
    return plant


def _ik_parameters(control_plant: MultibodyPlant, robot: RobotSpec, scenario: Scenario, q_nominal: np.ndarray):
    n = control_plant.num_positions()
    params = DifferentialInverseKinematicsParameters(n, control_plant.num_velocities())
    params.set_nominal_joint_position(q_nominal)  # the start posture: the 7-DoF null space is pulled there
    params.set_joint_centering_gain(robot.joint_centering_gain * np.eye(n))
    lower = control_plant.GetPositionLowerLimits()
    upper = control_plant.GetPositionUpperLimits()
    params.set_joint_position_limits((np.maximum(lower, -1e3), np.minimum(upper, 1e3)))
    v = scenario.control.joint_velocity_scale * control_plant.GetVelocityUpperLimits()
    params.set_joint_velocity_limits((-v, v))
    vmax = scenario.control.max_tool_speed
    params.set_end_effector_translational_velocity_limits(-vmax * np.ones(3), vmax * np.ones(3))
    params.set_end_effector_angular_speed_limit(scenario.control.max_tool_angular_speed)
    return params


def _check_actuator_order(plant: MultibodyPlant, instance) -> None:
    """The desired-state port is in actuator order; the IK output is in joint order: they must agree."""
    starts = [plant.get_joint_actuator(a).joint().position_start()
              for a in plant.GetJointActuatorIndices() if plant.get_joint_actuator(a).model_instance() == instance]
    if starts != sorted(starts):
        raise RuntimeError(f"actuators of {plant.GetModelInstanceName(instance)} are not in joint order")


def MakeStation(*, scenario: Scenario, meshcat: Meshcat | None = None, source=None) -> Station:
    """Builds the deployment diagram for `scenario` (validated, never modified).

    `source` overrides the scenario's action source (an ``ActionSource``; the diffusion policy
    plugs in here). `meshcat`, when given, gets a visualiser (recording is the caller's).
    """
    scenario.validate()
    robot = get_robot(scenario.robot)
    X_ToolEef = X_ToolEef_for(scenario.tool, scenario.robot)
    X_WTask = scenario.X_WTask.GetDeterministicValue()
    X_WBase = scenario.base.X_WBase.GetDeterministicValue()

    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(scenario.plant, builder)
    parser = MakeParser(plant)
    table = _AddTableAndTaskMarker(plant, parser, scenario, X_WTask)
    base = _AddBase(plant, scenario, X_WBase)
    robot_instance, tool_instance, tool_body = AddRobotAndTool(
        plant, robot, scenario.tool, base.end_body.body_frame(), RigidTransform(), X_ToolEef)
    task = episode = task_scene = None
    if scenario.task != "none":
        task = get_task(scenario.task).with_tool(scenario.tool)
        episode = {**task.sample(scenario.seed), "perturbation": scenario.task_options.perturb_time >= 0}
        task_scene = task.add_scene(plant, parser, X_WTask, episode)
    mounts = AddCameraMounts(plant, scenario, X_WTask)
    _SetArmGains(plant, robot, robot_instance)
    plant.Finalize()
    base_bodies = plant.GetBodiesWeldedTo(base.end_body)
    _FilterCollisions(plant, scene_graph, base_bodies, table, tool_body, robot_instance, task_scene)
    if task is not None:
        task.set_default_state(plant, task_scene, X_WTask, episode)
    _AddBaseDisturbance(builder, plant, base, scenario)
    _check_actuator_order(plant, robot_instance)

    control_plant = MakeControlPlant(robot, scenario.tool, X_ToolEef)
    q0 = _StartPosture(plant, control_plant, robot, scenario, base, task, episode, X_WTask)
    plant.SetDefaultPositions(robot_instance, q0)
    ik, interpolator = _AddArmControl(builder, plant, control_plant, robot, robot_instance, scenario, q0)
    proprio = builder.AddSystem(ToolPoseInTask(plant, tool_body, X_WTask))
    builder.Connect(plant.get_body_poses_output_port(), proprio.get_input_port())
    task_in_base = _AddTaskFrameEstimate(builder, plant, scenario, base, mounts, X_WTask, X_WBase)
    transformer = builder.AddNamedSystem("frame_transformer", FrameTransformer(X_ToolEef))
    builder.Connect(task_in_base.get_output_port(), transformer.GetInputPort("X_BaseTask"))
    policy_proprio = _PolicyProprio(builder, plant, scenario, base, tool_body, proprio, task_in_base)
    builder.Connect(transformer.get_output_port(), ik.GetInputPort("X_AE_desired"))

    player = _AddActionSource(builder, scenario, source, task)
    builder.Connect(policy_proprio.GetOutputPort("X_TaskTool"), player.GetInputPort("X_TaskTool_measured"))
    monitor = AddTaskMonitors(builder, plant, task, task_scene, X_WTask, player)
    if monitor is not None:
        builder.ExportOutput(monitor.get_output_port(), "task_status")
    builder.Connect(player.get_output_port(), transformer.GetInputPort("X_TaskTool"))
    tracking_log = _AddTrackingLog(builder, player, proprio)

    # the embodiment is the robot and its base plate, not the tool
    embodiment_labels = sorted({int(b) for b in plant.GetBodyIndices(robot_instance)} |
                               {int(b.index()) for b in base_bodies if b.model_instance() != tool_instance})
    cameras = AddCameras(builder, plant, scene_graph, scenario, robot, robot_instance, mounts, embodiment_labels,
                         X_WTask)
    if cameras:
        builder.Connect(cameras[0].masker.GetOutputPort("masked_rgb"), player.GetInputPort("image"))
    visualizer = None
    if meshcat is not None:
        visualizer = MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat, MeshcatVisualizerParams(
            role=Role.kIllustration, publish_period=scenario.meshcat.publish_period))
    builder.ExportOutput(plant.get_body_poses_output_port(), "body_poses")
    builder.ExportOutput(player.get_output_port(), "X_TaskTool_commanded")
    builder.ExportOutput(proprio.get_output_port(), "X_TaskTool_measured")
    diagram = builder.Build()
    diagram.set_name(f"station_{scenario.robot}_{scenario.tool}")
    return Station(diagram=diagram, plant=plant, scene_graph=scene_graph, control_plant=control_plant, robot=robot,
                   robot_instance=robot_instance, tool_body=tool_body, base=base, X_WTask=X_WTask,
                   X_ToolEef=X_ToolEef, player=player, ik=ik, cameras=cameras, tracking_log=tracking_log,
                   embodiment_labels=embodiment_labels, interpolator=interpolator, visualizer=visualizer,
                   task=task, episode=episode, task_scene=task_scene, monitor=monitor)


def _AddTableAndTaskMarker(plant: MultibodyPlant, parser: Parser, scenario: Scenario, X_WTask: RigidTransform):
    """The table, and the task frame on it: its axes drawn, or the human demonstrations' ChArUco board (visual
    only). Returns the table's model instance."""
    (table,) = parser.AddModels(url="package://tia_drake/scenes/table.sdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("table", table))
    marker = "charuco_board" if scenario.task_board else "task_marker"
    (instance,) = parser.AddModels(url=f"package://tia_drake/scenes/{marker}.sdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(marker, instance), X_WTask)
    return table


def _AddBase(plant: MultibodyPlant, scenario: Scenario, X_WBase: RigidTransform) -> ShakingChain:
    """x, y, yaw joints that track the base disturbance, ending in the plate the robot stands on."""
    base = AddShakingChain(plant, "base", plant.world_frame(), X_WBase, BASE_AXES, scenario.base.kp,
                           scenario.base.kd, link_mass=5.0, end_mass=5.0)
    RegisterPlate(plant, base.end_body, _BASE_PLATE, RigidTransform([0, 0, -_BASE_PLATE[2] / 2]),
                  (0.25, 0.25, 0.28, 1.0))
    return base


def _SetArmGains(plant: MultibodyPlant, robot: RobotSpec, robot_instance) -> None:
    """Position actuators of the arm: PD inside the plant (implicit in SAP, so stiff gains are stable)."""
    # before Finalize, GetJointActuatorIndices(instance) is empty: filter the full list instead
    arm_actuators = [plant.get_joint_actuator(a) for a in plant.GetJointActuatorIndices()
                     if plant.get_joint_actuator(a).model_instance() == robot_instance]
    for k, actuator in enumerate(arm_actuators):
        actuator.set_controller_gains(PdControllerGains(p=robot.kp[k], d=robot.kd[k]))


def _FilterCollisions(plant: MultibodyPlant, scene_graph, base_bodies, table, tool_body, robot_instance,
                      task_scene: TaskScene | None) -> None:
    """No contact where the robot's base plate and first links rest on the table by construction, between the
    tool and the wrist it is welded to, and between the pairs the task names."""
    manager = scene_graph.collision_filter_manager()
    base_set = plant.CollectRegisteredGeometries(base_bodies)
    table_set = plant.CollectRegisteredGeometries([plant.GetBodyByName("table", table)])
    manager.Apply(CollisionFilterDeclaration().ExcludeBetween(base_set, table_set))
    wrist = [plant.get_body(b) for b in plant.GetBodyIndices(robot_instance)][-4:]
    tool_set = plant.CollectRegisteredGeometries([tool_body] + wrist)
    manager.Apply(CollisionFilterDeclaration().ExcludeWithin(tool_set))
    for a, b in task_scene.exclude_collisions if task_scene is not None else ():
        manager.Apply(CollisionFilterDeclaration().ExcludeBetween(
            plant.CollectRegisteredGeometries(list(a)), plant.CollectRegisteredGeometries(list(b))))


def _AddBaseDisturbance(builder: DiagramBuilder, plant: MultibodyPlant, base: ShakingChain,
                        scenario: Scenario) -> None:
    """The base joints' set points from the disturbance, starting on it at t = 0 (no transient)."""
    DriveChain(builder, plant, base, DisturbanceProfile(scenario.base.disturbance, BASE_AXES, scenario.seed),
               "base_disturbance", "zero_actuation_base")


def _StartPosture(plant: MultibodyPlant, control_plant: MultibodyPlant, robot: RobotSpec, scenario: Scenario,
                  base: ShakingChain, task: Task | None, episode: dict | None, X_WTask: RigidTransform) -> np.ndarray:
    """Home, or with a task the posture nearest home that holds the tool where the task begins."""
    if task is None:
        return np.array(robot.home)
    X_WBase0 = plant.EvalBodyPoseInWorld(plant.CreateDefaultContext(), base.end_body)
    X_BaseTool = X_WBase0.InvertAndCompose(X_WTask @ task.start_pose(episode))
    return SolveStartPosture(control_plant, robot, control_plant.GetFrameByName(scenario.tool), X_BaseTool)


def _AddArmControl(builder: DiagramBuilder, plant: MultibodyPlant, control_plant: MultibodyPlant,
                   robot: RobotSpec, robot_instance, scenario: Scenario, q0: np.ndarray):
    """Differential IK -> PD set points [q; v], and gravity feedforward (or zero) on the arm's actuation.
    Returns (ik, interpolator)."""
    ik_dt = 1.0 / scenario.control.ik_rate
    control_context = control_plant.CreateDefaultContext()
    control_plant.SetPositions(control_context, q0)
    ik = builder.AddNamedSystem("differential_ik", DifferentialInverseKinematicsIntegrator(
        control_plant, control_plant.world_frame(), control_plant.GetFrameByName(robot.flange), ik_dt,
        _ik_parameters(control_plant, robot, scenario, q0), control_context))
    n = robot.num_joints
    interpolator = builder.AddNamedSystem("desired_state", StateInterpolatorWithDiscreteDerivative(n, ik_dt, True))
    builder.Connect(ik.get_output_port(), interpolator.get_input_port())
    builder.Connect(interpolator.get_output_port(), plant.get_desired_state_input_port(robot_instance))
    if scenario.control.gravity_feedforward:
        gravity = builder.AddNamedSystem("gravity_feedforward", GravityFeedforward(control_plant))
        builder.Connect(plant.get_state_output_port(robot_instance), gravity.get_input_port())
        builder.Connect(gravity.get_output_port(), plant.get_actuation_input_port(robot_instance))
    else:
        zero_arm = builder.AddNamedSystem("zero_actuation_arm", ConstantVectorSource(np.zeros(n)))
        builder.Connect(zero_arm.get_output_port(), plant.get_actuation_input_port(robot_instance))
    return ik, interpolator


def _AddTaskFrameEstimate(builder: DiagramBuilder, plant: MultibodyPlant, scenario: Scenario, base: ShakingChain,
                          mounts: list[CameraMount], X_WTask: RigidTransform, X_WBase: RigidTransform):
    """The controller's X_BaseTask: measured (task-frame actions, base motion compensated), seen through the first
    camera's calibrated extrinsic (camera-frame actions), or the nominal constant."""
    action_frame = scenario.control.action_frame
    if action_frame == "camera":
        mount = mounts[0]
        task_in_base = builder.AddNamedSystem("task_pose_through_camera", TaskPoseThroughCamera(
            plant, mount.chain.end_body, mount.X_EndCamera, X_WTask, X_WBase.InvertAndCompose(mount.X_WCamera)))
        builder.Connect(plant.get_body_poses_output_port(), task_in_base.get_input_port())
    elif scenario.control.compensate_base_motion and action_frame == "task":
        task_in_base = builder.AddSystem(TaskPoseInBase(plant, base.end_body, X_WTask))
        builder.Connect(plant.get_body_poses_output_port(), task_in_base.get_input_port())
    else:  # what an uncompensated controller (or base-frame actions) believes
        task_in_base = builder.AddNamedSystem("task_pose_in_base_nominal", ConstantValueSource(
            AbstractValue.Make(X_WBase.InvertAndCompose(X_WTask))))
    return task_in_base


def _PolicyProprio(builder: DiagramBuilder, plant: MultibodyPlant, scenario: Scenario, base: ShakingChain, tool_body,
                   proprio, task_in_base):
    """The policy's X_TaskTool: the true one for task-frame actions, else through the same believed task frame as
    its actions."""
    if scenario.control.action_frame == "task":
        return proprio
    believed = builder.AddNamedSystem("tool_pose_in_believed_task",
                                      ToolPoseInBelievedTask(plant, base.end_body, tool_body))
    builder.Connect(plant.get_body_poses_output_port(), believed.GetInputPort("body_poses"))
    builder.Connect(task_in_base.get_output_port(), believed.GetInputPort("X_BaseTask"))
    return believed


def _AddActionSource(builder: DiagramBuilder, scenario: Scenario, source, task: Task | None):
    """The action chunk player: `source` when given, else the scenario's demonstrator, scripted trajectory or
    diffusion policy checkpoint."""
    policy = scenario.policy
    if source is None and policy.source == "demonstrator":
        source = DemonstratorSource(task, scenario.seed, policy.chunk_steps, policy.chunk_dt,
                                    scenario.task_options.demo_speed)
    elif source is None and policy.source == "scripted":
        source = ScriptedTrajectorySource(policy.trajectory, policy.chunk_steps, policy.chunk_dt)
    if source is None and policy.source == "checkpoint":
        return builder.AddNamedSystem("action_chunk_player", DiffusionPolicySystem(
            policy.checkpoint, 1.0 / policy.rate, seed=scenario.seed, device=policy.device))
    return builder.AddNamedSystem("action_chunk_player", ActionChunkPlayer(source, 1.0 / policy.rate))


def AddTaskMonitors(builder: DiagramBuilder, plant: MultibodyPlant, task: Task | None,
                    task_scene: TaskScene | None, X_WTask: RigidTransform, player) -> TaskMonitor | None:
    """With a task: the scene observer feeding the player's ``objects``, and the success monitor (the robot's
    and the person's diagrams alike)."""
    if task is None:
        return None
    observer = builder.AddNamedSystem("scene_observer", SceneObserver(task_scene.bodies, X_WTask))
    builder.Connect(plant.get_body_poses_output_port(), observer.get_input_port())
    builder.Connect(observer.get_output_port(), player.GetInputPort("objects"))
    monitor = builder.AddNamedSystem("task_monitor", TaskMonitor(task, task_scene.bodies, X_WTask))
    builder.Connect(plant.get_body_poses_output_port(), monitor.GetInputPort("body_poses"))
    builder.Connect(plant.get_body_spatial_velocities_output_port(), monitor.GetInputPort("body_spatial_velocities"))
    return monitor


def ApplyPerturbation(task: Task, plant: MultibodyPlant, task_scene: TaskScene, X_WTask: RigidTransform,
                      monitor: TaskMonitor, root_context, rng: np.random.Generator) -> dict:
    """The task's perturbation applied now, between simulator steps, in the robot's and the person's diagrams
    alike; the success monitor's latch is cleared, so success counts from here on. Returns what it did."""
    done = task.perturb(plant, plant.GetMyMutableContextFromRoot(root_context), task_scene, X_WTask, rng)
    monitor.GetMyMutableContextFromRoot(root_context).get_mutable_discrete_state(0).set_value(TaskMonitor.CLEARED)
    return done


def _AddTrackingLog(builder: DiagramBuilder, player, proprio) -> VectorLogSink:
    """Commanded against measured X_TaskTool, logged at 100 Hz."""
    tracking = builder.AddNamedSystem("tracking_error", TrackingError())
    builder.Connect(player.get_output_port(), tracking.GetInputPort("X_desired"))
    builder.Connect(proprio.get_output_port(), tracking.GetInputPort("X_actual"))
    return LogVectorOutput(tracking.get_output_port(), builder, publish_period=0.01)
