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


def test_cutting_a_policy_view_does_not_load_the_simulator():
    """Not only importing: the policy view's warp (run on every dataset frame) computes its camera itself."""
    code = ("import sys, numpy as np; from tia_drake.perception.policy_view import PolicyView, policy_view_image; "
            "K = np.array([[500.0, 0, 319.5], [0, 500.0, 239.5], [0, 0, 1]]); "
            "X = np.eye(4); X[:3, 3] = [0.3, -0.4, 0.5]; "
            "policy_view_image(np.zeros((480, 640, 3), np.uint8), K, X, PolicyView((0.0, 0.0, 0.1), 27.0)); "
            f"print(' '.join(sorted(m for m in sys.modules if m.startswith({FORBIDDEN!r}))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "", f"cutting a policy view imports {out}"
