"""The human demonstration diagram: a hand rig holding the tool, the task scene, two tripod cameras.

No robot. The task frame is the ChArUco board's (models/scenes/charuco_board.sdf, welded at
X_WTask). The hand (tia_drake/human/hand.py) rides a six-joint chain — x, y, z, yaw, pitch, roll,
rooted at the hand's start pose — whose PD actuators track set points from HandTargets, which
turns the task demonstrator's commanded X_TaskTool (the same DemonstratorSource and
ActionChunkPlayer the robot oracle uses) into joint angles. The tool is welded in the hand at the
hand's grip, so it physically drives the nail, kicks, scoops, flips and lifts.

Two RGB cameras on tripods (640x480, 65 degrees across by default) render colour and labels at the
recording rate only (CameraImage); labels are body indices, so the hand and tool masks of the
ground truth come straight from them.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import (
    ClippingRange,
    ColorRenderCamera,
    DepthRange,
    DepthRenderCamera,
    MakeRenderEngineVtk,
    Meshcat,
    MeshcatVisualizer,
    MeshcatVisualizerParams,
    RenderCameraCore,
    RenderEngineVtkParams,
    Role,
)
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlant, MultibodyPlantConfig
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, StateInterpolatorWithDiscreteDerivative
from pydrake.systems.sensors import CameraInfo, RgbdSensor

from tia_drake.disturbance import DisturbanceProfile
from tia_drake.frames import camera_look_at
from tia_drake.human.hand import HandLook, X_ToolHand, hand_sdf
from tia_drake.human.scanned_tool import add_scanned_visual, tool_sdf_without_visuals
from tia_drake.oracle import scenario_for
from tia_drake.policy.demonstrator import DemonstratorSource
from tia_drake.recording.lens import Distorter, pinhole_pad
from tia_drake.scenario import AxisMotion, Disturbance
from tia_drake.scene_data import BOARD
from tia_drake.shaking import AddShakingChain, DriveChain
from tia_drake.station import AddTaskMonitors, ApplyPerturbation, MakeParser
from tia_drake.systems.action_chunk_player import ActionChunkPlayer
from tia_drake.systems.camera_image import CameraImage
from tia_drake.systems.hand_targets import HandTargets
from tia_drake.systems.relative_pose import ToolPoseInTask
from tia_drake.systems.task_monitor import TaskMonitor
from tia_drake.tasks import get_task
from tia_drake.tools import tool_model_url

X_WTASK = RigidTransform([0.45, 0.0, 0.0])  # where the robot stations put it: the same table area
HAND_AXES = ("x", "y", "z", "yaw", "pitch", "roll")
WOBBLE_AXES = ("x", "y", "z", "roll", "pitch", "yaw")  # a hand-held camera's sway, in the camera's frame
HAND_KP = (2.0e4, 2.0e4, 2.0e4, 400.0, 400.0, 400.0)  # N/m, N·m/rad: a firm wrist, small sag under load
HAND_KD = (300.0, 300.0, 300.0, 8.0, 8.0, 8.0)
_RENDERER = "vtk"


def cv_intrinsics(info: CameraInfo) -> np.ndarray:
    """K in OpenCV's convention (pixel centres at integer coordinates) from Drake's CameraInfo."""
    return np.array([[info.focal_x(), 0.0, info.center_x() - 0.5], [0.0, info.focal_y(), info.center_y() - 0.5],
                     [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class TripodCamera:
    name: str
    X_TaskCamera: RigidTransform  # Drake's camera frame: x right, y down, z along the view
    width: int = 640
    height: int = 480
    fov_y_deg: float = 51.0  # 65 degrees across at 4:3, like a RealSense D415's colour camera
    wobble_deg: float = 0.0  # hand-held: band-limited sway of this RMS-like amplitude per axis (and 5 mm per degree)
    supersample: int = 2  # colour rendered this many times finer, then area-averaged
    distortion: tuple[float, ...] = ()  # the lens's OpenCV coefficients (recording/lens.py); () a pinhole

    def info(self) -> CameraInfo:
        """The images' camera (what cameras.json describes)."""
        return CameraInfo(self.width, self.height, np.radians(self.fov_y_deg))

    @functools.cached_property
    def pad(self) -> int:
        """Pixels the pinhole render reaches beyond the image on every side, to cover what the lens shows."""
        return pinhole_pad(self.K(), self.distortion, self.width, self.height)

    def render_info(self) -> CameraInfo:
        """The camera VTK renders with: `supersample` times finer (and `pad` wider each side for a lens). A real
        sensor's pixel integrates the light that falls on it; VTK samples one ray per pixel, whose staircase edges
        move ChArUco corners by a fraction of a pixel, which an area-averaged finer render mostly removes."""
        s = self.supersample
        fine = CameraInfo(s * self.width, s * self.height, np.radians(self.fov_y_deg))
        if not self.pad:
            return fine
        return CameraInfo(s * (self.width + 2 * self.pad), s * (self.height + 2 * self.pad), fine.focal_x(),
                          fine.focal_y(), fine.center_x() + s * self.pad, fine.center_y() + s * self.pad)

    def label_info(self) -> CameraInfo:
        """The camera the render labels are drawn with: the images' own pixels (a label is never blended),
        with the principal point where the area-averaged colour image has it."""
        K, p = self.K(), self.pad
        return CameraInfo(self.width + 2 * p, self.height + 2 * p, K[0, 0], K[1, 1], K[0, 2] + 0.5 + p,
                          K[1, 2] + 0.5 + p)

    def K(self) -> np.ndarray:
        """OpenCV's intrinsic matrix for this camera's images. Drake measures pixel coordinates from the
        top-left pixel's corner, OpenCV from its centre: the principal point moves by half a pixel (a
        rendered box's edges land where this K projects them: tests/human/test_human.py); an image
        area-averaged from s x s finer pixels puts it at (c_fine + 0.5) / s - 0.5."""
        s = self.supersample
        K = cv_intrinsics(CameraInfo(s * self.width, s * self.height, np.radians(self.fov_y_deg)))
        K[:2] /= s
        K[:2, 2] += 0.5 / s - 0.5
        return K

    @functools.cached_property
    def lens(self) -> Distorter | None:
        """The warp from the padded pinhole render to the lens's image (None for a pinhole)."""
        return Distorter(self.K(), self.distortion, self.width, self.height, self.pad) if self.pad else None


