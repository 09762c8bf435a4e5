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
    ClippingRange,
    CollisionFilterDeclaration,
    ColorRenderCamera,
    DepthRange,
    DepthRenderCamera,
    MakeRenderEngineVtk,
    Mesh,
    Meshcat,
    MeshcatVisualizer,
    MeshcatVisualizerParams,
    PerceptionProperties,
    RenderCameraCore,
    RenderEngineVtkParams,
    RenderLabel,
    Rgba,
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
from pydrake.systems.sensors import CameraInfo, RgbdSensor

from tia_drake import MODELS_DIR
from tia_drake.frames import camera_look_at
from tia_drake.policy.demonstrator import DemonstratorSource
from tia_drake.policy.scripted import ScriptedTrajectorySource
from tia_drake.posture import SolveStartPosture
from tia_drake.robots import RobotSpec, get_robot
from tia_drake.scenario import BASE_AXES, CAMERA_AXES, CameraScenario, Scenario
from tia_drake.shaking import AddShakingChain, RegisterPlate, SetChainPositions, ShakingChain
from tia_drake.systems.action_chunk_player import ActionChunkPlayer
from tia_drake.systems.camera_image import CameraImage
from tia_drake.systems.diffusion_policy import DiffusionPolicySystem
from tia_drake.systems.disturbance_source import DisturbanceProfile, DisturbanceSource
from tia_drake.systems.embodiment_masker import EmbodimentMasker
from tia_drake.systems.frame_transformer import FrameTransformer
from tia_drake.systems.gravity_feedforward import GravityFeedforward
from tia_drake.systems.relative_pose import CameraPoseInTask, TaskPoseInBase, ToolPoseInTask
from tia_drake.systems.scene_observer import SceneObserver
from tia_drake.systems.task_monitor import TaskMonitor
from tia_drake.systems.task_pose_through_camera import TaskPoseThroughCamera
from tia_drake.systems.tool_pose_in_believed_task import ToolPoseInBelievedTask
from tia_drake.systems.tracking_error import TrackingError
from tia_drake.systems.view_stabiliser import ViewStabiliser, padded_fov_y, stabilising_pad
from tia_drake.tasks import get_task
from tia_drake.tasks.base import Task, TaskScene
from tia_drake.tools import X_ToolEef_for, tool_model_url

_BASE_PLATE = (0.24, 0.24, 0.02)  # the robot stands on this plate, which slides on the table
_RENDERER = "vtk"
CAMERA_LEAD_S = 1e-3  # the robot's cameras sample this long before each multiple of their period
_TRANSLATIONS = ("x", "y", "z")


@dataclass
class CameraHandles:
    name: str
    sensor: RgbdSensor
    image: CameraImage
    masker: EmbodimentMasker
    chain: ShakingChain
    X_WCamera_nominal: RigidTransform
    stabiliser: ViewStabiliser | None = None  # between image and masker when the camera is stabilised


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
        plant_context = self.plant.GetMyMutableContextFromRoot(root_context)
        done = self.task.perturb(self.plant, plant_context, self.task_scene, self.X_WTask, rng)
        self.monitor.GetMyMutableContextFromRoot(root_context).get_mutable_discrete_state(0).set_value(
            TaskMonitor.CLEARED)
        return done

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


