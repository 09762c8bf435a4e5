"""`tia process --score`: perception's results against each episode's ground_truth.npz.

The ground truth is read here and only here — after perception has run, to grade it. Per episode
and for the whole task: the task frame's error (each view's estimate over the frames where it has one:
where the camera puts the task frame's origin, mm, and its orientation, deg — the error the task frame
itself adds to a tool pose at the work area; and, for reference, the camera's position in the task
frame, mm, which a rotation error moves by the camera's distance), the tool's translation and rotation error
(median and 95th percentile over all frames, the least over the tool's symmetries), the ADD-S AUC
up to 10 cm (lost frames count as misses), the hand masks' median IoU, and the frames lost.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from tia_drake.files import write_atomic
from tia_drake.perception.footage import prepared
from tia_drake.perception.pipeline import EpisodePerception, tool_source
from tia_drake.perception.silhouette import MeshModel, transform
from tia_drake.perception.task_frame import PerceptionError
from tia_drake.perception.tool_model import load_tool_mesh
from tia_drake.perception.tool_tracking import LOST, pose_error
from tia_drake.recording.lens import distorted

ADD_MAX = 0.10  # m


def add_s(model: MeshModel, X_est: np.ndarray, X_true: np.ndarray) -> float:
    """ADD-S: mean distance from each model point under the estimate to the nearest under the truth."""

    a, b = transform(X_est, model.vertices), transform(X_true, model.vertices)
    return float(np.mean(cKDTree(b).query(a)[0]))


def auc(errors: np.ndarray, limit: float = ADD_MAX) -> float:
    """Area under the accuracy-vs-threshold curve on [0, limit], normalised to 1."""
    thresholds = np.linspace(0.0, limit, 101)
    accuracy = [(errors <= t).mean() for t in thresholds]
    return float(np.trapezoid(accuracy, thresholds) / limit)


def _truth_frames(result: EpisodePerception, first: np.ndarray) -> np.ndarray:
    """[V, T] the ground truth's frame (the simulator's, which view v's video joins at first[v]) of each view's
    working frame."""
    V, T = result.X_TaskCamera.shape[:2]
    source = np.tile(np.arange(T), (V, 1)) if result.source is None else result.source
    return source + first[:, None]


def _truth_hands(result: EpisodePerception, hand_true: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """[V, T, h, w] the true hand masks of the working frames, undistorted and resized as the frames were."""
    hands = np.stack([hand_true[v, frames[v]] for v in range(len(frames))])
    if result.source is None:  # a result made without footage.py: frames as recorded
        return hands
    views = json.loads((result.folder / "cameras.json").read_text())["views"]
    lenses = [(np.array(v["K"], float), np.array(v.get("distortion", [0.0] * 5), float)) for v in views]
    if hands.shape[2:] == result.hand_masks.shape[2:] and not any(distorted(d) for _, d in lenses):
        return hands
    return np.stack([np.stack([prepared(mask.astype(np.uint8), *lenses[v], labels=True) > 0 for mask in hands[v]])
                     for v in range(len(hands))])


def _sync_error_ms(result: EpisodePerception, first: np.ndarray) -> float:
    """How far perception's start of view1 (on view0's clock) is from the truth's, in ms (0 for synced views)."""
    if result.starts_s is None:
        return 0.0
    rate = json.loads((result.folder / "meta.json").read_text())["frame_rate_hz"]  # the simulator's frames
    return float(1000.0 * abs((result.starts_s[1] - result.starts_s[0]) - (first[1] - first[0]) / rate))


def score_episode(result: EpisodePerception, model: MeshModel) -> dict:
    path = result.folder / "ground_truth.npz"
    if not path.is_file():
        raise PerceptionError(f"{path}: not found (scoring needs the recording's ground truth)")
    with np.load(path, allow_pickle=False) as truth:
        camera_true, tool_true, hand_true = truth["X_TaskCamera"], truth["X_TaskTool"], truth["hand_mask"]
        if "X_ToolVisual" in truth:  # the hand held a scan: perception tracked the scan's own frame
            tool_true = tool_true @ truth["X_ToolVisual"]
        first = truth["first_frame"] if "first_frame" in truth else np.zeros(len(camera_true), int)
    frames = _truth_frames(result, first)
    camera_true = np.stack([camera_true[v, frames[v]] for v in range(len(frames))])
    tool_true = tool_true[frames[0]]
    hand_true = _truth_hands(result, hand_true, frames)
    cam = [(*pose_error(result.X_TaskCamera[v, t], camera_true[v, t]),
            np.linalg.norm(np.linalg.inv(result.X_TaskCamera[v, t])[:3, 3] - np.linalg.inv(camera_true[v, t])[:3, 3]))
           for v in range(len(camera_true)) for t in range(camera_true.shape[1])
           if not np.isnan(result.X_TaskCamera[v, t]).any()]
    found = result.status != LOST
    tool = np.array([pose_error(result.X_TaskTool[t], tool_true[t], model.symmetries) for t in np.nonzero(found)[0]])
    centre = np.array([np.linalg.norm(transform(result.X_TaskTool[t], model.centroid[None])
                                      - transform(tool_true[t], model.centroid[None])) for t in np.nonzero(found)[0]])
    tool = np.c_[tool, centre] if len(tool) else tool
    adds = np.full(len(found), np.inf)
    adds[found] = [add_s(model, result.X_TaskTool[t], tool_true[t]) for t in np.nonzero(found)[0]]
    ious = []
    estimated = result.hand_masks.reshape(-1, *result.hand_masks.shape[2:])
    for est, true in zip(estimated, hand_true.reshape(-1, *hand_true.shape[2:])):
        union = (est | true).sum()
        ious.append((est & true).sum() / union if union else 1.0)
    cam = np.array(cam) if cam else np.full((1, 3), np.nan)
    tool = tool if len(tool) else np.full((1, 3), np.nan)
    return {"episode": result.folder.name, "frames": int(len(found)), **_summary(cam, tool, adds, np.array(ious)),
            "frames_lost": int((~found).sum()), "sync_error_ms": _sync_error_ms(result, first),
            "_errors": (cam, tool, adds, np.array(ious))}


