"""Recording human demonstrations as ordinary two-camera video (``tia collect``).

Per episode, in ``<out>/episode_NNNN/`` (written in a hidden temporary folder, renamed when whole):

* ``view0.mp4``, ``view1.mp4`` — 640x480 colour at 10 Hz (MPEG-4 part 2, ``mp4v``), or as a `Rig` asks: another
  size, frame rate and lens, and views that start at different times (as two phones started by hand);
* ``cameras.json`` — image size and intrinsics (K, the lens's distortion) per view: no extrinsics, no sync;
* ``meta.json`` — task, tool, seed, frame rate, frame timestamps, the person's tempo and look;
* ``ground_truth.npz`` — for scoring perception only: per frame ``X_TaskCamera`` [V, T, 4, 4] (it
  changes when the cameras are hand-held: ``--wobble``),
  ``X_TaskTool`` [T, 4, 4], ``hand_mask`` / ``tool_mask`` [V, T, H, W] (bool, from the render
  labels), ``X_WTask``, ``first_frame`` [V] (view v's video frame j is frame j + first_frame[v] here);
* ``playback.html`` — the episode's meshcat recording (``--no-playback`` skips it).

Frame j shows the scene at t = j / rate (plus the view's start): its image is rendered by the periodic camera update at
that instant, which reads the state the simulator holds right after ``AdvanceTo(t)`` — the state
the ground truth is read from.

A demonstration that fails its task is discarded (and counted) and the next seed recorded
instead, as a person would redo it.

With `Perturbations`, a share of the demonstrations is disturbed mid-motion by the task's own perturbation (the
nail moved, a meatball thrown in, the egg put back), as the robustness experiments disturb the robot: the
person sees it and re-plans, so the video shows a target that moves and the motion that follows it. The object
jumps between two frames (nobody's other hand is drawn); meta.json's ``perturbation`` says when and what.
"""

from __future__ import annotations

import json
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from pydrake.systems.analysis import Simulator

from tia_drake.errors import TiaError
from tia_drake.files import replace_folder, temporary_folder, write_atomic
from tia_drake.human.station import MakeHumanStation, tripod_cameras
from tia_drake.simulate import MakeMeshcat
from tia_drake.tasks import TASKS

WRITER = "tia collect"
RATE = 10.0  # Hz, frames of each view
# A person's tempo relative to the task demonstrator's and its spread between episodes (+-).
# At 1.0 the recordings last about the paper's collection times per episode (hammer 3.5 s vs 4.5,
# soccer 2.7 vs 3.9, flips 1.7 vs 1.3, wine 14 vs 14.9); the scoop is quicker by hand (8.3 s ->
# 7.3, 6.8 in the paper). Slower hammer blows would not drive the nail, so no task is slowed to
# match. A flick is a practised ballistic move, not a tempo: +-15 % on it failed half the flips.
HUMAN_TEMPO = {"scoop": (1.15, 0.15), "flip_egg": (1.0, 0.03), "flip_bun": (1.0, 0.03), "flip_patty": (1.0, 0.03)}
AFTER_SUCCESS_S = 0.5  # the person stops this long after the task is done


class CollectError(TiaError, RuntimeError):
    """A demonstration that cannot be recorded (an unknown task, a full disk)."""


@dataclass(frozen=True)
class Rig:
    """The cameras a demonstration is filmed with. The default is the tripods' RealSense-like 640x480 at 10 Hz,
    a pinhole, both views started together; `distortion` (OpenCV's coefficients) puts a lens on both, and
    `view1_start_s` starts the second video that much later than the first."""

    width: int = 640
    height: int = 480
    fov_y_deg: float = 51.0
    frame_rate_hz: float = RATE
    distortion: tuple[float, ...] = ()
    view1_start_s: float = 0.0

    def optics(self) -> dict:
        """TripodCamera's fields for this rig (a render finer than 640 px wide is not supersampled: its pixels
        are already half the size)."""
        return dict(fov_y_deg=self.fov_y_deg, supersample=2 if self.width <= 640 else 1,
                    distortion=tuple(self.distortion))

    @classmethod
    def for_task(cls, task: str) -> "Rig":
        """The tripods at the task's own frame rate (Task.frame_rate_hz): what `tia collect` films with unless told."""
        return cls(frame_rate_hz=TASKS[task].frame_rate_hz)

    def first_frames(self) -> list[int]:
        return [0, int(round(self.view1_start_s * self.frame_rate_hz))]


