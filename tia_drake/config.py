"""The one way configs are read and checked: scenarios, policy recipes, tool specs and pipeline requests.

Every config is a dataclass with a ``validate()`` that raises ``ConfigError`` naming the field and what was
expected. ``load_config`` reads YAML or JSON (JSON is YAML) into the dataclass with Drake's
``yaml_load_typed`` (unknown keys and wrong types rejected), rejects non-finite numbers anywhere in it, then
validates it, prefixing any error with the file's name.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import TypeVar

import numpy as np
from pydrake.common.yaml import yaml_load_typed

from tia_drake.errors import TiaError

T = TypeVar("T")


class ConfigError(TiaError, ValueError):
    """A config file or value is wrong; the message names the file or field."""


def check(ok: bool, name: str, expected: str, got) -> None:
    """Raises ConfigError `name: expected ..., got ...` unless `ok`."""
    if not ok:
        raise ConfigError(f"{name}: expected {expected}, got {got!r}")


def non_finite_field(value, name: str = "") -> tuple[str, float] | None:
    """(dotted name, value) of the first NaN or infinite number in `value` (dataclasses, Drake's schema structs,
    lists, dicts, arrays), or None."""
    if isinstance(value, float):
        return None if math.isfinite(value) else (name, value)
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        items = ((f".{f.name}", getattr(value, f.name)) for f in dataclasses.fields(value))
    elif hasattr(type(value), "__fields__"):  # Drake's schema structs (MultibodyPlantConfig, Transform)
        items = ((f".{f.name}", getattr(value, f.name)) for f in type(value).__fields__)
    elif isinstance(value, dict):
        items = ((f".{k}", v) for k, v in value.items())
    elif isinstance(value, (list, tuple)):
        items = ((f"[{i}]", v) for i, v in enumerate(value))
    else:
        return None
    for key, item in items:
        found = non_finite_field(item, f"{name}{key}".lstrip("."))
        if found is not None:
            return found
    return None


def check_finite(config) -> None:
    """Raises ConfigError naming the first non-finite number of `config`."""
    found = non_finite_field(config)
    if found is not None:
        raise ConfigError(f"{found[0]}: expected a finite number, got {found[1]!r}")


def load_config(schema: type[T], path: str | Path | None = None, text: str | None = None,
                where: str | None = None) -> T:
    """Reads a YAML or JSON file (or `text`, called `where` in errors) into `schema`, with one clear error for any
    problem."""
    where = where or (str(path) if path is not None else "<config text>")
    kind = "JSON" if Path(where).suffix == ".json" else "YAML"
    if path is not None:
        path = Path(path)
        if not path.is_file():
            raise ConfigError(f"{where}: file not found (expected a {kind} {schema.__name__} file)")
        try:
            text = path.read_text()
        except (OSError, UnicodeDecodeError) as e:
            raise ConfigError(f"{where}: cannot read it ({e})") from None
    try:
        config = yaml_load_typed(schema=schema, data=text or "{}")
    except TiaError as e:  # a dataclass that validates on construction
        raise ConfigError(f"{where}: {e}") from None
    except Exception as e:  # unknown keys, wrong types and syntax errors all land here
        message = str(e).strip()
        first = message.splitlines()[0] if message else type(e).__name__
        raise ConfigError(f"{where}: invalid {schema.__name__} {kind}: {first}") from None
    try:
        if hasattr(config, "validate"):  # every validate() checks finiteness first, for configs built in code too
            config.validate()
        else:
            check_finite(config)
    except TiaError as e:
        raise ConfigError(f"{where}: {e}") from None
    return config
