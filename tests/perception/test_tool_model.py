"""The tool mesh is read in metres; a mesh in millimetres is detected and said so."""


import numpy as np
import pytest

from tests.reference import reference
from tia_drake import MODELS_DIR
from tia_drake.perception.task_frame import PerceptionError
from tia_drake.perception.tool_model import load_tool_mesh

SCAN = reference("hammer_scan", "textured_mesh.obj")
NO_SCAN = "set TIA_REFERENCE to a folder with hammer_scan/ (the paper's scanned hammer)"


def test_a_tool_folder_and_its_millimetre_copy(tmp_path):
    hammer = load_tool_mesh(MODELS_DIR / "tools" / "hammer")  # its part meshes
    assert 0.25 < hammer.extents.max() < 0.35  # a 30 cm hammer
    in_mm = hammer.copy()
    in_mm.apply_scale(1000.0)
    in_mm.export(tmp_path / "hammer_mm.stl")
    with pytest.raises(PerceptionError, match="in millimetres, not metres"):
        load_tool_mesh(tmp_path / "hammer_mm.stl")
    rescaled = load_tool_mesh(tmp_path / "hammer_mm.stl", scale=0.001)
    np.testing.assert_allclose(rescaled.extents, hammer.extents, rtol=1e-6)


def test_missing_and_unreadable_meshes_fail_in_one_line(tmp_path):
    with pytest.raises(PerceptionError, match="no tool mesh found"):
        load_tool_mesh(tmp_path / "nothing.obj")
    (tmp_path / "empty").mkdir()
    with pytest.raises(PerceptionError, match="no tool mesh found"):
        load_tool_mesh(tmp_path / "empty")
    (tmp_path / "blank.obj").write_text("# nothing\n")
    with pytest.raises(PerceptionError, match="no faces|cannot read|not a mesh"):
        load_tool_mesh(tmp_path / "blank.obj")


@pytest.mark.skipif(not SCAN.is_file(), reason=NO_SCAN)
def test_the_papers_scanned_hammer_is_in_metres():
    scan = load_tool_mesh(SCAN)
    assert 0.2 < scan.extents.max() < 0.3 and len(scan.faces) > 10000