def _camera_cores(camera: CameraScenario, pad: int = 0):
    """Render cameras `pad` pixels wider each side than the camera's view, at the view's focal length."""
    k = camera.supersample
    info = CameraInfo(width=(camera.width + 2 * pad) * k, height=(camera.height + 2 * pad) * k,
                      fov_y=np.radians(padded_fov_y(camera.height, camera.fov_y, pad) if pad else camera.fov_y))
    core = RenderCameraCore(_RENDERER, info, ClippingRange(0.01, 10.0), RigidTransform())
    return ColorRenderCamera(core, show_window=False), DepthRenderCamera(core, DepthRange(0.02, 8.0))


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
    (table,) = parser.AddModels(url="package://tia_drake/scenes/table.sdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("table", table))
    # the task frame on the table: its axes drawn, or the human demonstrations' ChArUco board (visual only)
    marker = "charuco_board" if scenario.task_board else "task_marker"
    (instance,) = parser.AddModels(url=f"package://tia_drake/scenes/{marker}.sdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(marker, instance), X_WTask)

    # Robot base: x, y, yaw joints tracking the base disturbance, plate under the robot.
    base = AddShakingChain(plant, "base", plant.world_frame(), X_WBase, BASE_AXES, scenario.base.kp,
                           scenario.base.kd, link_mass=5.0, end_mass=5.0)
    RegisterPlate(plant, base.end_body, _BASE_PLATE, RigidTransform([0, 0, -_BASE_PLATE[2] / 2]),
                  (0.25, 0.25, 0.28, 1.0))
    robot_instance, tool_instance, tool_body = AddRobotAndTool(
        plant, robot, scenario.tool, base.end_body.body_frame(), RigidTransform(), X_ToolEef)
    task = episode = task_scene = None
    if scenario.task != "none":
        task = get_task(scenario.task).with_tool(scenario.tool)
        episode = {**task.sample(scenario.seed), "perturbation": scenario.task_options.perturb_time >= 0}
        task_scene = task.add_scene(plant, parser, X_WTask, episode)

    cameras = []
    for camera in scenario.cameras:
        X_WCamera = X_WTask @ camera_look_at(camera.eye, camera.target)
        axes = tuple(a for a in CAMERA_AXES if a in camera.disturbance.axes) \
            if camera.disturbance.kind != "none" else ()
        # Shake about the task-frame axes through the optical centre.
        X_WRoot = RigidTransform(X_WTask.rotation(), X_WCamera.translation())
        chain = AddShakingChain(plant, f"{camera.name}_mount", plant.world_frame(), X_WRoot, axes,
                                [1e4 if a in _TRANSLATIONS else 200.0 for a in axes],
                                [200.0 if a in _TRANSLATIONS else 2.0 for a in axes], link_mass=0.2, end_mass=0.2)
        plant.set_gravity_enabled(chain.instance, False)
        cameras.append((camera, chain, X_WRoot.InvertAndCompose(X_WCamera), X_WCamera))

    # Position actuators of the arm: PD inside the plant (implicit in SAP, so stiff gains are stable).
    # Before Finalize, GetJointActuatorIndices(instance) is empty: filter the full list instead.
    arm_actuators = [plant.get_joint_actuator(a) for a in plant.GetJointActuatorIndices()
                     if plant.get_joint_actuator(a).model_instance() == robot_instance]
    for k, actuator in enumerate(arm_actuators):
        actuator.set_controller_gains(PdControllerGains(p=robot.kp[k], d=robot.kd[k]))

    # The robot's base plate and first links rest on the table by construction: no contact there.
    plant.Finalize()
    base_bodies = plant.GetBodiesWeldedTo(base.end_body)
    base_set = plant.CollectRegisteredGeometries(base_bodies)
    table_set = plant.CollectRegisteredGeometries([plant.GetBodyByName("table", table)])
    scene_graph.collision_filter_manager().Apply(CollisionFilterDeclaration().ExcludeBetween(base_set, table_set))
    wrist = [plant.get_body(b) for b in plant.GetBodyIndices(robot_instance)][-4:]
    tool_set = plant.CollectRegisteredGeometries([tool_body] + wrist)
    scene_graph.collision_filter_manager().Apply(CollisionFilterDeclaration().ExcludeWithin(tool_set))
    if task is not None:
        for a, b in task_scene.exclude_collisions:
            scene_graph.collision_filter_manager().Apply(CollisionFilterDeclaration().ExcludeBetween(
                plant.CollectRegisteredGeometries(list(a)), plant.CollectRegisteredGeometries(list(b))))
        task.set_default_state(plant, task_scene, X_WTask, episode)

    # Start on the disturbance at t = 0 (no transient) and at the robot's home posture.
    base_profile = DisturbanceProfile(scenario.base.disturbance, BASE_AXES, scenario.seed)
    SetChainPositions(plant, base, base_profile(0.0)[0])
    _check_actuator_order(plant, robot_instance)

    base_source = builder.AddNamedSystem("base_disturbance", DisturbanceSource(base_profile))
    builder.Connect(base_source.get_output_port(), plant.get_desired_state_input_port(base.instance))
    zeros = builder.AddNamedSystem("zero_actuation_base", ConstantVectorSource(np.zeros(len(BASE_AXES))))
    builder.Connect(zeros.get_output_port(), plant.get_actuation_input_port(base.instance))

    # Control: proprio, measured X_BaseTask, frame transformer, differential IK, PD set points.
    control_plant = MakeControlPlant(robot, scenario.tool, X_ToolEef)
    ik_dt = 1.0 / scenario.control.ik_rate
    q0 = np.array(robot.home)
    if task is not None:  # start with the tool where the task begins, in the posture nearest home
        plant_context = plant.CreateDefaultContext()
        X_WBase0 = plant.EvalBodyPoseInWorld(plant_context, base.end_body)
        X_BaseTool = X_WBase0.InvertAndCompose(X_WTask @ task.start_pose(episode))
        q0 = SolveStartPosture(control_plant, robot, control_plant.GetFrameByName(scenario.tool), X_BaseTool)
    plant.SetDefaultPositions(robot_instance, q0)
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

    proprio = builder.AddSystem(ToolPoseInTask(plant, tool_body, X_WTask))
    builder.Connect(plant.get_body_poses_output_port(), proprio.get_input_port())
    action_frame = scenario.control.action_frame
    if action_frame == "camera":  # the task as the camera sees it, through the camera's calibrated extrinsic
        camera, chain, X_EndCamera, X_WCamera = cameras[0]
        task_in_base = builder.AddNamedSystem("task_pose_through_camera", TaskPoseThroughCamera(
            plant, chain.end_body, X_EndCamera, X_WTask, X_WBase.InvertAndCompose(X_WCamera)))
        builder.Connect(plant.get_body_poses_output_port(), task_in_base.get_input_port())
    elif scenario.control.compensate_base_motion and action_frame == "task":
        task_in_base = builder.AddSystem(TaskPoseInBase(plant, base.end_body, X_WTask))
        builder.Connect(plant.get_body_poses_output_port(), task_in_base.get_input_port())
    else:  # the nominal pose: what an uncompensated controller (or base-frame actions) believes
        task_in_base = builder.AddNamedSystem("task_pose_in_base_nominal", ConstantValueSource(
            AbstractValue.Make(X_WBase.InvertAndCompose(X_WTask))))
    transformer = builder.AddNamedSystem("frame_transformer", FrameTransformer(X_ToolEef))
    builder.Connect(task_in_base.get_output_port(), transformer.GetInputPort("X_BaseTask"))
    policy_proprio = proprio
    if action_frame != "task":  # the policy's proprio comes through the same believed frame as its actions
        policy_proprio = builder.AddNamedSystem("tool_pose_in_believed_task",
                                                ToolPoseInBelievedTask(plant, base.end_body, tool_body))
        builder.Connect(plant.get_body_poses_output_port(), policy_proprio.GetInputPort("body_poses"))
        builder.Connect(task_in_base.get_output_port(), policy_proprio.GetInputPort("X_BaseTask"))
    builder.Connect(transformer.get_output_port(), ik.GetInputPort("X_AE_desired"))

    policy = scenario.policy
    if source is None and policy.source == "demonstrator":
        source = DemonstratorSource(task, scenario.seed, policy.chunk_steps, policy.chunk_dt,
                                    scenario.task_options.demo_speed)
    elif source is None and policy.source == "scripted":
        source = ScriptedTrajectorySource(policy.trajectory, policy.chunk_steps, policy.chunk_dt)
    if source is None and policy.source == "checkpoint":
        player = builder.AddNamedSystem("action_chunk_player", DiffusionPolicySystem(
            policy.checkpoint, 1.0 / policy.rate, seed=scenario.seed, device=policy.device))
    else:
        player = builder.AddNamedSystem("action_chunk_player", ActionChunkPlayer(source, 1.0 / policy.rate))
    builder.Connect(policy_proprio.GetOutputPort("X_TaskTool"), player.GetInputPort("X_TaskTool_measured"))
    monitor = None
    if task is not None:
        observer = builder.AddNamedSystem("scene_observer", SceneObserver(task_scene.bodies, X_WTask))
        builder.Connect(plant.get_body_poses_output_port(), observer.get_input_port())
        builder.Connect(observer.get_output_port(), player.GetInputPort("objects"))
        monitor = builder.AddNamedSystem("task_monitor", TaskMonitor(task, task_scene.bodies, X_WTask))
        builder.Connect(plant.get_body_poses_output_port(), monitor.GetInputPort("body_poses"))
        builder.Connect(plant.get_body_spatial_velocities_output_port(),
                        monitor.GetInputPort("body_spatial_velocities"))
        builder.ExportOutput(monitor.get_output_port(), "task_status")
    builder.Connect(player.get_output_port(), transformer.GetInputPort("X_TaskTool"))

    tracking = builder.AddNamedSystem("tracking_error", TrackingError())
    builder.Connect(player.get_output_port(), tracking.GetInputPort("X_desired"))
    builder.Connect(proprio.get_output_port(), tracking.GetInputPort("X_actual"))
    tracking_log = LogVectorOutput(tracking.get_output_port(), builder, publish_period=0.01)

    # Cameras on their mounts; the embodiment is the robot and its base plate, not the tool.
    embodiment_labels = sorted({int(b) for b in plant.GetBodyIndices(robot_instance)} |
                               {int(b.index()) for b in base_bodies if b.model_instance() != tool_instance})
    camera_handles = []
    if scenario.cameras:
        if robot.camera_geometry == "collision":
            _RenderArmWithCollisionMeshes(plant, scene_graph, robot_instance)
        scene_graph.AddRenderer(_RENDERER, MakeRenderEngineVtk(RenderEngineVtkParams()))
    for camera, chain, X_EndCamera, X_WCamera in cameras:
        profile = DisturbanceProfile(camera.disturbance, chain.axes, scenario.seed + 1000)
        SetChainPositions(plant, chain, profile(0.0)[0])
        if chain.axes:
            shake = builder.AddNamedSystem(f"{camera.name}_disturbance", DisturbanceSource(profile))
            builder.Connect(shake.get_output_port(), plant.get_desired_state_input_port(chain.instance))
            zero = builder.AddNamedSystem(f"zero_actuation_{camera.name}",
                                          ConstantVectorSource(np.zeros(len(chain.axes))))
            builder.Connect(zero.get_output_port(), plant.get_actuation_input_port(chain.instance))
        X_TaskView = X_WTask.InvertAndCompose(X_WCamera)
        pad = stabilising_pad(camera.width, camera.height, camera.fov_y, X_TaskView.rotation(), profile.bounds()) \
            if camera.stabilise else 0
        color, depth = _camera_cores(camera, pad)
        sensor = builder.AddNamedSystem(f"{camera.name}_sensor", RgbdSensor(
            plant.GetBodyFrameIdOrThrow(chain.end_body.index()), X_EndCamera, color, depth))
        builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())
        period = 1.0 / (camera.rate if camera.rate > 0 else policy.rate)
        # sampled just before each policy replan, so the replan sees this instant's image beside this instant's
        # proprio, as a frame of the human video sits beside its own tool pose (camera_image.py)
        image = builder.AddNamedSystem(f"{camera.name}_image", CameraImage(
            camera.width + 2 * pad, camera.height + 2 * pad, period, sample_label=camera.label, lead=CAMERA_LEAD_S))
        builder.Connect(sensor.color_image_output_port(), image.GetInputPort("color_image"))
        if camera.label:
            builder.Connect(sensor.label_image_output_port(), image.GetInputPort("label_image"))
        view, stabiliser = image, None
        if pad:  # the camera turns: its image is warped back into its view by its measured orientation
            pose = builder.AddNamedSystem(f"{camera.name}_pose_in_task",
                                          CameraPoseInTask(plant, chain.end_body, X_EndCamera, X_WTask))
            builder.Connect(plant.get_body_poses_output_port(), pose.get_input_port())
            builder.Connect(pose.get_output_port(), image.GetInputPort("X_TaskCamera"))
            view = stabiliser = builder.AddNamedSystem(f"{camera.name}_stabiliser", ViewStabiliser(
                camera.width, camera.height, camera.fov_y, pad, X_TaskView.rotation(), camera.mask_fill))
            for port in ("rgb", "label", "X_TaskCamera"):
                builder.Connect(image.GetOutputPort(port), stabiliser.GetInputPort(port))
        masker = builder.AddNamedSystem(f"{camera.name}_masker", EmbodimentMasker(
            embodiment_labels, camera.mask_fill, camera.width, camera.height))
        builder.Connect(view.GetOutputPort("rgb"), masker.GetInputPort("rgb"))
        builder.Connect(view.GetOutputPort("label"), masker.GetInputPort("label"))
        builder.ExportOutput(masker.GetOutputPort("masked_rgb"), f"{camera.name}_masked_rgb")
        builder.ExportOutput(view.GetOutputPort("rgb"), f"{camera.name}_rgb")
        camera_handles.append(CameraHandles(camera.name, sensor, image, masker, chain, X_WCamera, stabiliser))
    if camera_handles:
        builder.Connect(camera_handles[0].masker.GetOutputPort("masked_rgb"), player.GetInputPort("image"))

    visualizer = None
    if meshcat is not None:
        visualizer = MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat, MeshcatVisualizerParams(
            role=Role.kIllustration, publish_period=scenario.meshcat.publish_period))
    builder.ExportOutput(plant.get_body_poses_output_port(), "body_poses")
    builder.ExportOutput(player.get_output_port(), "X_TaskTool_commanded")
    builder.ExportOutput(proprio.get_output_port(), "X_TaskTool_measured")
    diagram = builder.Build()
    diagram.set_name(f"station_{scenario.robot}_{scenario.tool}")
    return Station(diagram, plant, scene_graph, control_plant, robot, robot_instance, tool_body, base, X_WTask,
                   X_ToolEef, player, ik, camera_handles, tracking_log, embodiment_labels, interpolator, visualizer,
                   task, episode, task_scene, monitor)



