"""`tia process demos/TASK --out datasets/TASK.zarr`: two-view human videos to a policy's replay buffer.

Per episode: the task frame in every frame of both views (task_frame), the hand masks
(segmentation), the tool's pose (tool_tracking). Each episode's results are cached in
``<out>.cache/episode_NNNN.npz`` (written atomically), so a rerun resumes where it stopped and
`--score` reads them again. The dataset then holds, for every view and every step with a pose now
and next: the view's frame with the hand's pixels filled by the static background behind them,
cropped square about the image centre and area-resized to 128x128 (crop then resize, as the
paper; or a task's policy view of it, policy_view.py), ``tool_pose`` = X_TaskTool at t and
``action`` = X_TaskTool at t+1 (xyz + rotation_6d).
A lost frame ends a run of steps; the attributes name each buffer episode's source episode, view
and first frame.
"""

from __future__ import annotations

import hashlib
import io
import json
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch
from pydrake.math import RigidTransform
from tqdm import tqdm

from tia_drake import MODELS_DIR
from tia_drake.files import write_atomic
from tia_drake.frames import pose_to_vector9
from tia_drake.perception.episode import RecordedEpisode, frame_rates, open_episode
from tia_drake.perception.footage import RATE, Footage, footage
from tia_drake.perception.hand_net import LearnedSegmenter
from tia_drake.perception.novel_views import NovelViewOptions, ToolPrior, reconstruct, render_view, sample_pose
from tia_drake.perception.policy_view import PolicyView, policy_view_image
from tia_drake.perception.segmentation import Appearance, ColourSegmenter, background, without_still_regions
from tia_drake.perception.task_frame import PerceptionError, read_video, track_frames
from tia_drake.perception.tool_model import load_tool_mesh, load_tool_model
from tia_drake.perception.tool_tracking import LOST, ToolTracker
from tia_drake.policy.dataset import Episode, write_dataset

CACHE_VERSION = 31  # bump whenever what perception returns for a recording changes (docs/decisions.md)
IMAGE_SIDE = 128
TOOLS = MODELS_DIR / "tools"
SEGMENTER = MODELS_DIR / "perception" / "hand_net"  # trained by `tia train-segmenter`; "colour" for the colour model


@dataclass(frozen=True)
class EpisodePerception:
    folder: Path
    X_TaskCamera: np.ndarray  # [V, T, 4, 4], nan where the board was not seen
    reprojection_rms_px: np.ndarray  # [V, T]
    hand_masks: np.ndarray  # [V, T, H, W] bool
    X_TaskTool: np.ndarray  # [T, 4, 4], nan where lost
    status: np.ndarray  # [T]
    iou: np.ndarray  # [T]
    times_s: np.ndarray | None = None  # [T] of the working frames on view0's clock (footage.py)
    source: np.ndarray | None = None  # [V, T] the video frame each working frame is
    starts_s: np.ndarray | None = None  # [V] each video's start on view0's clock
    backgrounds: list | None = None  # per view [H, W, 3] the tracker's median without the hand (not cached)


def episode_folders(demos: str | Path) -> list[Path]:
    demos = Path(demos)
    if not demos.is_dir():
        raise PerceptionError(f"{demos}: not a folder of recordings "
                              "(expected episode_NNNN/ folders from `tia collect`)")
    folders = sorted(p for p in demos.iterdir() if p.is_dir() and p.name.startswith("episode_"))
    if not folders:
        raise PerceptionError(f"{demos}: no episode_NNNN/ folders in it")
    return folders


def tool_source(folder: Path, override: str | Path | None) -> tuple[Path, Path | None]:
    """(tool model, texture or None): `override`, else the scan the recording's meta.json names as what
    the hand held, else the project's model of the tool meta.json names."""
    if override is not None:
        return Path(override), None
    try:
        meta = json.loads((folder / "meta.json").read_text())
        if "tool_visual" in meta:
            texture = meta["tool_visual"].get("texture")
            return Path(meta["tool_visual"]["mesh"]), None if texture is None else Path(texture)
        return TOOLS / meta["tool"], None
    except (FileNotFoundError, ValueError, KeyError, TypeError):
        raise PerceptionError(f"{folder / 'meta.json'}: no 'tool' entry naming the tool; pass --tool-model") from None