def sees_board(camera: TripodCamera, margin_px: float = 10.0, min_square_px: float = 16.0) -> bool:
    """The whole board in the image, `margin_px` in from the edges (more for a wobbling camera), and readable:
    no printed square's side shorter than `min_square_px` (at 14 px and less the 4x4 markers' cells are under
    1.5 px and the detector finds 4-12 of the 35 corners, or none)."""
    margin_px += 2.0 * camera.info().focal_x() * np.radians(camera.wobble_deg)
    (x0, y0), z = BOARD["top_left"], BOARD["height"]
    cols, rows = BOARD["squares"]
    gx, gy = np.meshgrid(x0 + np.arange(cols + 1) * BOARD["square"], y0 - np.arange(rows + 1) * BOARD["square"])
    X_CameraTask = camera.X_TaskCamera.inverse().GetAsMatrix4()
    p = np.stack([gx, gy, np.full(gx.shape, z)], axis=-1) @ X_CameraTask[:3, :3].T + X_CameraTask[:3, 3]
    if np.any(p[..., 2] <= 0.05):
        return False
    uv = (p @ camera.K().T)[..., :2] / p[..., 2:3]
    inside = np.all((uv >= margin_px) & (uv <= [camera.width - 1 - margin_px, camera.height - 1 - margin_px]))
    sides = np.concatenate([np.linalg.norm(np.diff(uv, axis=k), axis=-1).ravel() for k in (0, 1)])
    return bool(inside and sides.min() >= min_square_px)


