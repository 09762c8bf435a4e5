"""The `tia` command line: the argument parser, and the dispatch to tia_drake/commands/<command>.py.

Every error a user can fix is a TiaError: printed here as one line, `tia: error: ...`, with exit code 2, as
is an operating-system error (a full disk, a folder without write permission).
"""

import argparse
import importlib
import sys

from tia_drake import DIAGRAMS_DIR, MODELS_DIR
from tia_drake.errors import TiaError
from tia_drake.evaluation.cli import add_evaluate, add_experiment, add_pipeline
from tia_drake.recording.cli import add_recording

DEFAULT_SCENARIO = DIAGRAMS_DIR / "default.yaml"


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="tia", description="Tool-as-Interface in Drake.")
    sub = parser.add_subparsers(dest="command", required=True)
    _add_simulate(sub)
    _add_record_demos(sub)
    _add_collect(sub)
    _add_process(sub)
    _add_novel_view_quality(sub)
    _add_train_segmenter(sub)
    _add_train(sub)
    _add_ship(sub)
    _add_oracle(sub)
    add_evaluate(sub)
    add_pipeline(sub)
    add_experiment(sub)
    _add_playback(sub)
    add_recording(sub)
    return parser


def _add_simulate(sub) -> None:
    sim = sub.add_parser("simulate", help="run a scenario's deployment diagram and write its playback")
    sim.add_argument("scenario", nargs="?", default=str(DEFAULT_SCENARIO), help="scenario YAML (default: %(default)s)")
    sim.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    sim.add_argument("--duration", type=float, default=None, help="override the simulated seconds")
    sim.add_argument("--tool", default=None, help="override the scenario's tool (e.g. another pan)")
    sim.add_argument("--out", default=None, help="output folder (default: runs/<scenario>/<seed>)")
    sim.add_argument("--checkpoint", default=None, help="run this trained policy folder as the action source")
    sim.add_argument("--quiet", action="store_true", help="no progress bar")
    sim.set_defaults(module="simulate")


def _add_record_demos(sub) -> None:
    record = sub.add_parser("record-demos", help="record robot demonstrations (the task oracle) as a zarr dataset")
    record.add_argument("--task", required=True, help="task (hammer, soccer, scoop)")
    record.add_argument("--robot", default="ur5e", help="robot (default: %(default)s)")
    record.add_argument("--episodes", type=int, default=40, help="successful episodes to keep (default: 40)")
    record.add_argument("--seed-start", type=int, default=1000, help="first seed (default: 1000; evaluations use 0..)")
    record.add_argument("--out", required=True, help="dataset.zarr folder to write")
    record.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    record.add_argument("--quiet", action="store_true", help="no progress bar")
    record.set_defaults(module="record_demos")


def _add_collect(sub) -> None:
    col = sub.add_parser("collect", help="record simulated human demonstrations as two-view video")
    col.add_argument("--task", required=True, help="task (hammer, soccer, scoop, flip_egg, flip_bun, flip_patty, wine)")
    col.add_argument("--episodes", type=int, default=40, help="successful demonstrations to keep (default: 40)")
    col.add_argument("--out", required=True, help="folder for episode_NNNN/ (e.g. demos/hammer)")
    col.add_argument("--seed", type=int, default=0, help="first seed (default: 0); a failed demonstration moves on")
    col.add_argument("--overwrite", action="store_true", help="replace episodes an earlier `tia collect` wrote there")
    col.add_argument("--no-playback", action="store_true", help="skip each episode's playback.html")
    col.add_argument("--wobble", type=float, default=0.0,
                     help="hand-held cameras: sway amplitude in degrees (and 5 mm per degree); default 0, tripods")
    col.add_argument("--view0", default=None, metavar="EX,EY,EZ:TX,TY,TZ",
                     help="put the first camera there (task frame; e.g. where the robot's camera stands)")
    col.add_argument("--tool-visual", default=None,
                     help="a scanned tool mesh (metres) the hand holds instead of the tool's own look")
    col.add_argument("--tool-texture", default=None, help="the scan's texture image (when its .mtl does not name it)")
    col.add_argument("--size", default="640x480", metavar="WxH", help="image size (default: %(default)s)")
    col.add_argument("--fps", type=float, default=None,
                     help="frames per second of each view (default: the task's, 30 for soccer and the flips, else 10)")
    col.add_argument("--fov-y", type=float, default=51.0, help="vertical field of view, degrees (default: 51)")
    col.add_argument("--distortion", default=None, metavar="K1,K2,P1,P2,K3",
                     help="a lens on both cameras: OpenCV's distortion coefficients (default: a pinhole)")
    col.add_argument("--view1-start", type=float, default=0.0, metavar="S",
                     help="start the second video S seconds after the first, as two phones started by hand")
    col.add_argument("--perturb-share", type=float, default=0.0, metavar="F",
                     help="perturb about this share of the demonstrations mid-motion with the task's perturbation "
                          "(the nail moved, a meatball thrown in); the person re-plans (default: 0)")
    col.add_argument("--perturb-window", default="1.0,2.5", metavar="A,B",
                     help="a perturbed demonstration is perturbed at a time drawn from A to B s (default: %(default)s)")
    col.add_argument("--quiet", action="store_true", help="no progress bar")
    col.set_defaults(module="collect")


