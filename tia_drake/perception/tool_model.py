"""The tool's 3-D model as perception reads it: one mesh file (OBJ, PLY, STL) or a folder of part
meshes, in metres, in the tool's own frame, and the colours its surface shows.

Colours come from the model itself: a folder with an SDF gives each part's diffuse colour (the
project's generated tools), a textured or coloured mesh its texture's dominant colours (a scan).

Scans often come in millimetres. A mesh several metres across is not a hand tool: it is refused
with a message that says so, and `scale` (0.001 for millimetres) rescales a mesh the caller knows.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import trimesh
from PIL import Image

from tia_drake.perception.task_frame import PerceptionError

LARGEST_TOOL_M = 2.0  # no hand tool is longer


def load_tool_mesh(path: str | Path, scale: float | None = None) -> trimesh.Trimesh:
    """The tool mesh in metres; `scale` multiplies the file's coordinates (e.g. 0.001 from millimetres)."""
    path = Path(path)
    kinds = (".obj", ".ply", ".stl")
    files = sorted(p for p in path.iterdir() if p.suffix.lower() in kinds) if path.is_dir() else [path]
    if not files or not all(f.is_file() for f in files):
        raise PerceptionError(f"{path}: no tool mesh found (expected an .obj, .ply or .stl file, or a folder of them)")
    try:
        mesh = trimesh.util.concatenate([trimesh.load(f, force="mesh") for f in files])
    except (ValueError, IndexError, KeyError) as e:
        raise PerceptionError(f"{path}: not a mesh trimesh can read ({e})") from None
    if len(mesh.faces) == 0:
        raise PerceptionError(f"{path}: the mesh has no faces")
    if scale is not None:
        mesh.apply_scale(float(scale))
    extent = float(np.max(mesh.extents))
    if extent > LARGEST_TOOL_M:
        unit = "millimetres" if 20.0 < extent < 2000.0 else "unknown units"
        raise PerceptionError(f"{path}: the mesh is {extent:.4g} units across, so it is in {unit}, not metres "
                              f"(pass scale=0.001 for millimetres)")
    return mesh


@dataclass(frozen=True)
class ToolModel:
    mesh: trimesh.Trimesh  # metres, tool frame
    colours: tuple[tuple[float, float, float], ...]  # the surface's albedo colours, RGB in [0, 1]
    # How a person holds it, where the model's frame says so: (the grip's end, tool frame; the unit
    # direction the forearm leaves it towards). The project's tools follow models/tools/make_tools.py's
    # convention (+x along the handle to the grip end, +z the working normal), so the hand comes from
    # -z beyond the handle's end; a scan in its own frame says nothing (None).
    held: tuple[np.ndarray, np.ndarray] | None = None
    # Whether `colours` are all the colours the surface has (an SDF's materials), not a texture's dominant few:
    # only then does a pixel of another colour say it is not the tool (food in a spoon's bowl).
    colours_complete: bool = False


def _sdf_colours(folder: Path) -> list[tuple[float, float, float]]:
    colours = []
    for sdf in sorted(folder.glob("*.sdf")):
        try:
            root = ET.parse(sdf).getroot()
        except ET.ParseError as e:
            raise PerceptionError(f"{sdf}: not readable XML ({e})") from None
        for diffuse in root.iter("diffuse"):
            rgb = tuple(float(v) for v in diffuse.text.split()[:3])
            if rgb not in colours:
                colours.append(rgb)
    return colours


def _mesh_colours(path: Path, texture: Path | None = None, count: int = 3) -> list[tuple[float, float, float]]:
    """The `count` dominant colours of a textured or vertex-coloured mesh (none for a plain one);
    `texture` names the image for the mesh's UVs when its material does not (or names it wrongly)."""
    try:
        mesh = trimesh.load(path, force="mesh", process=False)
        uv = getattr(mesh.visual, "uv", None)
        if texture is not None and uv is not None:
            image = np.asarray(Image.open(texture).convert("RGB"))
            h, w = image.shape[:2]
            rgb = image[np.clip(((1 - uv[:, 1] % 1) * h).astype(int), 0, h - 1),
                        np.clip((uv[:, 0] % 1 * w).astype(int), 0, w - 1)].astype(float) / 255.0
        else:
            rgb = np.asarray(mesh.visual.to_color().vertex_colors, float)[:, :3] / 255.0
    except (AttributeError, ValueError, IndexError, OSError):
        return []
    if len(rgb) < count or np.ptp(rgb, axis=0).max() < 0.02:
        return []  # one flat colour (trimesh's default grey when the mesh carries none)
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 1e-3)
    cv2.setRNGSeed(0)
    _, _, centres = cv2.kmeans(rgb.astype(np.float32), count, None, criteria, 3, cv2.KMEANS_PP_CENTERS)
    return [tuple(float(c) for c in centre) for centre in centres]


def load_tool_model(path: str | Path, scale: float | None = None, texture: str | Path | None = None) -> ToolModel:
    """The tool mesh (see load_tool_mesh) and its colours; a model without colours is refused."""
    path = Path(path)
    mesh = load_tool_mesh(path, scale)
    if texture is not None and not Path(texture).is_file():
        raise PerceptionError(f"{texture}: texture image not found")
    colours = _sdf_colours(path) if path.is_dir() else _mesh_colours(path, None if texture is None else Path(texture))
    if not colours:
        raise PerceptionError(f"{path}: the tool model has no colours (expected an SDF with <diffuse> materials "
                              f"beside the part meshes, or a textured mesh)")
    held = None
    if path.is_dir() and (path / "tool.yaml").is_file():  # one of the project's tools: its frame convention
        end = mesh.vertices[mesh.vertices[:, 0] > mesh.vertices[:, 0].max() - 0.02]  # the handle's last 2 cm
        held = (end.mean(axis=0), np.array([0.0, 0.0, -1.0]))
    return ToolModel(mesh, tuple(colours), held, colours_complete=path.is_dir())
