"""The tools: their models under models/tools/<name>/ and their robot mounts X_ToolEef."""

from dataclasses import dataclass, field

import numpy as np
import trimesh
from pydrake.common.schema import Transform
from pydrake.math import RigidTransform

from tia_drake import MODELS_DIR
from tia_drake.config import ConfigError, load_config


@dataclass
class ToolSpec:
    description: str = ""  # what the tool is
    frame: str = ""  # where the tool frame sits and how its axes point
    mass: float = 0.0  # kg (from the generated model)
    X_ToolEef: dict[str, Transform] = field(default_factory=dict)  # robot name -> flange pose in the tool frame


def available_tools() -> list[str]:
    """The folders of models/tools that hold a tool.yaml."""
    return sorted(p.parent.name for p in (MODELS_DIR / "tools").glob("*/tool.yaml"))


def get_tool(name: str) -> ToolSpec:
    if name not in available_tools():
        raise ConfigError(f"unknown tool {name!r}; expected one of {available_tools()}")
    return load_config(ToolSpec, path=MODELS_DIR / "tools" / name / "tool.yaml")


def tool_model_url(name: str) -> str:
    return f"package://tia_drake/tools/{name}/{name}.sdf"


def X_ToolEef_for(name: str, robot: str) -> RigidTransform:
    spec = get_tool(name)
    if robot not in spec.X_ToolEef:
        raise ConfigError(f"tool {name!r} has no mount for robot {robot!r} (models/tools/{name}/tool.yaml)")
    return spec.X_ToolEef[robot].GetDeterministicValue()


def tool_part_vertices(name: str, part: str):
    """[N, 3] vertices of one part's mesh in the tool frame (the tool's shape is known to whoever uses it)."""

    path = MODELS_DIR / "tools" / name / f"{part}.obj"
    if not path.is_file():
        raise ConfigError(f"{path}: no mesh for part {part!r} of tool {name!r}")
    return np.asarray(trimesh.load(path, force="mesh").vertices)
