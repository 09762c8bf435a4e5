"""`tia experiment smoothness`: how direct and how smooth a policy's tool paths are, a human-video policy's
against another's (a robot-demonstration policy, or the task's scripted demonstrator).

Per episode, from the tool's task-frame path that `tia evaluate` stores (result.json `tool_path_task`, one
point per 0.1 s policy step):
    waypoints   the points a Ramer-Douglas-Peucker simplification keeps within `tolerance` (5 mm) of the
                path: a path that goes straight where it can needs few (the paper: about 10x fewer for the
                human-video policy than for the robot-demonstration one)
    jerk        the RMS of the path's third derivative (m/s^3, finite differences over the steps)
    length      the path's length (m)
"""

from __future__ import annotations

import json
import statistics
from pathlib import Path

import numpy as np

from tia_drake.evaluation.conditions import Conditions
from tia_drake.evaluation.evaluate import evaluate
from tia_drake.files import write_atomic

TOLERANCE_M = 0.005


def waypoints(points: np.ndarray, tolerance: float = TOLERANCE_M) -> int:
    """How many of `points` ([N, 3]) a Ramer-Douglas-Peucker simplification keeps so that every point lies
    within `tolerance` of the simplified polyline (the two ends always)."""
    points = np.asarray(points, float)
    if len(points) <= 2:
        return len(points)
    keep = np.zeros(len(points), bool)
    keep[[0, -1]] = True
    stack = [(0, len(points) - 1)]
    while stack:
        a, b = stack.pop()
        if b - a < 2:
            continue
        seg = points[b] - points[a]
        rel = points[a + 1:b] - points[a]
        length = np.linalg.norm(seg)
        if length < 1e-12:
            dist = np.linalg.norm(rel, axis=1)
        else:
            dist = np.linalg.norm(np.cross(rel, seg / length), axis=1)
        k = int(np.argmax(dist))
        if dist[k] > tolerance:
            keep[a + 1 + k] = True
            stack += [(a, a + 1 + k), (a + 1 + k, b)]
    return int(keep.sum())


def rms_jerk(times: np.ndarray, points: np.ndarray) -> float | None:
    """RMS of the third derivative of `points` over uniformly spaced `times` (None under 4 points)."""
    times, points = np.asarray(times, float), np.asarray(points, float)
    if len(points) < 4:
        return None
    dt = float(np.median(np.diff(times)))
    jerk = np.diff(points, n=3, axis=0) / dt**3
    return float(np.sqrt(np.mean(np.sum(jerk**2, axis=1))))


def path_smoothness(path: list[list[float]], tolerance: float = TOLERANCE_M) -> dict:
    """Waypoints, RMS jerk and length of a `tool_path_task` ([[t, x, y, z], ...])."""
    path = np.asarray(path, float).reshape(-1, 4)
    points = path[:, 1:]
    return {"waypoints": waypoints(points, tolerance), "rms_jerk": rms_jerk(path[:, 0], points),
            "length_m": float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))}


def smoothness_rows(folders: dict[str, Path], tolerance: float = TOLERANCE_M) -> list[dict]:
    """One row per policy label: medians over its episodes (every `*/seed_*/result.json` under its folder)."""
    rows = []
    for label, folder in folders.items():
        results = [json.loads(p.read_text()) for p in sorted(Path(folder).glob("*/seed_*/result.json"))]
        metrics = [path_smoothness(r["tool_path_task"], tolerance) for r in results]

        def median(key):
            values = [m[key] for m in metrics if m[key] is not None]
            return round(statistics.median(values), 4) if values else None

        rows.append({"policy": label, "episodes": len(results),
                     "successes": sum(bool(r.get("success")) for r in results),
                     "waypoints_median": median("waypoints"), "rms_jerk_median": median("rms_jerk"),
                     "length_m_median": median("length_m")})
    return rows


def smoothness_table(rows: list[dict]) -> str:
    lines = ["| policy | success | waypoints (median) | RMS jerk m/s^3 (median) | path length m (median) |",
             "|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['policy']} | {r['successes']}/{r['episodes']} | {r['waypoints_median']} | "
                     f"{r['rms_jerk_median']} | {r['length_m_median']} |")
    if len(rows) == 2 and rows[0]["waypoints_median"] and rows[1]["waypoints_median"]:
        lines.append(f"\nwaypoints {rows[1]['policy']} / {rows[0]['policy']}: "
                     f"{rows[1]['waypoints_median'] / rows[0]['waypoints_median']:.2f}")
    return "\n".join(lines)


def run_smoothness(scenario: str | Path, policies: dict[str, str], seeds: list[int], out: str | Path,
                   workers: int = 2, ray_address: str | None = None, progress=None) -> str:
    """Evaluates each policy (label -> checkpoint or 'demonstrator') on `seeds` without disturbances and
    writes out/smoothness/table.md and table.json; returns the table."""

    out = Path(out) / "smoothness"
    folders = {}
    for label, policy in policies.items():
        folders[label] = out / label
        evaluate(scenario, policy, seeds, [Conditions()], folders[label], workers, ray_address, progress=progress)
    rows = smoothness_rows(folders)
    text = (f"# smoothness: the tool's task-frame paths, {TOLERANCE_M * 1000:g} mm waypoint tolerance\n\n"
            f"scenario {scenario}, seeds {seeds[0]}-{seeds[-1]}; "
            + ", ".join(f"{k}: {v}" for k, v in policies.items()) + f"\n\n{smoothness_table(rows)}\n\n"
            "The paper: about 10x fewer waypoints for the human-video policy than for the robot-demonstration "
            "one.\n")
    write_atomic(out / "table.md", text)
    write_atomic(out / "table.json", json.dumps({"experiment": "smoothness", "scenario": str(scenario),
                                                 "policies": policies, "seeds": seeds, "rows": rows}, indent=1) + "\n")
    return text