def _add_process(sub) -> None:
    proc = sub.add_parser("process", help="two-view human video -> tool poses in the task frame -> dataset.zarr")
    proc.add_argument("demos", help="folder of episode_NNNN/ recordings (e.g. demos/hammer)")
    proc.add_argument("--out", required=True, help="dataset.zarr to write (stages cached in <out>.cache/)")
    proc.add_argument("--tool-model", default=None, help="tool mesh file or folder (default: models/tools/<meta tool>)")
    proc.add_argument("--segmenter", default=str(MODELS_DIR / "perception" / "hand_net"),
                      help="hand segmenter folder from `tia train-segmenter`, or 'colour' (default: %(default)s)")
    proc.add_argument("--score", action="store_true", help="grade against each episode's ground_truth.npz")
    proc.add_argument("--jobs", type=int, default=1, help="episodes perceived at a time (default: 1)")
    proc.add_argument("--novel-views", type=int, default=0, metavar="K",
                      help="K synthetic camera views per run of steps, from the two-view reconstruction (default: 0)")
    proc.add_argument("--novel-seed", type=int, default=0, help="seed of the novel cameras (default: 0)")
    proc.add_argument("--novel-between", type=float, default=0.5,
                      help="share of novel cameras between the real two; the rest go around one (default: 0.5)")
    proc.add_argument("--novel-yaw", type=float, default=30.0, help="around a real camera: yaw range +- deg (30)")
    proc.add_argument("--novel-pitch", type=float, default=15.0, help="around a real camera: pitch range +- deg (15)")
    proc.add_argument("--hand-fill", default="background", choices=("background", "black", "none"),
                      help="the hand's pixels: the background behind them, black as the robot's arm is, or "
                           "none (left in: the no-masking ablation) (default: %(default)s)")
    proc.add_argument("--views", default="0,1", help="real views whose steps go in the buffer (default: 0,1)")
    proc.add_argument("--sync", default="cameras",
                      help="when view1 started on view0's clock: 'cameras' (cameras.json's start_s, else together), "
                           "'auto' (from the motion both saw) or seconds (default: %(default)s)")
    proc.add_argument("--rate", type=float, default=None,
                      help="working frames per second, the dataset's step rate (default: the recordings' frame rate)")
    proc.add_argument("--quiet", action="store_true", help="no progress bar")
    proc.set_defaults(module="process")


def _add_novel_view_quality(sub) -> None:
    nvq = sub.add_parser("novel-view-quality", help="score novel views against the episode simulated again")
    nvq.add_argument("demos", help="folder of episode_NNNN/ recordings made by `tia collect`")
    nvq.add_argument("--dataset", required=True, help="the dataset.zarr `tia process DEMOS --out` wrote (its cache)")
    nvq.add_argument("--episodes", default="0", help="episode indices, comma-separated (default: 0)")
    nvq.add_argument("--frames", default="5,15,25", help="frame indices, comma-separated (default: 5,15,25)")
    nvq.add_argument("--out", required=True, help="folder for table.md, scores.json and image grids")
    nvq.set_defaults(module="novel_view_quality")