def tripod_cameras(seed: int, target=(-0.12, 0.0, 0.08), width: int = 640, height: int = 480,
                   wobble_deg: float = 0.0, view0: tuple | None = None, **optics) -> list[TripodCamera]:
    """Two seeded tripod viewpoints 0.6-1.2 m from the work area, 30-90 degrees apart, 30-55 degrees up,
    on the far side and right of the table (the person stands at its -x end), each with the whole
    ChArUco board in view and readable (a person setting up would re-aim a camera that misses it: redrawn).
    `view0` = (eye, target) in the task frame puts the first camera there instead (where the robot's camera
    will stand); the second is drawn 30-90 degrees round from it (two views 2-7 degrees apart tracked the
    hammer 4-15 degrees off; 28 degrees and more, 0.4-1.8). A fixed view0 that cannot read the board is a
    ValueError. `optics`: TripodCamera's fov_y_deg, supersample and distortion for every camera."""
    rng = np.random.default_rng([seed, 2718])
    fixed = None
    if view0 is not None:
        fixed = TripodCamera("view0", camera_look_at(np.asarray(view0[0], float), np.asarray(view0[1], float)),
                             width, height, wobble_deg=wobble_deg, **optics)
        if not sees_board(fixed):
            raise ValueError(f"view0 at eye {list(view0[0])} looking at {list(view0[1])}: the whole ChArUco board is "
                             f"not in view and readable (squares >= 16 px); the task frame needs it")
    for _ in range(1000):
        first = rng.uniform(-120.0, -60.0)
        if fixed is not None:  # the second camera 30-90 degrees round from where the first stands
            eye = fixed.X_TaskCamera.translation() - np.asarray(target, float)
            first = np.degrees(np.arctan2(eye[1], eye[0]))
        azimuths = [first, first + rng.choice([-1.0, 1.0]) * rng.uniform(30.0, 90.0)]
        cameras = []
        for k, azimuth in enumerate(azimuths):
            distance, elevation = rng.uniform(0.6, 1.2), np.radians(rng.uniform(30.0, 55.0))
            a = np.radians(azimuth)
            t = np.asarray(target, float) + rng.uniform(-0.03, 0.03, 3)
            eye = t + distance * np.array([np.cos(elevation) * np.cos(a), np.cos(elevation) * np.sin(a),
                                           np.sin(elevation)])
            cameras.append(TripodCamera(f"view{k}", camera_look_at(eye, t), width, height, wobble_deg=wobble_deg,
                                        **optics))
        if fixed is not None:
            cameras[0] = fixed
        if all(sees_board(c) for c in cameras):
            return cameras
    raise RuntimeError(f"seed {seed}: no tripod placement sees the whole board")


@dataclass
class HumanStation:
    diagram: object
    plant: object
    task: object
    episode: dict
    task_scene: object
    monitor: TaskMonitor
    tool_body: object
    hand_body: object
    cameras: list[TripodCamera]
    images: list[CameraImage]  # one per camera: rgb and label at the recording rate
    camera_bodies: list  # one per camera: the body its sensor rides (welded for a tripod)
    X_WTask: RigidTransform
    X_ToolHand: RigidTransform
    look: HandLook
    visualizer: MeshcatVisualizer | None = None
    hand_chain: object = None

    def SetInitialState(self, root_context) -> None:
        """What the plant's defaults cannot hold (a rolling ball's velocity); call on a fresh context."""
        plant_context = self.plant.GetMyMutableContextFromRoot(root_context)
        self.task.set_initial_state(self.plant, plant_context, self.task_scene, self.X_WTask, self.episode)

    def Perturb(self, root_context, rng) -> dict:
        """The task's perturbation now, as the robot's station applies it (the nail moved, a meatball thrown in):
        the person sees it and re-plans; success counts from here on."""
        return ApplyPerturbation(self.task, self.plant, self.task_scene, self.X_WTask, self.monitor, root_context, rng)

    def status(self, root_context) -> dict:
        done, first = self.monitor.GetMyContextFromRoot(root_context).get_discrete_state(0).value()[:2]
        return {"success": bool(done), "completion_time_s": float(first) if done else None}


