"""How good are the novel views? The recorded episode simulated again with extra cameras at the novel poses.

A demo is seeded (`tia collect`: the same seed, the same episode), so its scene can be rendered again
from any camera: MakeHumanStation with the episode's two tripods and, beside them, cameras at the
novel poses (a camera adds no dynamics). Perception's side is the real pipeline's: the task frame
from the board, the hand masks from the segmenter, the hand filled by the background, the two-view
reconstruction rendered at the novel pose. Both go through the dataset's crop-then-resize to 128x128,
and PSNR and SSIM are taken where the ground-truth render shows no hand (the hand is masked out of
the novel view as out of the real ones). This module reads the simulator; perception never does.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator

from tia_drake.files import write_atomic
from tia_drake.human.record import RATE
from tia_drake.human.station import MakeHumanStation, TripodCamera, tripod_cameras
from tia_drake.perception import novel_views as nv
from tia_drake.perception.pipeline import (
    cached_results,
    crop_resize,
    episode_folders,
    open_episode,
    read_frames,
    tool_source,
)
from tia_drake.perception.segmentation import background
from tia_drake.perception.tool_model import load_tool_mesh


@dataclass(frozen=True)
class ViewScore:
    episode: str
    frame: int
    kind: str  # "real", "between", "around"
    angle_deg: float  # from the nearest real camera, seen from the point both look at
    psnr_db: float
    ssim: float


def psnr(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> float:
    d = (a.astype(np.float64) - b.astype(np.float64))[mask]
    mse = float(np.mean(d**2)) if d.size else 0.0
    return float("inf") if mse == 0 else 10.0 * np.log10(255.0**2 / mse)


def ssim(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> float:
    """Mean SSIM (Wang et al. 2004; 7x7 Gaussian window, sigma 1.5, on grey levels) over `mask`."""
    x, y = (cv2.cvtColor(im, cv2.COLOR_RGB2GRAY).astype(np.float64) for im in (a, b))
    blur = lambda z: cv2.GaussianBlur(z, (7, 7), 1.5)  # noqa: E731
    mx, my = blur(x), blur(y)
    vx, vy, cxy = blur(x * x) - mx**2, blur(y * y) - my**2, blur(x * y) - mx * my
    c1, c2 = (0.01 * 255) ** 2, (0.03 * 255) ** 2
    s = ((2 * mx * my + c1) * (2 * cxy + c2)) / ((mx**2 + my**2 + c1) * (vx + vy + c2))
    return float(s[mask].mean())


def ground_truth_views(folder: Path, requests: list[tuple[int, np.ndarray]]) -> list[tuple[np.ndarray, np.ndarray]]:
    """(rgb [H, W, 3], hand [H, W] bool) at each (frame, X_TaskCamera) of `requests`: the episode of
    `folder` simulated again with a camera at every requested pose."""

    meta = json.loads((folder / "meta.json").read_text())
    if "tool_visual" in meta:
        raise ValueError(f"{folder}: a scanned-tool recording; the quality harness renders the project's tools only")
    view0 = (meta["view0"]["eye"], meta["view0"]["target"]) if "view0" in meta else None
    real = tripod_cameras(meta["seed"], wobble_deg=meta.get("camera_wobble_deg", 0.0), view0=view0)
    poses = list({tuple(np.round(X, 9).ravel()): X for _, X in requests}.values())
    extra = [TripodCamera(f"novel{k}", RigidTransform(X), real[0].width, real[0].height) for k, X in enumerate(poses)]
    station = MakeHumanStation(task=meta["task"], seed=meta["seed"], cameras=real + extra, rate=RATE,
                               speed=meta.get("tempo", 1.0), wobble_deg=meta.get("camera_wobble_deg", 0.0))
    simulator = Simulator(station.diagram)
    context = simulator.get_mutable_context()
    station.SetInitialState(context)
    simulator.Initialize()
    hand = int(station.hand_body.index())
    wanted = sorted({frame for frame, _ in requests})
    shots = {}
    for frame in wanted:
        simulator.AdvanceTo((frame + 1) / RATE)  # frame k is sampled at k / RATE, read after the step to (k+1)/RATE
        for k, image in enumerate(station.images[len(real):]):
            image_context = image.GetMyContextFromRoot(context)
            shots[frame, k] = (np.array(image.GetOutputPort("rgb").Eval(image_context)),
                               np.array(image.GetOutputPort("label").Eval(image_context)) == hand)
    index = {tuple(np.round(X, 9).ravel()): k for k, X in enumerate(poses)}
    return [shots[frame, index[tuple(np.round(X, 9).ravel())]] for frame, X in requests]


def novel_poses_for_scoring(X_TaskCameras: list[np.ndarray], angles=(10.0, 20.0, 30.0),
                            weights=(0.25, 0.5, 0.75)) -> list[tuple[str, np.ndarray]]:
    """The real cameras (0 degrees), each turned by +-`angles` about the task z axis through the point both
    look at, and the poses `weights` of the way between them."""
    target = nv.look_point(X_TaskCameras)
    out = [("real", X) for X in X_TaskCameras]
    for X in X_TaskCameras:
        for a in angles:
            out += [("around", nv.orbited_pose(X, target, s * a, 0.0, 1.0)) for s in (-1, 1)]
    out += [("between", nv.interpolated_pose(X_TaskCameras[0], X_TaskCameras[1], w)) for w in weights]
    return out


def score_episode(folder: Path, hand_masks: np.ndarray, X_TaskCamera: np.ndarray, frames: list[int],
                  tool=None, X_TaskTool: np.ndarray | None = None,
                  **reconstruct) -> tuple[list[ViewScore], dict[int, np.ndarray]]:
    """Scores of the novel views of `frames` (hand masks [V, T, H, W] and X_TaskCamera [V, T, 4, 4] from
    perception; a frame where a view has no camera pose is left out), and per frame scored an image grid:
    rows real (the nearest real view) | novel | ground truth, a column a pose. With the `tool` mesh and
    perception's X_TaskTool [T, 4, 4], the reconstruction knows the tracked tool (novel_views.ToolPrior)."""

    episode = open_episode(folder)
    videos = read_frames(episode)
    Ks = [v.K for v in episode.views]
    stills = [background(f, m) for f, m in zip(videos, hand_masks)]
    plans = []
    for t in frames:
        cams = [X_TaskCamera[v, t] for v in range(2)]
        if any(np.isnan(X).any() for X in cams):
            continue
        plans += [(t, kind, X, cams) for kind, X in novel_poses_for_scoring(cams)]
    truth = ground_truth_views(folder, [(t, X) for t, _, X, _ in plans])
    scores, row = [], {}
    scenes = {}
    for (t, kind, X, cams), (gt_rgb, gt_hand) in zip(plans, truth):
        if t not in scenes:
            filled = [np.where(hand_masks[v, t][..., None], stills[v], videos[v][t]) for v in range(2)]
            prior = None if tool is None else nv.ToolPrior(np.asarray(tool.vertices), np.asarray(tool.faces),
                                                           X_TaskTool[t], tuple(hand_masks[:, t]))
            scenes[t] = (nv.reconstruct(filled, Ks, cams, tool=prior, **reconstruct), filled)
        scene, filled = scenes[t]
        image, _ = nv.render(scene, Ks[0], X, gt_rgb.shape[:2])
        novel, gt = crop_resize(image), crop_resize(gt_rgb)
        seen = crop_resize(gt_hand.astype(np.uint8) * 255) < 8  # no hand in the ground truth's pixel
        angle = nv.view_angle_deg(X, nv.look_point(cams), cams)
        scores.append(ViewScore(folder.name, t, kind, round(angle, 1), psnr(novel, gt, seen), ssim(novel, gt, seen)))
        nearest = int(np.argmin([nv.view_angle_deg(X, nv.look_point(cams), [c]) for c in cams]))
        row.setdefault(t, []).append(np.concatenate([crop_resize(filled[nearest]), novel, gt], 0))
    return scores, {t: np.concatenate(columns, 1) for t, columns in row.items()}


