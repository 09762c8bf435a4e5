"""Simulated human demonstrations: the hand rig does the task, the recording is ordinary video plus
ground truth that agrees with it, and bad requests fail in one line without losing anything."""

import json
import logging
from pathlib import Path

import cv2
import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator

from tia_drake import MODELS_DIR
from tia_drake.human.hand import HandLook
from tia_drake.human.record import CollectError, Perturbations, collect, record_episode
from tia_drake.human.station import MakeHumanStation, sees_board, tripod_cameras
from tia_drake.perception.tool_model import load_tool_mesh
from tia_drake.tasks import get_task

logging.getLogger("drake").setLevel(logging.ERROR)


def _project(mesh, X_CameraTool: RigidTransform, K: np.ndarray, size, s: int = 4) -> np.ndarray:
    """Silhouette of `mesh` posed at X_CameraTool through the pinhole K: triangles filled at `s` x `s`
    sub-pixels, a pixel in when more than half of it is covered (as a renderer samples pixel centres)."""
    p = (X_CameraTool.GetAsMatrix4() @ np.c_[mesh.vertices, np.ones(len(mesh.vertices))].T)[:3].T
    uv = (p @ K.T)[:, :2] / p[:, 2:3]
    fine = np.zeros((size[0] * s, size[1] * s), np.uint8)
    for tri in np.round((uv[mesh.faces] * s + (s - 1) / 2) * 16).astype(np.int32):  # 4 bits of sub-pixel precision
        cv2.fillConvexPoly(fine, tri, 1, lineType=cv2.LINE_8, shift=4)
    return fine.reshape(size[0], s, size[1], s).mean(axis=(1, 3)) > 0.5