def read_frames(episode: RecordedEpisode) -> list[np.ndarray]:
    return [np.stack(list(read_video(view.video))) for view in episode.views]


def make_segmenter(segmenter: str | Path, appearance: Appearance):
    if str(segmenter) == "colour":
        return ColourSegmenter(appearance)

    return LearnedSegmenter(segmenter, appearance)


def hand_masks(segmenter, frames: np.ndarray) -> np.ndarray:
    """[T, H, W] bool: one view's hand masks as perception uses them: the segmenter's, less the regions
    that show the view's background (segmentation.without_still_regions)."""
    return without_still_regions(frames, segmenter.hand_masks(frames))


def perceive(folder: Path, tool: tuple[Path, Path | None], segmenter: str | Path = SEGMENTER,
             progress=None, sync: str | float = "cameras", rate: float = RATE,
             opened: tuple[RecordedEpisode, Footage] | None = None) -> EpisodePerception:
    """Runs every stage on one recording's working frames (footage.py: `sync`, `rate`; `opened`, the episode and
    those frames where the caller has them already, so that neither is read twice)."""
    if opened is None:
        episode = open_episode(folder)
        seen = footage(episode, sync, rate)
    else:
        episode, seen = opened
    frames = seen.frames
    tracks = [track_frames(f, K, None, str(view.video)) if raw is None else
              track_frames(raw, view.K, view.distortion, str(view.video))  # X_TaskCamera is the working camera's too
              for f, raw, K, view in zip(frames, seen.recorded, seen.Ks, episode.views)]
    X_TaskCamera = np.stack([t.X_TaskCamera for t in tracks])
    segmenter = make_segmenter(segmenter, Appearance.from_meta(folder / "meta.json"))
    hands = [hand_masks(segmenter, f) for f in frames]
    tracker = ToolTracker(load_tool_model(tool[0], texture=tool[1]))
    tool = tracker.track(frames, seen.Ks, X_TaskCamera, hands, progress)
    return EpisodePerception(folder, X_TaskCamera, np.stack([t.reprojection_rms_px for t in tracks]), np.stack(hands),
                             tool.X_TaskTool, tool.status, tool.iou, seen.times_s, seen.source, seen.starts_s,
                             tool.backgrounds)


TIMELINE = ("times_s", "source", "starts_s")  # EpisodePerception's fields that a test's own result may leave out


def save(result: EpisodePerception, path: Path, settings: str) -> None:
    buffer = io.BytesIO()
    np.savez_compressed(buffer, version=CACHE_VERSION, settings=settings, X_TaskCamera=result.X_TaskCamera,
                        reprojection_rms_px=result.reprojection_rms_px, hand_shape=np.array(result.hand_masks.shape),
                        hand_bits=np.packbits(result.hand_masks), X_TaskTool=result.X_TaskTool, status=result.status,
                        iou=result.iou, **{k: getattr(result, k) for k in TIMELINE if getattr(result, k) is not None})
    write_atomic(path, buffer.getvalue())


def load(path: Path, folder: Path, settings: str) -> EpisodePerception | None:
    """The cached result, or None when it is missing, from another version or other settings, or
    unreadable (then it is redone)."""
    try:
        with np.load(path, allow_pickle=False) as z:
            if int(z["version"]) != CACHE_VERSION or str(z["settings"]) != settings:
                return None
            shape = tuple(z["hand_shape"])
            hands = np.unpackbits(z["hand_bits"], count=int(np.prod(shape))).reshape(shape).astype(bool)
            return EpisodePerception(folder, z["X_TaskCamera"], z["reprojection_rms_px"], hands, z["X_TaskTool"],
                                     z["status"], z["iou"], *(z[k] if k in z else None for k in TIMELINE))
    except (OSError, KeyError, ValueError):
        return None


def crop_resize(image: np.ndarray, side: int = IMAGE_SIDE) -> np.ndarray:
    """The centred square crop of the frame, area-resized to side x side."""
    h, w = image.shape[:2]
    s = min(h, w)
    y0, x0 = (h - s) // 2, (w - s) // 2
    return cv2.resize(image[y0:y0 + s, x0:x0 + s], (side, side), interpolation=cv2.INTER_AREA)