def _add_train_segmenter(sub) -> None:
    seg = sub.add_parser("train-segmenter", help="train the learned hand segmenter on recordings with ground truth")
    seg.add_argument("demos", nargs="+", help="folders of episode_NNNN/ recordings (not those you will score)")
    seg.add_argument("--out", required=True, help="segmenter folder to write (model.safetensors, config.json)")
    seg.add_argument("--steps", type=int, default=1500, help="optimiser steps (default: %(default)s)")
    seg.add_argument("--seed", type=int, default=0, help="seed for the split, crops and weights (default: 0)")
    seg.add_argument("--init", default=None, help="a trained segmenter folder to start from (a fine-tune)")
    seg.add_argument("--every", type=int, default=2,
                     help="train on every N-th frame (default: %(default)s; a frame of cues is 2 MB at 640x480)")
    seg.add_argument("--scale", type=int, default=1,
                     help="the network sees the frame shrunk by this factor (default: %(default)s; 4: 160x120)")
    seg.add_argument("--beside-tool", type=float, default=None, metavar="WEIGHT",
                     help="the hand's pixels beside the tool: the hand where any of each is, at this cross-entropy "
                          "weight (default: as the rest)")
    seg.add_argument("--quiet", action="store_true", help="no progress bar")
    seg.set_defaults(module="train_segmenter")


def _add_train(sub) -> None:
    tr = sub.add_parser("train", help="train the diffusion policy on a zarr dataset")
    tr.add_argument("dataset", help="dataset.zarr (data/image, data/tool_pose, data/action, meta/episode_ends)")
    tr.add_argument("--out", required=True, help="run folder: checkpoint/, state/, metrics.csv, loss.png")
    tr.add_argument("--config", default=None, help="a PolicyConfig JSON (default: the built-in defaults)")
    tr.add_argument("--steps", type=int, default=None, help="override train_steps")
    tr.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    tr.add_argument("--device", default="cpu", choices=("cpu", "cuda", "auto"),
                    help="train on the CPU (default), a CUDA GPU, or a GPU where torch sees one (auto)")
    tr.add_argument("--quiet", action="store_true", help="no progress bar")
    tr.set_defaults(module="train")


def _add_ship(sub) -> None:
    ship = sub.add_parser("ship", help="a pipeline run's policy as a folder to commit (models/policies/<task>)")
    ship.add_argument("run", help="a `tia pipeline` run folder, trained and evaluated (train/, scenario.yaml)")
    ship.add_argument("--out", required=True, help="the folder to write, e.g. models/policies/hammer")
    ship.add_argument("--half", action="store_true",
                      help="store float16 weights: half the size, but evaluate it again (docs/decisions.md)")
    ship.set_defaults(module="ship")


def _add_oracle(sub) -> None:
    oracle = sub.add_parser("oracle", help="sweep seeds of each task's demonstrator executed by each robot")
    oracle.add_argument("tasks", nargs="*", default=None, help="tasks (default: all)")
    oracle.add_argument("--robots", nargs="+", default=["ur5e", "gen3"], help="robots (default: both)")
    oracle.add_argument("--seeds", type=int, default=40, help="seeds 0..N-1 per task and robot (default: 40)")
    oracle.add_argument("--tools", nargs="+", default=None,
                        help="run each task with each of these tools instead of its scenario's (e.g. the five pans)")
    oracle.add_argument("--jobs", type=int, default=2, help="worker processes (default: 2)")
    oracle.add_argument("--out", default=None, help="also write every episode's result as JSON here")
    oracle.add_argument("--checkpoint", default=None, help="sweep this trained policy instead of the demonstrator")
    oracle.add_argument("--quiet", action="store_true", help="no progress bar")
    oracle.set_defaults(module="oracle")


def _add_playback(sub) -> None:
    play = sub.add_parser("playback", help="serve a recorded playback.html on 127.0.0.1 and print its URL")
    play.add_argument("file", help="playback.html written by `tia simulate`")
    play.add_argument("--port", type=int, default=0, help="port on 127.0.0.1 (default: a free one)")
    play.set_defaults(module="playback")


def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    try:
        command = importlib.import_module(f"tia_drake.commands.{args.module}")
        return command.run(args)
    except TiaError as e:
        print(f"tia: error: {e}", file=sys.stderr)
        return 2
    except OSError as e:  # the disk is full, a folder is read-only: what was written before stays
        where = f"{e.filename}: " if e.filename else ""
        print(f"tia: error: {where}{e.strerror or e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
