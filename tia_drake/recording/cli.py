"""The `tia` subcommands for real recordings: `board`, `calibrate` and `export-lerobot` (cli.py adds them)."""

from __future__ import annotations


def add_recording(sub) -> None:
    board = sub.add_parser("board", help="the task frame's ChArUco board to print at true scale (PDF or PNG)")
    board.add_argument("--out", required=True, help="board.pdf (tiled on --paper) or board.png (at --dpi)")
    board.add_argument("--paper", default="a4", help="a4, letter, a3, tabloid or a2 (default: %(default)s)")
    board.add_argument("--dpi", type=int, default=300, help="a PNG's resolution (default: %(default)s)")
    board.set_defaults(module="board")

    cal = sub.add_parser("calibrate", help="a camera's intrinsics and lens distortion from views of the board")
    cal.add_argument("inputs", nargs="+", help="videos and/or images of the printed board, from one camera")
    cal.add_argument("--out", required=True, help="cameras.json to write (or to add this view to)")
    cal.add_argument("--name", default="view0", help="the view's name in cameras.json (default: %(default)s)")
    cal.add_argument("--model", default="standard",
                     help="distortion model: standard (k1 k2 p1 p2 k3), rational (8) or none (default: %(default)s)")
    cal.add_argument("--min-views", type=int, default=12,
                     help="distinct board views needed (default: %(default)s)")
    cal.set_defaults(module="calibrate")

    lr = sub.add_parser("export-lerobot", help="a `tia process` dataset as a LeRobotDataset (v3: parquet, mp4, meta)")
    lr.add_argument("dataset", help="dataset.zarr written by `tia process`")
    lr.add_argument("--out", required=True, help="folder for the LeRobotDataset (must not hold one already)")
    lr.add_argument("--repo-id", default=None, help="the dataset's repo_id in its metadata (default: local/<name>)")
    lr.set_defaults(module="export_lerobot")