def _runs(result: EpisodePerception) -> list[tuple[int, int]]:
    """[a, b) runs of frames that each have a pose now and next (a lost frame ends a run)."""
    valid = result.status != LOST
    usable = list(valid[:-1] & valid[1:]) + [False]
    runs, start = [], None
    for t, ok in enumerate(usable):
        if ok and start is None:
            start = t
        elif not ok and start is not None:
            runs.append((start, t))
            start = None
    return runs


def filled_frames(result: EpisodePerception, frames: list[np.ndarray]) -> list[np.ndarray]:
    """Per view [T, H, W, 3]: the frames with the hand's pixels filled by the static background behind them (the
    tracker's, where the result was just perceived from these frames)."""
    out = []
    for v, view_frames in enumerate(frames):
        hand = result.hand_masks[v]
        still = result.backgrounds[v] if result.backgrounds is not None else \
            background(view_frames, hand, only=hand.any(axis=0))  # read under the hand only
        out.append(under_hand(view_frames, hand, still))
    return out


def under_hand(frames: np.ndarray, hands: np.ndarray, fill: np.ndarray) -> np.ndarray:
    """[T, H, W, 3]: a copy of `frames` with each frame's `hands` [T, H, W] pixels set to `fill` [H, W, 3] (a frame
    at a time by cv2.copyTo: np.where over a whole video took 20x as long)."""
    out = np.array(frames, np.uint8, copy=True, order="C")
    fill = np.ascontiguousarray(np.broadcast_to(np.asarray(fill, np.uint8), frames.shape[1:]))
    for frame, hand in zip(out, np.ascontiguousarray(hands, bool).view(np.uint8)):
        cv2.copyTo(fill, hand, frame)
    return out


HAND_FILLS = ("background", "black", "none")  # none: the hand stays in the images (no masking)


def blacked_frames(result: EpisodePerception, frames: list[np.ndarray]) -> list[np.ndarray]:
    """Per view [T, H, W, 3]: the frames with the hand's pixels black, as the robot's masker blacks the arm
    out at deployment (EmbodimentMasker's mask_fill) and the paper masks every embodiment."""
    return [under_hand(view_frames, result.hand_masks[v], np.uint8(0)) for v, view_frames in enumerate(frames)]


def _pose9(result: EpisodePerception) -> np.ndarray:
    return np.array([pose_to_vector9(RigidTransform(X)) if ok else np.full(9, np.nan)
                     for X, ok in zip(result.X_TaskTool, result.status != LOST)])


def _camera_pose(result: EpisodePerception, v: int, t: int) -> np.ndarray:
    """X_TaskCamera of view v at frame t, or at the nearest frame where the board was seen."""
    seen = np.flatnonzero(np.all(np.isfinite(result.X_TaskCamera[v]), axis=(1, 2)))
    if len(seen) == 0:
        raise PerceptionError(f"{result.folder}: view{v} never saw the board; no policy view can be cut from it")
    return result.X_TaskCamera[v, seen[np.argmin(np.abs(seen - t))]]


def step_fit(result: EpisodePerception, first: int, count: int) -> np.ndarray:
    """[count] float32: per step from frame `first` on, the worse tool-fit IoU of its frame and the next (the
    step's pose and its action)."""
    return np.minimum(result.iou[first:first + count], result.iou[first + 1:first + count + 1]).astype(np.float32)


def masked_steps(result: EpisodePerception, filled: list[np.ndarray], Ks: list[np.ndarray] | None = None,
                 policy_view: PolicyView | None = None, views: tuple[int, ...] | None = None):
    """Yields (view, first frame, images [L,128,128,3], tool_pose [L,9], action [L,9]) per run of steps of
    `views` (all by default): the centred crops, or with `policy_view` (and the views' intrinsics Ks) that
    camera's view of each frame."""
    pose9 = _pose9(result)
    for v, view_frames in enumerate(filled):
        if views is not None and v not in views:
            continue  # not cut at all: the warp is the dataset build's work per frame
        for a, b in _runs(result):
            if policy_view is None:
                images = [crop_resize(view_frames[t]) for t in range(a, b)]
            else:
                images = [policy_view_image(view_frames[t], Ks[v], _camera_pose(result, v, t), policy_view, IMAGE_SIDE)
                          for t in range(a, b)]
            yield v, a, np.stack(images), pose9[a:b], pose9[a + 1:b + 1]