@pytest.fixture(scope="module")
def hammer_episode(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("demos") / "hammer"
    stats = collect("hammer", 1, out, seed=3, playback=True)
    assert stats.kept == 1 and stats.discarded == 0
    return out / "episode_0000"


def test_an_episode_is_two_videos_intrinsics_meta_ground_truth_and_a_playback(hammer_episode):
    names = sorted(p.name for p in hammer_episode.iterdir())
    assert names == ["cameras.json", "ground_truth.npz", "meta.json", "playback.html", "view0.mp4", "view1.mp4"]
    meta = json.loads((hammer_episode / "meta.json").read_text())
    cameras = json.loads((hammer_episode / "cameras.json").read_text())
    assert meta["task"] == "hammer" and meta["success"] and meta["frame_rate_hz"] == 10.0
    assert all(set(v) == {"name", "width", "height", "K", "distortion"} for v in cameras["views"])  # no extrinsics
    truth = np.load(hammer_episode / "ground_truth.npz")
    for k, view in enumerate(cameras["views"]):
        video = cv2.VideoCapture(str(hammer_episode / f"{view['name']}.mp4"))
        frames = []
        while (frame := video.read()[1]) is not None:
            frames.append(frame)
        assert len(frames) == meta["frames"] == truth["X_TaskTool"].shape[0] == truth["tool_mask"].shape[1]
        assert frames[0].shape == (view["height"], view["width"], 3)
        assert truth["hand_mask"][k].any(axis=(1, 2)).mean() > 0.5  # the hand is in view most of the time


def _silhouette_ious(episode: Path) -> list[float]:
    """Per frame and view: IoU of the ground-truth tool projected (hand in front removed) and its label mask."""
    cameras = json.loads((episode / "cameras.json").read_text())["views"]
    truth = np.load(episode / "ground_truth.npz")
    mesh = load_tool_mesh(MODELS_DIR / "tools" / str(truth["tool"]))  # the tool's part meshes, from the models
    ious = []
    for k, view in enumerate(cameras):
        K = np.array(view["K"])
        for j in range(truth["X_TaskTool"].shape[0]):
            tool = truth["tool_mask"][k, j]
            if tool.sum() < 150:  # the tool (almost) out of view or hidden
                continue
            X_CameraTask = RigidTransform(truth["X_TaskCamera"][k, j]).inverse()
            X_CameraTool = X_CameraTask @ RigidTransform(truth["X_TaskTool"][j])
            projected = _project(mesh, X_CameraTool, K, tool.shape) & ~truth["hand_mask"][k, j]  # the hand in front
            ious.append((projected & tool).sum() / (projected | tool).sum())
    return ious


def test_the_ground_truth_tool_projects_onto_its_label_mask(hammer_episode):
    ious = _silhouette_ious(hammer_episode)
    assert len(ious) > 20 and np.median(ious) >= 0.97 and np.min(ious) >= 0.9, (np.median(ious), np.min(ious))


def test_hand_held_cameras_sway_and_their_ground_truth_follows(tmp_path):
    stats = collect("hammer", 1, tmp_path / "held", seed=5, playback=False, wobble_deg=1.0)
    episode = tmp_path / "held" / "episode_0000"
    truth = np.load(episode / "ground_truth.npz")
    path = truth["X_TaskCamera"][:, :, :3, 3]
    assert stats.kept == 1 and np.all(np.ptp(path, axis=1).max(axis=1) > 0.003)  # each camera moved
    assert json.loads((episode / "meta.json").read_text())["camera_wobble_deg"] == 1.0
    ious = _silhouette_ious(episode)  # per-frame camera poses: the projection still lands on the mask
    assert len(ious) > 20 and np.median(ious) >= 0.97 and np.min(ious) >= 0.9, (np.median(ious), np.min(ious))
    with pytest.raises(CollectError, match="--wobble"):
        collect("hammer", 1, tmp_path / "x", wobble_deg=10.0)


def test_the_hand_rig_does_each_task():
    for task in ("flip_egg", "wine"):
        station = MakeHumanStation(task=task, seed=1, cameras=[])
        simulator = Simulator(station.diagram)
        context = simulator.get_mutable_context()
        station.SetInitialState(context)
        simulator.AdvanceTo(station.task.duration if task != "wine" else 15.0)
        assert station.status(context)["success"], task


def test_same_seed_same_person_and_cameras_and_other_seeds_differ():
    assert HandLook.from_seed(4) == HandLook.from_seed(4)
    assert len({HandLook.from_seed(s) for s in range(12)}) > 6
    a, b = tripod_cameras(4), tripod_cameras(4)
    assert all(x.X_TaskCamera.IsExactlyEqualTo(y.X_TaskCamera) for x, y in zip(a, b))
    for seed in range(20):
        first, second = (c.X_TaskCamera for c in tripod_cameras(seed))
        target = np.array([-0.12, 0.0, 0.08])
        distances = [np.linalg.norm(X.translation() - target) for X in (first, second)]
        assert all(0.55 < d < 1.25 for d in distances)
        u, v = (X.translation()[:2] - target[:2] for X in (first, second))
        apart = np.degrees(np.arccos(u @ v / np.linalg.norm(u) / np.linalg.norm(v)))
        assert 25.0 < apart < 95.0
        assert all(sees_board(c) for c in tripod_cameras(seed))  # the whole board in both views


def test_the_first_camera_can_stand_where_the_robots_camera_will():
    from tia_drake.evaluation.end_to_end import DEFAULT_CAMERA
    from tia_drake.frames import camera_look_at

    fixed = tripod_cameras(7, view0=DEFAULT_CAMERA)
    assert fixed[0].X_TaskCamera.IsNearlyEqualTo(camera_look_at(np.array(DEFAULT_CAMERA[0]),
                                                                np.array(DEFAULT_CAMERA[1])), 1e-12)
    assert all(sees_board(c) for c in fixed)
    target = np.array([-0.12, 0.0, 0.08])
    for seed in range(12):  # the second camera 30-90 degrees round from the fixed first, as a drawn pair is
        first, second = (c.X_TaskCamera.translation()[:2] - target[:2]
                         for c in tripod_cameras(seed, view0=DEFAULT_CAMERA))
        assert 25.0 < np.degrees(np.arccos(first @ second / np.linalg.norm(first) / np.linalg.norm(second))) < 95.0
    with pytest.raises(ValueError, match="ChArUco board is not in view"):
        tripod_cameras(7, view0=((0.2, -0.2, 0.3), (0.0, 0.0, 0.04)))  # close on the nail: the board is out of view


def test_bad_requests_fail_in_one_line_and_keep_what_is_there(tmp_path, hammer_episode):
    with pytest.raises(CollectError, match="unknown task"):
        collect("juggling", 1, tmp_path / "x")
    assert not (tmp_path / "x").exists()
    with pytest.raises(CollectError, match="already holds 1 episodes"):
        collect("hammer", 1, hammer_episode.parent)
    foreign = tmp_path / "foreign"
    (foreign / "episode_0000").mkdir(parents=True)
    (foreign / "episode_0000" / "notes.txt").write_text("mine")
    with pytest.raises(CollectError, match="not written by"):
        collect("hammer", 1, foreign, overwrite=True)
    assert (foreign / "episode_0000" / "notes.txt").read_text() == "mine"
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    with pytest.raises(CollectError, match="cannot write there"):
        collect("hammer", 1, blocker / "demos")
    with pytest.raises(CollectError, match="is a file"):
        collect("hammer", 1, blocker)


def test_a_failed_demonstration_is_discarded_and_leaves_nothing(tmp_path, monkeypatch):
    import tia_drake.human.record as record

    real = record.record_episode

    def clumsy(task, seed, folder, tempo, *rest):  # seed 0 swings far too slowly to finish in its time
        if seed != 0:
            return real(task, seed, folder, tempo, *rest)
        with monkeypatch.context() as patch:  # ... and has 1.5 s, not 8, to fail in (the test's run time)
            patch.setattr(type(get_task(task)), "duration", 1.5)
            return real(task, seed, folder, tempo * 0.05, *rest)

    monkeypatch.setattr(record, "record_episode", clumsy)
    stats = collect("hammer", 1, tmp_path / "demos", seed=0, playback=False)
    assert stats.discarded >= 1 and stats.kept == 1 and stats.seeds[0] >= 1
    assert sorted(p.name for p in (tmp_path / "demos").iterdir()) == ["episode_0000"]


def test_each_task_is_filmed_at_its_own_frame_rate_unless_told(tmp_path, monkeypatch):
    """The kick and the flips at the D415's 30 Hz, the rest at 10 Hz; `tia collect --fps` and a Rig override it."""
    import tia_drake.human.record as record
    from tia_drake.cli import make_parser
    from tia_drake.commands.collect import _rig

    filmed = {}

    def quick(task, seed, folder, tempo, playback, meshcat, wobble, visual, view0, rig, perturb_at=None):
        filmed[task] = rig.frame_rate_hz
        folder.mkdir(parents=True, exist_ok=True)
        return {"written_by": record.WRITER, "task": task, "seed": seed, "frames": 30, "success": True}

    monkeypatch.setattr(record, "record_episode", quick)
    for task in ("hammer", "soccer", "flip_egg", "scoop"):
        collect(task, 1, tmp_path / task, playback=False)
    assert filmed == {"hammer": 10.0, "soccer": 30.0, "flip_egg": 30.0, "scoop": 10.0}
    collect("soccer", 1, tmp_path / "slow", playback=False, rig=record.Rig(frame_rate_hz=10.0))
    assert filmed["soccer"] == 10.0
    parse = make_parser().parse_args
    assert _rig(parse(["collect", "--task", "soccer", "--out", "x"])).frame_rate_hz == 30.0
    assert _rig(parse(["collect", "--task", "soccer", "--out", "x", "--fps", "15"])).frame_rate_hz == 15.0


def test_extending_a_collection_keeps_its_episodes_and_matches_recording_all_at_once(tmp_path, monkeypatch):
    """`extend` goes on from the seed after the last kept episode (recordings are deterministic per seed), with
    the discarded ones counted as a single run would; a folder of another request is refused, untouched."""
    import tia_drake.human.record as record

    def quick(task, seed, folder, tempo, *rest):  # the bookkeeping only: every third seed fails its task
        folder.mkdir(parents=True, exist_ok=True)
        meta = {"written_by": record.WRITER, "task": task, "seed": seed, "frames": 30, "success": seed % 3 != 1}
        (folder / "meta.json").write_text(json.dumps(meta))
        return meta

    monkeypatch.setattr(record, "record_episode", quick)
    whole = collect("hammer", 5, tmp_path / "whole", seed=10, playback=False)
    collect("hammer", 2, tmp_path / "grown", seed=10, playback=False)
    first = (tmp_path / "grown" / "episode_0001" / "meta.json").stat().st_mtime_ns
    grown = collect("hammer", 5, tmp_path / "grown", seed=10, playback=False, extend=True)
    assert (grown.kept, grown.discarded, grown.seeds) == (whole.kept, whole.discarded, whole.seeds) == (
        5, 3, [11, 12, 14, 15, 17])
    assert grown.demo_seconds == whole.demo_seconds == 15.0
    assert (tmp_path / "grown" / "episode_0001" / "meta.json").stat().st_mtime_ns == first  # kept, not redone
    assert sorted(p.name for p in (tmp_path / "grown").iterdir()) == [f"episode_{j:04d}" for j in range(5)]
    with pytest.raises(CollectError, match="not episode 0 of a `tia collect --task soccer --seed 10` run"):
        collect("soccer", 6, tmp_path / "grown", seed=10, playback=False, extend=True)
    (tmp_path / "grown" / "episode_0002").rename(tmp_path / "grown" / "episode_0009")  # a gap
    with pytest.raises(CollectError, match="episode_0003: not episode 2"):
        collect("hammer", 6, tmp_path / "grown", seed=10, playback=False, extend=True)
    assert len(list((tmp_path / "grown").iterdir())) == 5


def test_a_share_of_the_seeds_is_perturbed_each_at_its_own_time_and_a_larger_share_keeps_them(capsys):
    seeds = range(1000, 3000)
    assert all(Perturbations().time_for(s) is None for s in seeds)  # none by default
    third = {s: Perturbations(0.3).time_for(s) for s in seeds}
    chosen = {s for s, t in third.items() if t is not None}
    assert 0.27 < len(chosen) / len(seeds) < 0.33
    assert all(1.0 <= third[s] <= 2.5 for s in chosen) and len({third[s] for s in chosen}) == len(chosen)
    assert {s for s in seeds if Perturbations(0.6).time_for(s) is not None} >= chosen  # each seed's own draw
    assert Perturbations(0.3).time_for(1234) == Perturbations(0.3).time_for(1234)
    # the parsers spell the default window out (building them imports no simulator): it must be Perturbations'
    from tia_drake.cli import make_parser
    from tia_drake.commands.collect import parse_window

    parser = make_parser()
    a, b = Perturbations().window_s
    assert parse_window(parser.parse_args(["collect", "--task", "hammer", "--out", "x"]).perturb_window) == (a, b)
    with pytest.raises(SystemExit):
        parser.parse_args(["pipeline", "--help"])
    assert f"{a}-{b} s in" in " ".join(capsys.readouterr().out.split())
    for bad in (dict(share=1.5), dict(share=float("nan")), dict(share=0.5, window_s=(2.0, 1.0)),
                dict(share=0.5, window_s=(0.0, 1.0)), dict(share=0.5, window_s=(1.0, float("inf")))):
        with pytest.raises(CollectError, match="perturb"):
            Perturbations(**bad)


def test_a_perturbed_demonstration_moves_the_nail_and_the_person_strikes_it_where_it_went(tmp_path):
    """The nail jumps 1.7 s in, before the first blow; the demonstration succeeds only after that (the latch
    is cleared), and the hammer's lowest points afterwards lie over the nail's new place, not its old one."""
    meta = record_episode("hammer", 1000, tmp_path, 1.0, playback=False,
                          perturb_at=1.7)
    moved = meta["perturbation"]
    assert moved is not None and 1.7 <= moved["time_s"] < 1.8 and meta["episode"]["perturbation"]
    old, new = np.array(moved["nail_xy_from"]), np.array(moved["nail_xy_to"])
    assert np.linalg.norm(new - old) >= 0.04
    assert meta["success"] and meta["completion_time_s"] > moved["time_s"]
    with np.load(tmp_path / "ground_truth.npz") as truth:
        p = truth["X_TaskTool"][:, :3, 3]
    after = p[int(np.ceil(moved["time_s"] * meta["frame_rate_hz"])):]
    low = after[after[:, 2] < after[:, 2].min() + 0.01]  # the blows' bottoms
    assert np.linalg.norm(low[:, :2] - new, axis=1).max() < 0.015
    assert np.linalg.norm(low[:, :2] - old, axis=1).min() > 0.025