def MakeHumanStation(*, task: str, seed: int, cameras: list[TripodCamera] | None = None, tool: str | None = None,
                     rate: float = 10.0, speed: float = 1.0, wobble_deg: float = 0.0,
                     meshcat: Meshcat | None = None, tool_visual=None, view0: tuple | None = None,
                     frame_rate: float | None = None, perturbed: bool = False) -> HumanStation:
    """Builds the demonstration diagram for one episode of `task` (seeded: scene, hand, motion, cameras). `rate`:
    the person's replanning (Hz); `frame_rate`: the cameras' (default `rate`); `perturbed`: the episode will be
    perturbed (HumanStation.Perturb), so the scene holds what that needs (scoop's spare meatball)."""
    task_obj = get_task(task)
    if tool is not None:
        task_obj = task_obj.with_tool(tool)
    tool = task_obj.tool
    cameras = tripod_cameras(seed, wobble_deg=wobble_deg, view0=view0) if cameras is None else cameras
    builder = DiagramBuilder()
    plant_config = MultibodyPlantConfig(time_step=0.002, discrete_contact_approximation="lagged")  # as the robots'
    plant, scene_graph = AddMultibodyPlant(plant_config, builder)
    parser = MakeParser(plant)
    for name, X in (("table", RigidTransform()), ("charuco_board", X_WTASK)):
        parser.AddModels(url=f"package://tia_drake/scenes/{name}.sdf")
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(name), X)
    tool_body = _AddTool(plant, parser, tool, tool_visual)
    episode = {**task_obj.sample(seed), "perturbation": bool(perturbed)}
    task_scene = task_obj.add_scene(plant, parser, X_WTASK, episode)

    X_ToolHand_ = X_ToolHand(tool)
    X_WHand0 = X_WTASK @ task_obj.start_pose(episode) @ X_ToolHand_
    chain = AddShakingChain(plant, "human_arm", plant.world_frame(), X_WHand0, HAND_AXES, list(HAND_KP),
                            list(HAND_KD), link_mass=0.1, end_mass=0.05)
    look = HandLook.from_seed(seed)
    # camera mounts: welded (a tripod) or swaying on six PD joints (held in a hand)
    mounts = [AddShakingChain(plant, f"{c.name}_mount", plant.world_frame(), X_WTASK @ c.X_TaskCamera,
                              WOBBLE_AXES if c.wobble_deg > 0 else (), [5e4] * 6, [200.0] * 6, 0.05, 0.05)
              for c in cameras]
    (hand_instance,) = parser.AddModelsFromString(hand_sdf(tool, look), "sdf")
    hand_body = plant.GetBodyByName("human_hand", hand_instance)
    plant.WeldFrames(chain.end_body.body_frame(), hand_body.body_frame())
    plant.WeldFrames(hand_body.body_frame(), tool_body.body_frame(), X_ToolHand_.inverse())
    plant.Finalize()
    task_obj.set_default_state(plant, task_scene, X_WTASK, episode)

    targets = _AddHandControl(builder, plant, chain, X_WHand0, X_ToolHand_)
    _AddCameraWobble(builder, plant, cameras, mounts, seed)
    player, proprio, monitor = _AddDemonstrator(builder, plant, task, task_obj, task_scene, tool_body, seed, rate,
                                                speed)
    builder.Connect(player.get_output_port(), targets.get_input_port())
    builder.ExportOutput(proprio.get_output_port(), "X_TaskTool")
    builder.ExportOutput(player.get_output_port(), "X_TaskTool_commanded")
    images = _AddHumanCameras(builder, plant, scene_graph, cameras, mounts, frame_rate or rate)
    visualizer = None
    if meshcat is not None:
        visualizer = MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat,
                                                    MeshcatVisualizerParams(role=Role.kIllustration))
    diagram = builder.Build()
    return HumanStation(diagram=diagram, plant=plant, task=task_obj, episode=episode, task_scene=task_scene,
                        monitor=monitor, tool_body=tool_body, hand_body=hand_body, cameras=cameras, images=images,
                        camera_bodies=[m.end_body for m in mounts], X_WTask=X_WTASK, X_ToolHand=X_ToolHand_,
                        look=look, visualizer=visualizer, hand_chain=chain)


def _AddTool(plant: MultibodyPlant, parser, tool: str, tool_visual):
    """The free tool body: its own model, or with `tool_visual` a scanned mesh as what cameras see (the model's
    collisions stay)."""
    if tool_visual is None:
        (tool_instance,) = parser.AddModels(url=tool_model_url(tool))
        return plant.GetBodyByName(tool, tool_instance)
    (tool_instance,) = parser.AddModelsFromString(tool_sdf_without_visuals(tool), "sdf")
    tool_body = plant.GetBodyByName(tool, tool_instance)
    add_scanned_visual(plant, tool_body, tool_visual)
    return tool_body