def novel_steps(result: EpisodePerception, filled: list[np.ndarray], Ks: list[np.ndarray], count: int,
                rng: np.random.Generator, options=None, tool=None, policy_view: PolicyView | None = None):
    """Yields (k, kind, X_TaskCamera, first frame, images, tool_pose, action) for `count` seeded novel cameras
    per run of steps (each fixed in the task frame for its run, placed from the real cameras at the run's
    first frame): every frame of the run reconstructed from its two hand-filled views (and the `tool` mesh
    at the tracked pose: novel_views.ToolPrior) and rendered there (its centred crop, or with `policy_view`
    that camera at the novel camera's position). The actions are the real steps': they live in the task
    frame, whatever the viewpoint."""

    options = options or NovelViewOptions()
    pose9 = _pose9(result)
    shape = filled[0].shape[1:3]
    for a, b in _runs(result):
        cameras = [sample_pose([result.X_TaskCamera[v, a] for v in range(2)], rng, options) for _ in range(count)]
        images = [[] for _ in cameras]
        for t in range(a, b):
            prior = None if tool is None else ToolPrior(np.asarray(tool.vertices), np.asarray(tool.faces),
                                                        result.X_TaskTool[t], tuple(result.hand_masks[:, t]))
            scene = reconstruct([f[t] for f in filled], Ks, [result.X_TaskCamera[v, t] for v in range(2)], tool=prior)
            for out, (_, X) in zip(images, cameras):
                out.append(render_view(scene, Ks[0], X, shape, IMAGE_SIDE, policy_view=policy_view))
        for k, ((kind, X), views) in enumerate(zip(cameras, images)):
            yield k, kind, X, a, np.stack(views), pose9[a:b], pose9[a + 1:b + 1]


def _fingerprint(segmenter: str | Path) -> str:
    """The segmenter's name and, for a trained one, a hash of its weights (a retrained model redoes)."""
    weights = Path(segmenter) / "model.safetensors"
    if str(segmenter) == "colour" or not weights.is_file():
        return str(segmenter)
    return f"{segmenter}#{hashlib.sha256(weights.read_bytes()).hexdigest()[:16]}"


def _recording_fingerprint(folder: Path) -> str:
    """A hash of the recording (cameras.json and the videos): demonstrations recorded again into the same
    folder, from other cameras or seeds, are perceived again. meta.json's hand colours are not in it (they are
    in the videos; an edit of meta.json alone keeps the cache: delete <out>.cache to redo)."""
    digest = hashlib.sha256()
    for path in sorted(folder.glob("*.mp4")) + [folder / "cameras.json"]:
        if path.is_file():  # a missing file fails in perceive() with its own message
            digest.update(path.name.encode() + path.read_bytes())
    return digest.hexdigest()[:16]


def _episode_job(plan: tuple[Path, tuple, Path, str], segmenter: str, sync: str | float, rate: float,
                 build: dict, index: int, threads: int | None = None) -> tuple[EpisodePerception, list[Episode],
                                                                            list[dict]]:
    """One episode's work, in a worker where `threads` is given: its perception (from the cache where it holds,
    else perceived and cached; the cache is lossless, so both give the same buffer) and its part of the replay
    buffer (_buffer_episodes; `build` its settings, `index` the episode's place, which seeds its novel cameras)."""
    if threads is not None:  # one episode a core: OpenCV's own pool of two threads a worker cost 8-10 % of the wall
        torch.set_num_threads(threads)
        if cv2.getNumThreads() != threads:  # a forked worker has the parent's 1 already (process)
            cv2.setNumThreads(threads)
    folder, model, path, settings = plan
    result, seen = load(path, folder, settings), None
    if result is None:  # its frames decoded once, for perception and the buffer both
        episode = open_episode(folder)
        seen = footage(episode, sync, rate)
        result = perceive(folder, model, segmenter, sync=sync, rate=rate, opened=(episode, seen))
        save(result, path, settings)
    return result, *_buffer_episodes(plan, result, index=index, rate=rate, seen=seen, **build)


def _plans(folders: list[Path], cache: Path, tool_model, segmenter, sync: str | float = "cameras",
           rate: float = RATE) -> list[tuple[Path, tuple, Path, str]]:
    """(episode folder, tool model, cache file, settings) per episode."""
    plans = []
    for folder in folders:
        model = tool_source(folder, tool_model)
        plans.append((folder, model, cache / f"{folder.name}.npz",
                      json.dumps({"tool_model": [str(m) for m in model], "segmenter": _fingerprint(segmenter),
                                 "recording": _recording_fingerprint(folder), "sync": str(sync), "rate": rate})))
    return plans


