"""The tool's 3-D model as perception reads it: one mesh file (OBJ, PLY, STL) or a folder of part
meshes, in metres, in the tool's own frame.

Scans often come in millimetres. A mesh several metres across is not a hand tool: it is refused
with a message that says so, and `scale` (0.001 for millimetres) rescales a mesh the caller knows.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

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