def table(scores: list[ViewScore]) -> str:
    """Markdown: PSNR and SSIM (medians, and PSNR's 10th percentile) per kind of view and angle from the nearest
    real camera."""
    rows, groups = [], {}
    for s in scores:
        key = ("between", "interpolated") if s.kind == "between" else (s.kind, f"{round(s.angle_deg / 5) * 5:g} deg")
        groups.setdefault(key, []).append(s)
    lines = ["| view | angle from nearest real | n | PSNR median (dB) | PSNR p10 (dB) | SSIM median |",
             "|---|---|---|---|---|---|"]
    for (kind, angle), group in sorted(groups.items(), key=lambda kv: (kv[0][0] == "between", kv[1][0].angle_deg)):
        p = np.array([g.psnr_db for g in group])
        angles = f"{angle} ({np.median([g.angle_deg for g in group]):.1f} median)" if kind == "between" else angle
        rows.append(f"| {kind} | {angles} | {len(group)} | {np.median(p):.1f} | {np.percentile(p, 10):.1f} | "
                    f"{np.median([g.ssim for g in group]):.3f} |")
    return "\n".join(lines + rows)


def run(demos: str | Path, dataset: str | Path, episodes: list[int], frames: list[int], out: str | Path) -> str:
    """Scores the novel views of `frames` of `episodes` (indices into demos' episode folders) from what `tia process
    demos --out dataset` cached; writes table.md, scores.json and one image grid per episode and frame to `out`."""

    folders = episode_folders(demos)
    chosen = [folders[i] for i in episodes if 0 <= i < len(folders)]
    if len(chosen) != len(episodes):
        raise ValueError(f"{demos}: episodes {episodes} asked for, {len(folders)} there")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    everything = []
    for folder, result in zip(chosen, cached_results(chosen, dataset)):
        usable = [t for t in frames if t < result.X_TaskCamera.shape[1]]
        model, _ = tool_source(folder, None)
        scores, grids = score_episode(folder, result.hand_masks, result.X_TaskCamera, usable,
                                      tool=load_tool_mesh(model), X_TaskTool=result.X_TaskTool)
        everything += scores
        for t, grid in grids.items():
            ok, png = cv2.imencode(".png", grid[..., ::-1])
            write_atomic(out / f"grid_{folder.name}_frame{t:03d}.png", png.tobytes())
    text = table(everything)
    write_atomic(out / "table.md", text + "\n")
    write_atomic(out / "scores.json", json.dumps([s.__dict__ for s in everything], indent=1) + "\n")
    return text