@dataclass(frozen=True)
class Perturbations:
    """Which demonstrations are perturbed, and when: each seed by its own draw, `share` of them on average, at a
    time drawn from `window_s` (seconds into the demonstration)."""

    share: float = 0.0
    window_s: tuple[float, float] = (1.0, 2.5)

    def __post_init__(self):
        if not 0.0 <= self.share <= 1.0:
            raise CollectError(f"--perturb-share {self.share}: expected a share from 0 to 1")
        a, b = self.window_s
        if not (np.isfinite(a) and np.isfinite(b) and 0.0 < a <= b):
            raise CollectError(f"--perturb-window {a},{b}: expected seconds 0 < A <= B")

    def time_for(self, seed: int) -> float | None:
        """When demonstration `seed` is perturbed, or None (its own stream: the others' draws are as before)."""
        rng = np.random.default_rng([seed, 2718])
        perturbed, at = rng.random() < self.share, rng.uniform(*self.window_s)
        return float(at) if perturbed else None


@dataclass
class CollectStats:
    kept: int = 0
    discarded: int = 0
    seeds: list[int] = field(default_factory=list)  # the kept episodes' seeds
    demo_seconds: float = 0.0  # simulated seconds of the kept episodes
    wall_seconds: float = 0.0  # all episodes, discarded ones included


def _episode_folders(out: Path) -> list[Path]:
    return sorted(p for p in out.glob("episode_*") if p.is_dir())


def prepare_out(out: Path, overwrite: bool) -> None:
    """Checks `out` can take a fresh set of episodes; with `overwrite`, removes only episodes this tool wrote."""
    if out.exists() and not out.is_dir():
        raise CollectError(f"--out {out}: is a file, expected a folder for the episodes")
    existing = _episode_folders(out) if out.exists() else []
    if existing and not overwrite:
        raise CollectError(f"--out {out}: already holds {len(existing)} episodes; pass --overwrite to replace them")
    for folder in existing:
        try:
            ours = json.loads((folder / "meta.json").read_text()).get("written_by") == WRITER
        except (OSError, ValueError):
            ours = False
        if not ours:
            raise CollectError(f"--out {out}: {folder.name} was not written by `{WRITER}`; refusing to delete it")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = temporary_folder(out / "probe")
        probe.rmdir()
    except OSError as e:
        raise CollectError(f"--out {out}: cannot write there ({e.strerror})") from None
    for folder in existing:
        shutil.rmtree(folder)


def _write_video(path: Path, frames: list[np.ndarray], rate: float = RATE) -> None:
    height, width = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), rate, (width, height))
    if not writer.isOpened():
        raise CollectError(f"{path}: OpenCV cannot write MPEG-4 video here")
    for rgb in frames:
        writer.write(np.ascontiguousarray(rgb[..., ::-1]))
    writer.release()


@dataclass
class _Film:
    tool_poses: list  # per frame X_TaskTool 4x4
    camera_poses: list  # per frame, per view X_TaskCamera 4x4
    views: list  # per view (rgb, hand mask, tool mask) lists, one entry per frame
    frames: int
    perturbation: dict | None
    status: dict  # the success monitor's at the end


def _film(station, meshcat, fps: float, perturb_at: float | None, seed: int) -> _Film:
    """Simulates the person until the task is done (and AFTER_SUCCESS_S more) or its time is up, reading the
    ground truth and both views every frame; the task's perturbation at `perturb_at` where asked."""
    simulator = Simulator(station.diagram)
    context = simulator.get_mutable_context()
    station.SetInitialState(context)
    if station.visualizer is not None:
        meshcat.Delete()
        station.visualizer.StartRecording(set_transforms_while_recording=False)
    simulator.Initialize()
    plant_context = station.plant.GetMyContextFromRoot(context)
    tool_poses, camera_poses = [], []
    hand_index, tool_index = int(station.hand_body.index()), int(station.tool_body.index())
    X_TaskW = station.X_WTask.inverse()
    views = [([], [], []) for _ in station.cameras]  # rgb, hand mask, tool mask per view

    def read_state():
        X_WTool = station.plant.EvalBodyPoseInWorld(plant_context, station.tool_body)
        tool_poses.append((X_TaskW @ X_WTool).GetAsMatrix4())
        camera_poses.append([(X_TaskW @ station.plant.EvalBodyPoseInWorld(plant_context, body)).GetAsMatrix4()
                             for body in station.camera_bodies])

    def read_images():
        for camera, image, (rgb, hand, tool) in zip(station.cameras, station.images, views):
            image_context = image.GetMyContextFromRoot(context)
            colour = np.array(image.GetOutputPort("rgb").Eval(image_context))
            label = image.GetOutputPort("label").Eval(image_context)
            if camera.lens is not None:  # the padded pinhole render as the lens shows it
                colour, label = camera.lens(colour), camera.lens(label, labels=True)
            rgb.append(colour)
            hand.append(label == hand_index)
            tool.append(label == tool_index)

    read_state()  # t = 0
    limit = station.task.duration
    k, done_at, period, perturbation = 0, None, 1.0 / fps, None
    while True:
        k += 1
        simulator.AdvanceTo(k * period)  # Drake's sample times are k * period; k / fps misses some by an ulp
        if perturb_at is not None and perturbation is None and context.get_time() >= perturb_at:
            # frame k, rendered from this state, is the first to show it
            perturbation = {"time_s": round(context.get_time(), 6),
                            **station.Perturb(context, np.random.default_rng([seed, 4242]))}
            done_at = None
        read_images()  # frame k - 1, rendered at (k - 1) * period
        status = station.status(context)
        if status["success"] and done_at is None:
            done_at = context.get_time()
        finished = done_at is not None and context.get_time() >= done_at + AFTER_SUCCESS_S and \
            (perturb_at is None or perturbation is not None)
        if finished or k * period >= limit:
            break
        read_state()
    frames = k  # frames 0 .. k-1
    return _Film(tool_poses[:frames], camera_poses[:frames], views, frames, perturbation, station.status(context))