def cached_results(folders: list[Path], out: str | Path, tool_model: str | Path | None = None,
                   segmenter: str | Path = SEGMENTER, sync: str | float = "cameras",
                   rate: float | None = None) -> list[EpisodePerception]:
    """What `tia process ... --out OUT` (same tool model, segmenter, sync and rate) cached for each episode."""
    out = Path(out)
    rate = recorded_rate(folders) if rate is None else rate
    found = []
    for folder, _, path, settings in _plans(folders, out.with_name(out.name + ".cache"), tool_model, segmenter,
                                            sync, rate):
        result = load(path, folder, settings)
        if result is None:
            raise PerceptionError(f"{path}: no perception results of this version for {folder} (expected `tia process "
                                  f"{folder.parent} --out {out}` to have run)")
        found.append(result)
    return found


def process(demos: str | Path, out: str | Path, tool_model: str | Path | None = None,
            segmenter: str | Path = SEGMENTER, quiet: bool = False, jobs: int = 1, novel_views: int = 0,
            novel_seed: int = 0, novel_options=None, hand_fill: str = "background",
            views: tuple[int, ...] = (0, 1), policy_view: PolicyView | None = None, sync: str | float = "cameras",
            rate: float | None = None) -> tuple[dict, list[EpisodePerception]]:
    """Perceives every episode under `demos` (resuming from the cache; `jobs` episodes at a time) and
    writes the replay buffer `out`, with `novel_views` synthetic cameras per run of steps beside the two
    real ones (seeded by `novel_seed` and each episode's place; where they go: novel_views.NovelViewOptions).
    The hand's pixels in the real views: `hand_fill` "background" (the static background behind them), "black" (as the
    robot's arm at deployment) or "none" (left in: the no-masking ablation); novel views are rendered from the
    background-filled frames. `views`: the real views whose steps the buffer holds (both by default; (0,) where
    view0 stood at the robot's camera).
    `policy_view`: the images are that camera's view (policy_view.py) instead of the centred crops. `sync` and
    `rate`: the views' timeline (footage.py; `rate` None: every frame of the recordings, recorded_rate)."""
    if hand_fill not in HAND_FILLS:
        raise PerceptionError(f"--hand-fill {hand_fill!r}: expected one of {', '.join(HAND_FILLS)}")
    if not views or any(v not in (0, 1) for v in views):
        raise PerceptionError(f"--views {','.join(map(str, views))}: expected 0, 1 or 0,1 (the recordings' two views)")
    if novel_views < 0:
        raise PerceptionError(f"--novel-views {novel_views}: expected 0 or more synthetic views per run")
    folders = episode_folders(demos)
    rate = recorded_rate(folders) if rate is None else rate
    if not (np.isfinite(rate) and 1.0 <= rate <= 100.0):
        raise PerceptionError(f"--rate {rate}: expected 1 to 100 working frames per second")
    out = Path(out)
    cache = out.with_name(out.name + ".cache")
    plans = _plans(folders, cache, tool_model, segmenter, sync, rate)
    for model in dict.fromkeys(p[1][0] for p in plans):  # a mesh in millimetres fails now, not an episode in
        load_tool_mesh(model)
    build = {"hand_fill": hand_fill, "views": views, "policy_view": policy_view, "novel_views": novel_views,
             "novel_seed": novel_seed, "novel_options": novel_options}
    bar = tqdm(total=len(folders), desc=f"process {Path(demos).name}", disable=quiet, unit="episode")
    parts: list = [None] * len(plans)
    if jobs > 1 and len(plans) > 1:  # each worker perceives an episode and cuts its steps: both stages in parallel
        # OpenCV's pool stopped before the fork: a worker forked beside its live threads waited on them for ever
        # in setNumThreads (tia pipeline's collect stage had run it); spawned ones took 40.7 s, not 33.7 (docs)
        threads = cv2.getNumThreads()
        cv2.setNumThreads(1)
        try:
            with ProcessPoolExecutor(jobs) as pool:
                futures = {pool.submit(_episode_job, plan, str(segmenter), sync, rate, build, k, 1): k
                           for k, plan in enumerate(plans)}
                for future in as_completed(futures):
                    parts[futures[future]] = future.result()
                    bar.update()
        finally:
            cv2.setNumThreads(threads)
    else:
        for k, plan in enumerate(plans):
            parts[k] = _episode_job(plan, str(segmenter), sync, rate, build, k)
            bar.update()
    bar.close()
    results = [part[0] for part in parts]
    episodes = [e for part in parts for e in part[1]]
    sources = [source for part in parts for source in part[2]]
    lost = {r.folder.name: int((r.status == LOST).sum()) for r in results}
    augmentation = "none" if not novel_views else (
        f"{novel_views} novel views per run (seed {novel_seed}): two-view reconstruction rendered at cameras "
        f"between or around the real ones, same task-frame actions")
    tasks = sorted({json.loads((f / "meta.json").read_text()).get("task", "unknown") for f in folders})
    task = tasks[0] if len(tasks) == 1 else "mixed: " + ", ".join(tasks)  # checkpoints trained on it say so
    hand = {"background": "filled by the background", "none": "left in (not masked)"}.get(hand_fill, "blacked out")
    attrs = {"source": "human video (tia process)", "task": task, "demos": str(demos), "segmenter": str(segmenter),
             "image": f"hand {hand}, {'centre crop' if policy_view is None else policy_view.label()}, "
                      f"area-resized to {IMAGE_SIDE}", "augmentation": augmentation,
             "hand_fill": hand_fill, "views": [f"view{v}" for v in views], "rate_hz": float(rate), "episodes": sources,
             "frames_lost": lost}
    write_dataset(out, episodes, attrs)
    summary = {"episodes": len(folders), "buffer_episodes": len(episodes),
               "steps": sum(len(e.action) for e in episodes), "frames_lost": sum(lost.values()), "cache": str(cache)}
    return summary, results


