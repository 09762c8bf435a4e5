"""The paper's scanned hammer as the demonstrator's tool: laid into the hammer's frame by registration."""


import numpy as np
import pytest

from tests.reference import reference
from tia_drake.human.scanned_tool import align_scan, tool_sdf_without_visuals
from tia_drake.perception.silhouette import MeshModel
from tia_drake.perception.tool_model import load_tool_mesh, load_tool_model

SCAN = reference("hammer_scan")
NO_SCAN = "set TIA_REFERENCE to a folder with hammer_scan/ (the paper's scanned hammer)"


def test_the_tool_without_its_look_keeps_its_collisions():
    sdf = tool_sdf_without_visuals("hammer")
    assert "<visual" not in sdf and sdf.count("<collision") == 2 and "<inertial>" in sdf


@pytest.mark.skipif(not (SCAN / "textured_mesh.obj").is_file(), reason=NO_SCAN)
def test_the_scan_is_laid_along_the_hammer_and_its_texture_gives_colours():
    visual = align_scan("hammer", SCAN / "textured_mesh.obj", SCAN / "image2.jpg")
    assert visual.rms_m < 0.004  # a claw hammer on a claw-less one: the handles and heads coincide
    R = visual.X_ToolVisual[:3, :3]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-9)
    assert np.linalg.det(R) == pytest.approx(1.0)  # rigid: no reflection, no scale
    scan_axis = MeshModel.from_trimesh(load_tool_mesh(SCAN / "textured_mesh.obj")).long_axis
    assert abs((R @ scan_axis)[0]) > 0.97  # the scan's handle along the tool's x (its handle)
    assert visual.mesh.is_file() and visual.texture.suffix == ".png"  # renderable copies, outside the project
    colours = load_tool_model(SCAN / "textured_mesh.obj", texture=SCAN / "image2.jpg").colours
    assert len(colours) == 3 and max(np.ptp(np.array(colours), axis=0)) > 0.2  # more than one flat grey