def record_episode(task: str, seed: int, folder: Path, tempo: float, playback: bool = True, meshcat=None,
                   wobble_deg: float = 0.0, tool_visual=None, view0: tuple | None = None,
                   rig: Rig | None = None, perturb_at: float | None = None) -> dict:
    """Simulates and writes one demonstration into `folder` (which must exist and be empty); returns meta. `rig`:
    the cameras (default Rig.for_task); `perturb_at`: the task's perturbation at that time (s), and success
    counted only after it."""
    rig = Rig.for_task(task) if rig is None else rig
    fps = rig.frame_rate_hz
    cameras = tripod_cameras(seed, width=rig.width, height=rig.height, wobble_deg=wobble_deg, view0=view0,
                             **rig.optics())
    station = MakeHumanStation(task=task, seed=seed, cameras=cameras, rate=RATE, speed=tempo, wobble_deg=wobble_deg,
                               meshcat=meshcat if playback else None, tool_visual=tool_visual, view0=view0,
                               frame_rate=fps, perturbed=perturb_at is not None)
    film = _film(station, meshcat, fps, perturb_at, seed)
    tool_poses, camera_poses, views, frames, perturbation = (film.tool_poses, film.camera_poses, film.views,
                                                             film.frames, film.perturbation)
    first = rig.first_frames()
    if first[1] >= frames - 1:
        raise CollectError(f"view1 starts {rig.view1_start_s} s in, after the {frames / fps:.1f} s demonstration")
    for view, (rgb, _, _), start in zip(station.cameras, views, first):
        _write_video(folder / f"{view.name}.mp4", rgb[start:], fps)
    cameras = {"views": [{"name": c.name, "width": c.width, "height": c.height, "K": c.K().round(6).tolist(),
                          "distortion": list(c.distortion) or [0.0] * 5} for c in station.cameras]}
    write_atomic(folder / "cameras.json", json.dumps(cameras, indent=1) + "\n")
    X_TaskCamera = np.array(camera_poses).transpose(1, 0, 2, 3)  # [V, T, 4, 4]
    with open(folder / "ground_truth.npz", "wb") as f:
        np.savez_compressed(f, X_TaskCamera=X_TaskCamera, X_TaskTool=np.stack(tool_poses),
                            X_WTask=station.X_WTask.GetAsMatrix4(),
                            hand_mask=np.stack([np.stack(v[1]) for v in views]),
                            tool_mask=np.stack([np.stack(v[2]) for v in views]), tool=station.task.tool,
                            first_frame=np.array(first),
                            **({} if tool_visual is None else {"X_ToolVisual": tool_visual.X_ToolVisual}))
    status = film.status
    meta = {"written_by": WRITER, "task": task, "tool": station.task.tool, "seed": seed, "frame_rate_hz": fps,
            "frames": frames, "timestamps_s": [round(j / fps, 6) for j in range(frames)],
            "success": status["success"], "completion_time_s": status["completion_time_s"],
            "tempo": tempo, "camera_wobble_deg": wobble_deg,
            "hand": {"skin_rgb": list(station.look.skin), "sleeve_rgb": list(station.look.sleeve)},
            "episode": station.episode, "views": [c.name for c in station.cameras]}
    if perturb_at is not None:  # None where the demonstration ended first
        meta["perturbation"] = perturbation
    if rig != Rig.for_task(task):  # filmed otherwise (cameras.json has the lens; the views' start is ground truth only)
        meta["rig"] = {"width": rig.width, "height": rig.height, "fov_y_deg": rig.fov_y_deg, "frame_rate_hz": fps}
    if view0 is not None:  # the first camera stood where asked (the robot's camera), not drawn by seed
        meta["view0"] = {"eye": [float(v) for v in view0[0]], "target": [float(v) for v in view0[1]]}
    if tool_visual is not None:  # what the cameras saw in the hand: a scan (see human/scanned_tool.py)
        meta["tool_visual"] = {"mesh": str(tool_visual.source), "texture": None if tool_visual.source_texture is None
                               else str(tool_visual.source_texture)}
    write_atomic(folder / "meta.json", json.dumps(meta, indent=1) + "\n")
    if station.visualizer is not None:
        station.visualizer.StopRecording()
        station.visualizer.PublishRecording()
        write_atomic(folder / "playback.html", meshcat.StaticHtml())
    return meta


