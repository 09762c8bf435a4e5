"""A scanned tool as the demonstrator's visible tool: the paper's scanned hammer in the hand.

The scan replaces the tool's visual geometry; its collision geometry (which drives the nail) stays
the project's tool. The scan's own frame is arbitrary, so it is laid into the tool frame by
registering the tool's surface to the scan (perception.registration, rigid, no hint): X_ToolVisual.
The recorder writes X_ToolVisual into ground_truth.npz, so a tracker given the scan (the only model
a user of a real recording has) is scored against X_TaskTool · X_ToolVisual.
"""

from __future__ import annotations

import re
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh
from PIL import Image
from pydrake.geometry import GeometryInstance, IllustrationProperties, Mesh, PerceptionProperties, Rgba
from pydrake.math import RigidTransform

from tia_drake import MODELS_DIR
from tia_drake.perception.registration import SurfaceModel, register
from tia_drake.perception.tool_model import load_tool_mesh


@dataclass(frozen=True)
class ScannedVisual:
    source: Path  # the scan as given (perception reads this one)
    source_texture: Path | None  # its texture image as given (a scan's .mtl may be missing or misnamed)
    mesh: Path  # a renderable copy of the scan (with normals), in metres
    texture: Path | None  # the texture as a PNG for the renderer
    X_ToolVisual: np.ndarray  # 4x4: the scan's frame in the tool frame
    rms_m: float  # of the registration (how far the tool's surface lies from the scan's)


def align_scan(tool: str, mesh: str | Path, texture: str | Path | None = None) -> ScannedVisual:
    """Registers `tool`'s own surface to the scan and returns where the scan sits in the tool frame."""
    scan = load_tool_mesh(mesh)
    ours = load_tool_mesh(MODELS_DIR / "tools" / tool)
    points = trimesh.sample.sample_surface(ours, 3000, seed=0)[0]
    found = register(SurfaceModel(scan), points, keep=0.7)  # shapes differ (a claw): fit the common part
    copy = renderable_copy(mesh)
    return ScannedVisual(Path(mesh).resolve(), None if texture is None else Path(texture).resolve(), copy,
                         None if texture is None else png_texture(texture, copy.parent),
                         np.linalg.inv(found.X_ModelPoints), found.rms)


def png_texture(texture: str | Path, folder: Path, side: int = 1024) -> Path:
    """The texture as a PNG (Drake's renderer reads PNG only), at most `side` pixels square: the tool
    covers a few dozen pixels of a frame."""

    path = folder / "texture.png"
    image = Image.open(texture).convert("RGB")
    image.thumbnail((side, side))
    image.save(path)
    return path


def renderable_copy(mesh: str | Path) -> Path:
    """The scan re-written with vertex normals and its UVs (Drake's renderer needs normals; scans often
    lack them) into a temporary folder outside the project, left for the process's lifetime."""

    loaded = trimesh.load(mesh, force="mesh", process=False)
    folder = Path(tempfile.mkdtemp(prefix="tia_scan_"))
    path = folder / "scan.obj"
    text = trimesh.exchange.obj.export_obj(loaded, include_normals=True, include_texture=True, write_texture=False,
                                           return_texture=False)
    path.write_text("\n".join(line for line in text.splitlines() if not line.startswith(("mtllib", "usemtl"))) + "\n")
    return path


def tool_sdf_without_visuals(tool: str) -> str:
    """The tool's SDF with its <visual> elements taken out (its collisions are primitives)."""
    text = (MODELS_DIR / "tools" / tool / f"{tool}.sdf").read_text()
    return re.sub(r"\s*<visual\b.*?</visual>", "", text, flags=re.S)


def add_scanned_visual(plant, body, visual: ScannedVisual) -> None:
    """Registers the scan on `body` as its visual geometry for illustration and for cameras (the plant
    adds the body's render label, as for parsed visuals)."""
    instance = GeometryInstance(RigidTransform(visual.X_ToolVisual), Mesh(str(visual.mesh)), "scan")
    for properties, setter in ((IllustrationProperties(), instance.set_illustration_properties),
                               (PerceptionProperties(), instance.set_perception_properties)):
        if visual.texture is not None and isinstance(properties, PerceptionProperties):  # (meshcat ignores maps)
            properties.AddProperty("phong", "diffuse_map", str(visual.texture))
        else:
            properties.AddProperty("phong", "diffuse", Rgba(0.6, 0.6, 0.6, 1.0))
        setter(properties)
    plant.RegisterVisualGeometry(body, instance)
