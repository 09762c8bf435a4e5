"""The project's own robot and tool models."""

import re

import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant

from tests.reference import reference
from tia_drake import MODELS_DIR
from tia_drake.robots import ROBOTS
from tia_drake.station import MakeControlPlant, MakeParser
from tia_drake.tools import X_ToolEef_for, available_tools, get_tool

REFERENCE_GEN3 = reference("kinova_gen3", "kinova_gen3_7dof.urdf")


def _reference_gen3_plant() -> MultibodyPlant:
    # Kinematics only: its STL meshes are not needed to compare forward kinematics.
    text = re.sub(r"<(visual|collision)>.*?</\1>", "", REFERENCE_GEN3.read_text(), flags=re.S)
    plant = MultibodyPlant(0.0)
    MakeParser(plant).AddModelsFromString(text, "urdf")
    plant.Finalize()
    return plant


def test_gen3_forward_kinematics_matches_kinova_reference():
    if not REFERENCE_GEN3.is_file():
        pytest.skip("set TIA_REFERENCE to a folder with kinova_gen3/ (Kinova's Gen3 URDF)")
    ours = MultibodyPlant(0.0)
    (instance,) = MakeParser(ours).AddModels(str(MODELS_DIR / "robots" / "gen3" / "gen3.urdf"))
    ours.WeldFrames(ours.world_frame(), ours.GetFrameByName("base_link", instance))
    ours.Finalize()
    ref = _reference_gen3_plant()
    assert ours.num_positions() == ref.num_positions() == 7
    ours_context, ref_context = ours.CreateDefaultContext(), ref.CreateDefaultContext()
    rng = np.random.default_rng(0)
    lower = np.maximum(ref.GetPositionLowerLimits(), -np.pi)
    upper = np.minimum(ref.GetPositionUpperLimits(), np.pi)
    worst_mm, worst_deg = 0.0, 0.0
    for _ in range(100):
        q = rng.uniform(lower, upper)
        ours.SetPositions(ours_context, q)
        ref.SetPositions(ref_context, q)
        X_ours = ours.CalcRelativeTransform(ours_context, ours.GetFrameByName("base_link"),
                                            ours.GetFrameByName("tool0"))
        X_ref = ref.CalcRelativeTransform(ref_context, ref.GetFrameByName("Base_Link"),
                                          ref.GetFrameByName("EndEffector_Link"))
        worst_mm = max(worst_mm, 1000 * np.linalg.norm(X_ours.translation() - X_ref.translation()))
        angle = X_ours.rotation().InvertAndCompose(X_ref.rotation()).ToAngleAxis().angle()
        worst_deg = max(worst_deg, np.degrees(angle))
    assert worst_mm < 0.5 and worst_deg < 0.05, (worst_mm, worst_deg)


def test_gen3_urdf_is_what_the_generator_writes():
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_gen3", MODELS_DIR / "robots" / "gen3" / "make_gen3_urdf.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.make_urdf() == (MODELS_DIR / "robots" / "gen3" / "gen3.urdf").read_text()


def test_every_tool_has_normals_and_mounts_for_both_robots():
    assert set(available_tools()) >= {"hammer", "spoon", "hook", "golf_club", "pan_large", "pan_medium", "pan_small",
                                      "pan_tiny", "pan_square"}
    for tool in available_tools():
        spec = get_tool(tool)
        assert spec.mass > 0.1 and spec.frame
        for obj in (MODELS_DIR / "tools" / tool).glob("*.obj"):
            text = obj.read_text()
            assert "\nvn " in text, f"{obj} has no normals (the VTK renderer needs them)"
        for robot in ROBOTS:
            X = X_ToolEef_for(tool, robot)
            # The flange's z axis points along the handle into the tool (-x of the tool frame).
            np.testing.assert_allclose(X.rotation().matrix()[:, 2], [-1, 0, 0], atol=1e-12)


@pytest.mark.parametrize("robot", sorted(ROBOTS))
@pytest.mark.parametrize("tool", ["hammer", "spoon", "hook", "golf_club", "pan_large", "pan_medium", "pan_small",
                                  "pan_tiny", "pan_square"])
def test_every_robot_holds_every_tool_at_its_mount(robot, tool):
    spec = ROBOTS[robot]
    X_ToolEef = X_ToolEef_for(tool, robot)
    plant = MakeControlPlant(spec, tool, X_ToolEef)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, np.array(spec.home))
    X_EefTool = plant.CalcRelativeTransform(context, plant.GetFrameByName(spec.flange), plant.GetFrameByName(tool))
    np.testing.assert_allclose(X_EefTool.GetAsMatrix4(), X_ToolEef.inverse().GetAsMatrix4(), atol=1e-12)
    assert plant.CalcTotalMass(context) > 5.0


def test_task_scenes_are_what_the_generator_writes_and_parse():
    import importlib.util
    import re
    import sys

    spec = importlib.util.spec_from_file_location("make_scenes", MODELS_DIR / "scenes" / "make_scenes.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["make_scenes"] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    import trimesh

    def signed_zeros_alike(text: str) -> str:  # -0 and 0 are one normal; installs differ in which they write
        return re.sub(r"-(0\.0+)(?=\s)", r"\1", text)

    for name, make in module.MESHES.items():
        written = trimesh.exchange.obj.export_obj(make(), include_normals=True, include_texture=False)
        assert signed_zeros_alike(written) == signed_zeros_alike((MODELS_DIR / "scenes" / name).read_text()), name
    import cv2

    for name, make in module.FILES.items():  # the ChArUco board's texture (compared as pixels) and quad
        data, path = make(), MODELS_DIR / "scenes" / name
        if name.endswith(".png"):
            decode = lambda b: cv2.imdecode(np.frombuffer(b, np.uint8), cv2.IMREAD_UNCHANGED)  # noqa: E731
            np.testing.assert_array_equal(decode(data), decode(path.read_bytes()))
        else:
            assert data == path.read_text(), name
    for name, make in module.SCENES.items():
        assert make() == (MODELS_DIR / "scenes" / f"{name}.sdf").read_text(), name
        plant = MultibodyPlant(0.001)
        MakeParser(plant).AddModels(url=f"package://tia_drake/scenes/{name}.sdf")
        plant.Finalize()
        assert plant.num_bodies() > 1
