"""`tia export-lerobot`: a `tia process` (or `tia record-demos`) replay buffer as a LeRobotDataset, v3.0 layout.

One LeRobot episode per buffer episode (a run of one view's steps). Its frames carry ``observation.image`` (the
128 x 128 policy image, one mp4 for all episodes: H.264 in RGB at qp 0, which decodes to the very pixels written,
so a LeRobot loader's frames equal the zarr's), ``observation.state`` (X_TaskTool now), ``action`` (X_TaskTool
at the next step) and ``observation.tool_fit_iou`` (how well the tracked tool fitted, where perception gave it).
Poses are xyz in metres plus the rotation's first two columns (rotation 6D), in the task frame: the ChArUco
board's frame (scene_data BOARD), which ``meta/info.json`` states beside each feature's names, with where each
episode came from. Layout (LeRobot's v3.0): ``meta/info.json``, ``meta/stats.json``, ``meta/tasks.parquet``,
``meta/episodes/chunk-000/file-000.parquet``, ``data/chunk-000/file-000.parquet``,
``videos/observation.image/chunk-000/file-000.mp4``. Written in a temporary folder, renamed when whole.
"""

from __future__ import annotations

import fractions
import json
import shutil
from pathlib import Path

import av
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from tia_drake.errors import TiaError
from tia_drake.files import replace_folder, temporary_folder
from tia_drake.policy.dataset import ReplayBuffer

CODEBASE_VERSION = "v3.0"
IMAGE_KEY = "observation.image"
POSE_NAMES = ["x", "y", "z", "r11", "r21", "r31", "r12", "r22", "r32"]
CONVENTION = ("X_TaskTool: the tool's pose in the task frame, the ChArUco board's frame on the table (x along its "
              "rows of squares, z up; tia_drake/scene_data.py BOARD), as xyz in metres and the first two columns of "
              "the rotation matrix (rotation 6D). observation.state is the pose at the frame, action at the next.")


class ExportError(TiaError, ValueError):
    """An export that cannot be written: an --out that holds a dataset already, a buffer it cannot read."""


def _chunk(kind: str) -> str:
    return f"{kind}/chunk-000/file-000"


def _features(buffer: ReplayBuffer, fps: float) -> dict:
    h, w = buffer.image.shape[1:3]
    pose = {"dtype": "float32", "shape": [9], "names": POSE_NAMES}
    features = {
        IMAGE_KEY: {"dtype": "video", "shape": [h, w, 3], "names": ["height", "width", "channels"],
                    "info": {"video.height": h, "video.width": w, "video.codec": "h264", "video.pix_fmt": "rgb24",
                             "video.is_depth_map": False, "video.fps": fps, "video.channels": 3,
                             "has_audio": False}},
        "observation.state": dict(pose), "action": dict(pose)}
    if buffer.fit_iou is not None:
        features["observation.tool_fit_iou"] = {"dtype": "float32", "shape": [1], "names": None}
    for key, dtype in (("timestamp", "float32"), ("frame_index", "int64"), ("episode_index", "int64"),
                       ("index", "int64"), ("task_index", "int64")):
        features[key] = {"dtype": dtype, "shape": [1], "names": None}
    return features


def _write_video(path: Path, images: np.ndarray, fps: float) -> None:
    """Every frame, losslessly (libx264rgb at qp 0), frame k at pts k of time base 1/fps."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with av.open(str(path), mode="w") as container:
        rate = fractions.Fraction(fps).limit_denominator(1000)
        stream = container.add_stream("libx264rgb", rate=rate)
        stream.width, stream.height = images.shape[2], images.shape[1]
        stream.pix_fmt = "rgb24"
        stream.options = {"qp": "0", "preset": "veryfast"}
        stream.time_base = 1 / rate
        for k, image in enumerate(images):
            frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(image), format="rgb24")
            frame.pts = k
            for packet in stream.encode(frame):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)


def _stats(values: np.ndarray) -> dict:
    """LeRobot's per-feature statistics over axis 0 (images: per channel, in [0, 1], shaped [3, 1, 1])."""
    if values.ndim == 4:
        per_channel = values.reshape(-1, 3).astype(np.float64) / 255.0
        shape = (3, 1, 1)
        out = {k: getattr(np, k)(per_channel, axis=0).reshape(shape) for k in ("min", "max", "mean", "std")}
    else:
        v = values.reshape(len(values), -1).astype(np.float64)
        out = {k: getattr(np, k)(v, axis=0) for k in ("min", "max", "mean", "std")}
    return {**{k: np.asarray(a).tolist() for k, a in out.items()}, "count": [int(len(values))]}


def _columns(buffer: ReplayBuffer, fps: float) -> dict:
    """The data parquet's columns, frame by frame."""
    slices = buffer.episode_slices()
    episode = np.concatenate([np.full(s.stop - s.start, e) for e, s in enumerate(slices)])
    frame = np.concatenate([np.arange(s.stop - s.start) for s in slices])
    columns = {"observation.state": buffer.tool_pose, "action": buffer.action}
    if buffer.fit_iou is not None:
        columns["observation.tool_fit_iou"] = buffer.fit_iou
    columns.update(timestamp=(frame / fps).astype(np.float32), frame_index=frame.astype(np.int64),
                   episode_index=episode.astype(np.int64), index=np.arange(len(frame), dtype=np.int64),
                   task_index=np.zeros(len(frame), np.int64))
    return columns