def _RenderArmWithCollisionMeshes(plant: MultibodyPlant, scene_graph, robot_instance) -> None:
    """Policy cameras see the arm through its collision geometry.

    Every robot pixel is masked before a policy sees it, so only the arm's silhouette matters;
    the UR5e's collision meshes have a tenth of the visual meshes' triangles and cover them
    (a slightly generous mask), which cut its render time from 31 to 8 ms per frame (colour +
    label, 128x128). Meshcat keeps the full visual meshes (illustration role).
    """
    source_id = plant.get_source_id()
    inspector = scene_graph.model_inspector()
    for body_index in plant.GetBodyIndices(robot_instance):
        body = plant.get_body(body_index)
        visuals = plant.GetVisualGeometriesForBody(body)
        rgba = Rgba(0.6, 0.6, 0.62, 1.0)
        for g in visuals:
            props = inspector.GetPerceptionProperties(g)
            if props is not None and props.HasProperty("phong", "diffuse"):
                c = props.GetProperty("phong", "diffuse")  # a view into props: copy before RemoveRole
                rgba = Rgba(c.r(), c.g(), c.b(), c.a())
            if props is not None:
                scene_graph.RemoveRole(source_id, g, Role.kPerception)
        for g in plant.GetCollisionGeometriesForBody(body):
            props = PerceptionProperties()
            props.AddProperty("label", "id", RenderLabel(int(body_index)))
            if not isinstance(inspector.GetShape(g), Mesh):  # meshes bring their own .mtl colours
                props.AddProperty("phong", "diffuse", rgba)
            scene_graph.AssignRole(source_id, g, props)