def _q(values: np.ndarray, q: float = 50.0) -> float:
    """The q-th percentile of the values that are not NaN; NaN (no warning) for an episode with none, e.g.
    one whose tool was lost in every frame."""
    finite = values[~np.isnan(values)]
    return float(np.percentile(finite, q)) if finite.size else float("nan")


def _summary(cam: np.ndarray, tool: np.ndarray, adds: np.ndarray, ious: np.ndarray) -> dict:
    """The table's numbers from per-frame errors: cam [n, 3] (camera position m, task frame deg, task
    origin m), tool [n, 3] (m, deg, the mesh centre's m), adds [frames] (inf where lost), ious [frame-views]."""
    return {"task_frame_mm": _q(cam[:, 2]) * 1000, "task_frame_deg": _q(cam[:, 1]), "camera_mm": _q(cam[:, 0]) * 1000,
            "tool_mm_median": _q(tool[:, 0]) * 1000, "tool_mm_p95": _q(tool[:, 0], 95) * 1000,
            "tool_deg_median": _q(tool[:, 1]), "tool_deg_p95": _q(tool[:, 1], 95),
            "tool_centre_mm_median": _q(tool[:, 2]) * 1000,
            "add_s_auc": auc(adds), "hand_iou_median": float(np.median(ious))}


COLUMNS = [("episode", "{}"), ("frames", "{}"), ("task_frame_mm", "{:.2f}"), ("task_frame_deg", "{:.3f}"),
           ("camera_mm", "{:.2f}"),
           ("tool_mm_median", "{:.1f}"), ("tool_mm_p95", "{:.1f}"), ("tool_deg_median", "{:.2f}"),
           ("tool_deg_p95", "{:.1f}"), ("tool_centre_mm_median", "{:.1f}"), ("add_s_auc", "{:.3f}"),
           ("hand_iou_median", "{:.3f}"), ("frames_lost", "{}"), ("sync_error_ms", "{:.1f}")]


def score(results: list[EpisodePerception], tool_model: str | Path | None, out: Path) -> str:
    """Scores every episode, writes ``<out>.score.json`` and ``.md``, and returns the table."""
    models: dict[Path, MeshModel] = {}
    rows = []
    for result in results:
        path = tool_source(result.folder, tool_model)[0]
        if path not in models:
            models[path] = MeshModel.from_trimesh(load_tool_mesh(path))
        rows.append(score_episode(result, models[path]))
    cam = np.concatenate([r["_errors"][0] for r in rows])
    tool = np.concatenate([r["_errors"][1] for r in rows])
    adds = np.concatenate([r["_errors"][2] for r in rows])
    ious = np.concatenate([r["_errors"][3] for r in rows])
    total = {"episode": "all", "frames": sum(r["frames"] for r in rows), **_summary(cam, tool, adds, ious),
             "frames_lost": sum(r["frames_lost"] for r in rows),
             "sync_error_ms": max(r["sync_error_ms"] for r in rows)}
    rows = [{k: v for k, v in r.items() if not k.startswith("_")} for r in rows] + [total]
    header = "| " + " | ".join(name for name, _ in COLUMNS) + " |"
    lines = [header, "|" + "---|" * len(COLUMNS)]
    lines += ["| " + " | ".join(fmt.format(r[name]) for name, fmt in COLUMNS) + " |" for r in rows]
    table = "\n".join(lines)
    write_atomic(out.with_name(out.name + ".score.json"), json.dumps(rows, indent=1))
    write_atomic(out.with_name(out.name + ".score.md"), table + "\n")
    return table