def _table(columns: dict):
    arrays = {}
    for key, value in columns.items():
        if isinstance(value, list):  # strings, lists of strings
            arrays[key] = pa.array(value)
            continue
        value = np.asarray(value)
        if value.ndim == 2:  # a fixed-length vector per frame, as LeRobot's Sequence(length=n) features are stored
            arrays[key] = pa.FixedSizeListArray.from_arrays(pa.array(value.astype(np.float32).ravel()), value.shape[1])
        else:
            arrays[key] = pa.array(value)
    return pa.table(arrays)


def _episodes_table(buffer: ReplayBuffer, task: str, fps: float, sources: list) -> dict:
    slices = buffer.episode_slices()
    lengths = np.array([s.stop - s.start for s in slices])
    starts = np.array([s.start for s in slices])
    zeros = np.zeros(len(slices), np.int64)
    return {"episode_index": np.arange(len(slices), dtype=np.int64), "tasks": [[task]] * len(slices),
            "length": lengths.astype(np.int64), "data/chunk_index": zeros, "data/file_index": zeros,
            "dataset_from_index": starts.astype(np.int64), "dataset_to_index": (starts + lengths).astype(np.int64),
            f"videos/{IMAGE_KEY}/chunk_index": zeros, f"videos/{IMAGE_KEY}/file_index": zeros,
            f"videos/{IMAGE_KEY}/from_timestamp": starts / fps,
            f"videos/{IMAGE_KEY}/to_timestamp": (starts + lengths) / fps,
            "meta/episodes/chunk_index": zeros, "meta/episodes/file_index": zeros,
            "tia_source": [json.dumps(s) for s in sources] if sources else [""] * len(slices)}


def _tasks_table(tasks: list[str]):
    """meta/tasks.parquet as pandas writes a DataFrame indexed by the task strings (LeRobot reads it with
    pandas.read_parquet), without pandas: the index is the column pandas' schema metadata names."""
    pandas_meta = {"index_columns": ["__index_level_0__"], "column_indexes": [
        {"name": None, "field_name": None, "pandas_type": "unicode", "numpy_type": "object", "metadata": None}],
        "columns": [{"name": "task_index", "field_name": "task_index", "pandas_type": "int64", "numpy_type": "int64",
                     "metadata": None},
                    {"name": None, "field_name": "__index_level_0__", "pandas_type": "unicode",
                     "numpy_type": "object", "metadata": None}],
        "creator": {"library": "pyarrow", "version": pa.__version__}, "pandas_version": "2.2.0"}
    table = pa.table({"task_index": pa.array(range(len(tasks)), pa.int64()), "__index_level_0__": tasks})
    return table.replace_schema_metadata({b"pandas": json.dumps(pandas_meta).encode()})


def export_lerobot(dataset: str | Path, out: str | Path, repo_id: str | None = None) -> dict:
    """Writes the LeRobotDataset; returns its info.json."""
    dataset, out = Path(dataset), Path(out)
    if (out / "meta" / "info.json").exists() or (out.is_dir() and any(out.iterdir())):
        raise ExportError(f"--out {out}: already holds {'a LeRobotDataset' if (out / 'meta').exists() else 'files'}; "
                          "expected a new or empty folder")
    buffer = ReplayBuffer(dataset)
    fps = float(buffer.attrs.get("rate_hz", 10.0))
    task = str(buffer.attrs.get("task", "unknown"))
    sources = list(buffer.attrs.get("episodes", []))
    if sources and len(sources) != buffer.num_episodes:
        sources = []
    features = _features(buffer, fps)
    n = len(buffer.action)
    info = {"codebase_version": CODEBASE_VERSION, "robot_type": None, "total_episodes": buffer.num_episodes,
            "total_frames": n, "total_tasks": 1, "chunks_size": 1000, "data_files_size_in_mb": 100,
            "video_files_size_in_mb": 200, "fps": fps, "splits": {"train": f"0:{buffer.num_episodes}"},
            "data_path": "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet",
            "video_path": "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4",
            "features": features,
            "tia_drake": {"convention": CONVENTION, "source_dataset": str(dataset), "repo_id": repo_id or
                          f"local/{dataset.stem}", "attrs": {k: v for k, v in buffer.attrs.items() if k != "episodes"}}}
    if out.exists():
        out.rmdir()  # empty, checked above; the whole export is renamed into place
    tmp = temporary_folder(out)
    try:
        (tmp / "meta" / "episodes" / "chunk-000").mkdir(parents=True)
        (tmp / "data" / "chunk-000").mkdir(parents=True)
        columns = _columns(buffer, fps)
        pq.write_table(_table(columns), tmp / f"{_chunk('data')}.parquet")
        _write_video(tmp / "videos" / IMAGE_KEY / "chunk-000" / "file-000.mp4", buffer.image, fps)
        pq.write_table(_table(_episodes_table(buffer, task, fps, sources)), tmp / f"{_chunk('meta/episodes')}.parquet")
        pq.write_table(_tasks_table([task]), tmp / "meta" / "tasks.parquet")
        stats = {IMAGE_KEY: _stats(buffer.image)}
        stats.update({k: _stats(np.asarray(v)) for k, v in columns.items()})
        (tmp / "meta" / "stats.json").write_text(json.dumps(stats, indent=1))
        (tmp / "meta" / "info.json").write_text(json.dumps(info, indent=1))
        replace_folder(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return info
