"""The station's cameras: each on a shaking mount, rendered, sampled, optionally stabilised, then masked.

::

    DisturbanceSource ─► mount joints ─► RgbdSensor ─► CameraImage ─► [ViewStabiliser] ─► EmbodimentMasker
                                                                ▲ X_TaskCamera (CameraPoseInTask), when stabilised

Every camera exports ``<name>_rgb`` (what it sees) and ``<name>_masked_rgb`` (the embodiment blacked out).
"""

from dataclasses import dataclass

import numpy as np
from pydrake.geometry import (
    ClippingRange,
    ColorRenderCamera,
    DepthRange,
    DepthRenderCamera,
    MakeRenderEngineVtk,
    Mesh,
    PerceptionProperties,
    RenderCameraCore,
    RenderEngineVtkParams,
    RenderLabel,
    Rgba,
    Role,
)
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.sensors import CameraInfo, RgbdSensor

from tia_drake.disturbance import DisturbanceProfile
from tia_drake.frames import camera_look_at
from tia_drake.robots import RobotSpec
from tia_drake.scenario import CAMERA_AXES, CameraScenario, Scenario
from tia_drake.shaking import AddShakingChain, DriveChain, ShakingChain
from tia_drake.systems.camera_image import CameraImage
from tia_drake.systems.embodiment_masker import EmbodimentMasker
from tia_drake.systems.relative_pose import CameraPoseInTask
from tia_drake.systems.view_stabiliser import ViewStabiliser, padded_fov_y, stabilising_pad

RENDERER = "vtk"
CAMERA_LEAD_S = 1e-3  # the robot's cameras sample this long before each multiple of their period
_TRANSLATIONS = ("x", "y", "z")


@dataclass
class CameraMount:
    """A camera's place in the plant, before the plant is finalised."""

    camera: CameraScenario
    chain: ShakingChain
    X_EndCamera: RigidTransform  # the camera in the mount's last body
    X_WCamera: RigidTransform  # the nominal (unshaken) camera pose


@dataclass
class CameraHandles:
    name: str
    sensor: RgbdSensor
    image: CameraImage
    masker: EmbodimentMasker
    chain: ShakingChain
    X_WCamera_nominal: RigidTransform
    stabiliser: ViewStabiliser | None = None  # between image and masker when the camera is stabilised


def AddCameraMounts(plant: MultibodyPlant, scenario: Scenario, X_WTask: RigidTransform) -> list[CameraMount]:
    """One shaking chain per camera (joints only on its disturbed axes), rooted at its optical centre."""
    mounts = []
    for camera in scenario.cameras:
        X_WCamera = X_WTask @ camera_look_at(camera.eye, camera.target)
        axes = tuple(a for a in CAMERA_AXES if a in camera.disturbance.axes) \
            if camera.disturbance.kind != "none" else ()
        # shaken about the task-frame axes through the optical centre
        X_WRoot = RigidTransform(X_WTask.rotation(), X_WCamera.translation())
        chain = AddShakingChain(plant, f"{camera.name}_mount", plant.world_frame(), X_WRoot, axes,
                                [1e4 if a in _TRANSLATIONS else 200.0 for a in axes],
                                [200.0 if a in _TRANSLATIONS else 2.0 for a in axes], link_mass=0.2, end_mass=0.2)
        plant.set_gravity_enabled(chain.instance, False)
        mounts.append(CameraMount(camera, chain, X_WRoot.InvertAndCompose(X_WCamera), X_WCamera))
    return mounts


def CameraCores(camera: CameraScenario, pad: int = 0):
    """Render cameras `pad` pixels wider each side than the camera's view, at the view's focal length."""
    k = camera.supersample
    info = CameraInfo(width=(camera.width + 2 * pad) * k, height=(camera.height + 2 * pad) * k,
                      fov_y=np.radians(padded_fov_y(camera.height, camera.fov_y, pad) if pad else camera.fov_y))
    core = RenderCameraCore(RENDERER, info, ClippingRange(0.01, 10.0), RigidTransform())
    return ColorRenderCamera(core, show_window=False), DepthRenderCamera(core, DepthRange(0.02, 8.0))


def AddCameras(builder: DiagramBuilder, plant: MultibodyPlant, scene_graph, scenario: Scenario, robot: RobotSpec,
               robot_instance, mounts: list[CameraMount], embodiment_labels: list[int],
               X_WTask: RigidTransform) -> list[CameraHandles]:
    """The renderer, then each mount's camera systems, exporting ``<name>_rgb`` and ``<name>_masked_rgb``."""
    if mounts:
        if robot.camera_geometry == "collision":
            RenderArmWithCollisionMeshes(plant, scene_graph, robot_instance)
        scene_graph.AddRenderer(RENDERER, MakeRenderEngineVtk(RenderEngineVtkParams()))
    return [_AddCamera(builder, plant, scene_graph, scenario, mount, embodiment_labels, X_WTask) for mount in mounts]


def _AddCamera(builder: DiagramBuilder, plant: MultibodyPlant, scene_graph, scenario: Scenario, mount: CameraMount,
               embodiment_labels: list[int], X_WTask: RigidTransform) -> CameraHandles:
    camera, chain, X_EndCamera = mount.camera, mount.chain, mount.X_EndCamera
    profile = DisturbanceProfile(camera.disturbance, chain.axes, scenario.seed + 1000)
    if chain.axes:  # a still camera's mount is welded: no joints to drive
        DriveChain(builder, plant, chain, profile, f"{camera.name}_disturbance", f"zero_actuation_{camera.name}")
    X_TaskView = X_WTask.InvertAndCompose(mount.X_WCamera)
    pad = stabilising_pad(camera.width, camera.height, camera.fov_y, X_TaskView.rotation(), profile.bounds()) \
        if camera.stabilise else 0
    color, depth = CameraCores(camera, pad)
    sensor = builder.AddNamedSystem(f"{camera.name}_sensor", RgbdSensor(
        plant.GetBodyFrameIdOrThrow(chain.end_body.index()), X_EndCamera, color, depth))
    builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())
    period = 1.0 / (camera.rate if camera.rate > 0 else scenario.policy.rate)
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
    return CameraHandles(camera.name, sensor, image, masker, chain, mount.X_WCamera, stabiliser)


def RenderArmWithCollisionMeshes(plant: MultibodyPlant, scene_graph, robot_instance) -> None:
    """Policy cameras see the arm through its collision geometry.

    Every robot pixel is masked before a policy sees it, so only the arm's silhouette matters, and the UR5e's
    collision meshes cover its visual meshes with a tenth of their triangles (a slightly generous mask, far
    cheaper to render). Meshcat keeps the full visual meshes (illustration role).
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
