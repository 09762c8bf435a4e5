"""Perception reads files only: importing any of its modules must not load the simulator's systems,
plant or geometry (pydrake.math is allowed), so it runs unchanged on real recordings."""

import pkgutil
import subprocess
import sys

import tia_drake.perception

FORBIDDEN = ("pydrake.systems", "pydrake.multibody", "pydrake.geometry")


def test_perception_modules_do_not_import_the_simulator():
    modules = [f"tia_drake.perception.{m.name}" for m in pkgutil.iter_modules(tia_drake.perception.__path__)]
    assert modules, "no perception modules found"
    for module in modules:  # each in a fresh interpreter: what it pulls in, not what the tests loaded
        code = (f"import sys, {module}; bad = sorted(m for m in sys.modules if m.startswith({FORBIDDEN!r})); "
                "print(' '.join(bad))")
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
        assert out == "", f"{module} imports {out}"