def _AddHandControl(builder: DiagramBuilder, plant: MultibodyPlant, chain, X_WHand0, X_ToolHand_):
    """Hand targets from the demonstrator's X_TaskTool -> PD set points of the arm chain; returns the targets."""
    targets = builder.AddNamedSystem("hand_targets", HandTargets(X_WHand0, X_WTASK, X_ToolHand_))
    interpolator = builder.AddNamedSystem("hand_set_points", StateInterpolatorWithDiscreteDerivative(6, 0.002, True))
    builder.Connect(targets.get_output_port(), interpolator.get_input_port())
    builder.Connect(interpolator.get_output_port(), plant.get_desired_state_input_port(chain.instance))
    zero = builder.AddNamedSystem("hand_zero_actuation", ConstantVectorSource(np.zeros(6)))
    builder.Connect(zero.get_output_port(), plant.get_actuation_input_port(chain.instance))
    return targets


def _AddCameraWobble(builder: DiagramBuilder, plant: MultibodyPlant, cameras, mounts, seed: int) -> None:
    """A hand-held camera's mount sways with band-limited noise (amplitude wobble_deg; 5 mm per degree)."""
    for camera, mount in zip(cameras, mounts):
        if not mount.axes:
            continue
        sway = {a: AxisMotion(amplitude=camera.wobble_deg * (0.005 if a in "xyz" else 1.0)) for a in WOBBLE_AXES}
        profile = DisturbanceProfile(Disturbance(kind="noise", axes=sway, band=[0.3, 1.5]), WOBBLE_AXES, seed + 17)
        DriveChain(builder, plant, mount, profile, f"{camera.name}_wobble", f"{camera.name}_zero_actuation")


def _AddDemonstrator(builder: DiagramBuilder, plant: MultibodyPlant, task: str, task_obj, task_scene, tool_body,
                     seed: int, rate: float, speed: float):
    """The task's oracle as the person's intent, closed on the tool's measured pose, and the success monitor.
    Returns (player, proprio, monitor)."""
    robot_scenario = scenario_for(task, "ur5e")  # the task's action chunking (a flip needs 20 ms actions)
    source = DemonstratorSource(task_obj, seed, robot_scenario.policy.chunk_steps, robot_scenario.policy.chunk_dt,
                                speed)
    player = builder.AddNamedSystem("action_chunk_player", ActionChunkPlayer(source, 1.0 / rate))
    proprio = builder.AddSystem(ToolPoseInTask(plant, tool_body, X_WTASK))
    builder.Connect(plant.get_body_poses_output_port(), proprio.get_input_port())
    builder.Connect(proprio.get_output_port(), player.GetInputPort("X_TaskTool_measured"))
    return player, proprio, AddTaskMonitors(builder, plant, task_obj, task_scene, X_WTASK, player)


def _AddHumanCameras(builder: DiagramBuilder, plant: MultibodyPlant, scene_graph, cameras, mounts, rate: float):
    """Each camera's colour and label renders sampled together at `rate`; returns the CameraImage systems."""
    images = []
    if cameras:
        scene_graph.AddRenderer(_RENDERER, MakeRenderEngineVtk(RenderEngineVtkParams()))
    for camera, mount in zip(cameras, mounts):
        frame = plant.GetBodyFrameIdOrThrow(mount.end_body.index())
        size = (camera.width + 2 * camera.pad, camera.height + 2 * camera.pad)  # a lens warps it to the image's
        image = builder.AddNamedSystem(f"{camera.name}_image", CameraImage(*size, 1.0 / rate))
        renders = (("color_image", camera.render_info(), "sensor"), ("label_image", camera.label_info(), "labels"))
        for port, info, suffix in renders:
            core = RenderCameraCore(_RENDERER, info, ClippingRange(0.01, 10.0), RigidTransform())
            sensor = builder.AddNamedSystem(f"{camera.name}_{suffix}", RgbdSensor(
                frame, RigidTransform(), ColorRenderCamera(core), DepthRenderCamera(core, DepthRange(0.02, 9.0))))
            builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())
            builder.Connect(sensor.GetOutputPort(port), image.GetInputPort(port))
        images.append(image)
    return images