def check_request(task: str, episodes: int, wobble_deg: float = 0.0, view0: tuple | None = None,
                  seed: int = 0) -> None:
    if not 0 <= seed < 2**32:
        raise CollectError(f"--seed {seed}: expected a seed, 0 <= seed < 2^32")
    if not 0.0 <= wobble_deg <= 3.0:
        raise CollectError(f"--wobble {wobble_deg}: expected 0 (tripods) to 3 degrees")
    if task not in TASKS:
        raise CollectError(f"--task {task}: unknown task; expected one of {', '.join(sorted(TASKS))}")
    if episodes < 1:
        raise CollectError(f"--episodes {episodes}: expected at least 1")
    if view0 is not None:
        try:
            tripod_cameras(0, view0=view0)
        except ValueError as e:
            raise CollectError(f"--view0: {e}") from None


def recorded_so_far(task: str, out: Path, seed: int) -> tuple[CollectStats, int]:
    """The episodes already in `out` as `collect(task, n, out, seed)` wrote them, and the next seed to try.
    Recording is deterministic per seed (same videos, byte for byte), so continuing from there gives what
    recording all of them at once gives."""
    stats = CollectStats()
    last = seed - 1
    for j, folder in enumerate(_episode_folders(out)):
        try:
            meta = json.loads((folder / "meta.json").read_text())
        except (OSError, ValueError):
            raise CollectError(f"{folder}: no readable meta.json; cannot extend {out}") from None
        if (folder.name != f"episode_{j:04d}" or meta.get("written_by") != WRITER or meta.get("task") != task
                or not isinstance(meta.get("seed"), int) or meta["seed"] <= last):
            raise CollectError(f"{folder}: not episode {j} of a `{WRITER} --task {task} --seed {seed}` run; "
                               f"cannot extend {out}")
        last = meta["seed"]
        stats.kept += 1
        stats.seeds.append(last)
        stats.demo_seconds += meta["frames"] / meta.get("frame_rate_hz", RATE)
    stats.discarded = last - seed + 1 - stats.kept
    return stats, last + 1


def collect(task: str, episodes: int, out: Path, seed: int = 0, overwrite: bool = False, playback: bool = True,
            progress=None, wobble_deg: float = 0.0, tool_visual=None, view0: tuple | None = None,
            extend: bool = False, rig: Rig | None = None,
            perturbations: Perturbations = Perturbations()) -> CollectStats:
    """Records `episodes` successful demonstrations of `task` into `out`, seeds from `seed` on (`view0`:
    (eye, target) of the first camera in the task frame, e.g. the robot camera's; else drawn by seed).
    `extend`: `out` holds the first episodes of this same request (same task, seed and cameras): keep them and
    record only the rest (the caller checks the cameras; see `recorded_so_far`). `rig`: the cameras (default
    Rig.for_task); `perturbations`: which demonstrations are disturbed mid-motion (none by default)."""
    check_request(task, episodes, wobble_deg, view0, seed)  # before anything is written
    rig = Rig.for_task(task) if rig is None else rig
    out = Path(out)
    if extend:
        stats, s = recorded_so_far(task, out, seed)
    else:
        prepare_out(out, overwrite)
        stats, s = CollectStats(), seed
    meshcat = None
    if playback:
        meshcat = MakeMeshcat(0)
    while stats.kept < episodes:
        rng = np.random.default_rng([s, 1618])
        mean, spread = HUMAN_TEMPO.get(task, (1.0, 0.15))
        tempo = mean * rng.uniform(1.0 - spread, 1.0 + spread)
        final = out / f"episode_{stats.kept:04d}"
        tmp = temporary_folder(final)
        start = time.perf_counter()
        try:
            meta = record_episode(task, s, tmp, tempo, playback, meshcat, wobble_deg, tool_visual, view0, rig,
                                  perturbations.time_for(s))
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        stats.wall_seconds += time.perf_counter() - start
        if meta["success"]:
            replace_folder(tmp, final)
            stats.kept += 1
            stats.seeds.append(s)
            stats.demo_seconds += meta["frames"] / meta.get("frame_rate_hz", RATE)
        else:
            shutil.rmtree(tmp, ignore_errors=True)
            stats.discarded += 1
        if progress is not None:
            progress(s, meta["success"])
        s += 1
    return stats