def recorded_rate(folders: list[Path]) -> float:
    """The frame rate every recording was filmed at (each its slowest view's): the working frames are then every
    frame, where the tracker follows a fast motion best. Recordings at different rates need an explicit --rate."""
    rates = {min(frame_rates(folder)) for folder in folders}
    if len(rates) > 1:
        raise PerceptionError(f"{folders[0].parent}: recordings at {', '.join(f'{r:g}' for r in sorted(rates))} "
                              "frames per second; pass --rate HZ for the working frames")
    return float(rates.pop())


def _buffer_episodes(plan, result: EpisodePerception, hand_fill: str, views, policy_view, novel_views: int,
                     novel_seed: int, novel_options, index: int, rate: float,
                     seen: Footage | None = None) -> tuple[list[Episode], list[dict]]:
    """One episode's part of the replay buffer and where each of its buffer episodes came from: every run of
    steps of the real `views`, and `novel_views` synthetic cameras per run, seeded by (`novel_seed`, `index`):
    an episode's novel cameras do not depend on the other episodes (process). `seen`: the working frames where
    perception has just decoded them (the same as decoding them again at the result's starts)."""
    folder, model = plan[0], plan[1]
    episodes, sources = [], []
    seen = footage(open_episode(folder), result.starts_s, rate) if seen is None else seen
    frames, Ks = seen.frames, seen.Ks
    filled = filled_frames(result, frames)
    real = {"background": filled, "none": frames}.get(hand_fill) or blacked_frames(result, frames)
    for view, first, images, tool_pose, action in masked_steps(result, real, Ks, policy_view, views):
        episodes.append(Episode(images, tool_pose, action, step_fit(result, first, len(action))))
        sources.append({"episode": folder.name, "view": f"view{view}", "first_frame": first, "synthetic": False})
    if novel_views:
        mesh = load_tool_mesh(model[0])
        rng = np.random.default_rng([novel_seed, index])
        for k, kind, X, first, images, tool_pose, action in novel_steps(result, filled, Ks, novel_views, rng,
                                                                         novel_options, mesh, policy_view):
            episodes.append(Episode(images, tool_pose, action, step_fit(result, first, len(action))))
            sources.append({"episode": folder.name, "view": f"novel{k}", "first_frame": first, "synthetic": True,
                            "camera": kind, "X_TaskCamera": np.round(X, 6).tolist()})
    return episodes, sources
