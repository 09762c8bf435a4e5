"""The `tia` command: simulate a scenario, serve a recorded playback."""

import argparse
import http.server
import sys
from functools import partial
from pathlib import Path

from tia_drake import DIAGRAMS_DIR, MODELS_DIR

DEFAULT_SCENARIO = DIAGRAMS_DIR / "default.yaml"


class _Fail(Exception):
    pass


def _simulate(args) -> int:
    from tqdm import tqdm

    from tia_drake.scenario import load_scenario, replace
    from tia_drake.simulate import MakeMeshcat, run_scenario, write_run

    path = Path(args.scenario)
    scenario = load_scenario(path)
    if args.seed is not None:
        scenario = replace(scenario, seed=args.seed)
    if args.duration is not None:
        scenario = replace(scenario, duration=args.duration)
    if args.tool is not None:
        scenario = replace(scenario, tool=args.tool)
    if args.checkpoint is not None:
        scenario = replace(scenario)
        scenario.policy.source, scenario.policy.checkpoint = "checkpoint", args.checkpoint
    scenario.validate()
    out = Path(args.out) if args.out else Path("runs") / path.stem / str(scenario.seed)
    if out.exists() and not out.is_dir():
        raise _Fail(f"--out {out}: exists and is not a folder")
    meshcat = MakeMeshcat(scenario.meshcat.port) if scenario.meshcat.enabled else None
    bar = tqdm(total=round(scenario.duration, 1), unit="sim s", bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} sim s "
               "[{elapsed}<{remaining}]", disable=args.quiet, mininterval=0.5)

    def progress(t):
        bar.n = round(t, 1)
        bar.refresh()

    try:
        result = run_scenario(scenario, progress=progress, meshcat=meshcat)
    finally:
        bar.close()  # before any error line, so that the error is the last thing printed
    written = write_run(result, out)
    s = result.summary
    err = s["tracking_error_in_task_frame"]
    track = (f"tool error rms {err['position_rms_mm']:.2f} mm / {err['rotation_rms_deg']:.2f} deg, "
             f"max {err['position_max_mm']:.2f} mm" if err.get("samples") else "no tracking samples")
    print(f"{scenario.robot} + {scenario.tool}, seed {scenario.seed}: {s['duration_s']:.1f} s simulated in "
          f"{s['wall_time_s']:.1f} s (real-time factor {s['real_time_factor']:.2f}); {track}")
    if scenario.task != "none":
        outcome = (f"success in {s['completion_time_s']:.2f} s" if s["success"] else "FAILED")
        paper_time = s["paper"].get("completion_time_s")
        print(f"task {scenario.task}: {outcome} (paper: {s['paper']['success']}"
              + (f", {paper_time:.1f} s)" if paper_time else ")"))
    print(f"wrote {', '.join(str(p) for p in written)}")
    return 0


def _oracle(args) -> int:
    import json

    from tqdm import tqdm

    from tia_drake.files import write_atomic
    from tia_drake.oracle import sweep, table
    from tia_drake.robots import ROBOTS
    from tia_drake.tasks import TASKS

    args.tasks = args.tasks or list(TASKS)
    for task in args.tasks:
        if task not in TASKS:
            raise _Fail(f"unknown task {task!r}; expected one of {sorted(TASKS)}")
    for robot in args.robots:
        if robot not in ROBOTS:
            raise _Fail(f"unknown robot {robot!r}; expected one of {sorted(ROBOTS)}")
    if args.seeds < 1:
        raise _Fail(f"--seeds {args.seeds}: expected at least 1")
    from tia_drake.scenario import available_tools

    for tool in args.tools or []:
        if tool not in available_tools():
            raise _Fail(f"unknown tool {tool!r}; expected one of {available_tools()}")
        for task in args.tasks:
            if tool not in TASKS[task].allowed_tools():
                raise _Fail(f"--tools {tool}: task {task!r} is done with {' | '.join(TASKS[task].allowed_tools())}")
    bar = tqdm(total=len(args.tasks) * len(args.robots) * len(args.tools or [None]) * args.seeds, unit="episode",
               disable=args.quiet)
    if args.checkpoint and not Path(args.checkpoint).is_dir():
        raise _Fail(f"--checkpoint {args.checkpoint}: checkpoint folder not found")
    results = sweep(args.tasks, args.robots, args.seeds, args.jobs,
                    progress=lambda e: (bar.set_postfix_str(f"{e.task}/{e.robot}/{e.seed}: "
                                                            f"{'ok' if e.success else 'FAIL'}"), bar.update()),
                    checkpoint=args.checkpoint, tools=args.tools)
    bar.close()  # errors in workers surface before: scenarios and the checkpoint folder were checked
    print(table(results))
    if args.out:
        write_atomic(Path(args.out), json.dumps([e.__dict__ for e in results], indent=1) + "\n")
        print(f"wrote {args.out}")
    return 0


def _episode_bar(total: int, quiet: bool):
    """A progress bar over kept episodes, and the callback `progress(seed, kept)` that moves it."""
    from tqdm import tqdm

    bar = tqdm(total=total, unit="episode", disable=quiet)
    discarded = [0]

    def progress(seed, ok):
        bar.update(1 if ok else 0)
        discarded[0] += 0 if ok else 1
        bar.set_postfix_str(f"seed {seed}, discarded {discarded[0]}")

    return bar, progress


def _record(args) -> int:
    from tia_drake.policy.robot_demos import record_robot_demos

    out = Path(args.out)
    if out.exists() and not args.overwrite:
        raise _Fail(f"--out {out}: already exists; pass --overwrite to replace it")
    if args.episodes < 1:
        raise _Fail(f"--episodes {args.episodes}: expected at least 1")
    from tia_drake.oracle import scenario_for

    scenario_for(args.task, args.robot)  # a missing scenario fails here, before the bar starts
    bar, progress = _episode_bar(args.episodes, args.quiet)
    try:
        stats = record_robot_demos(args.task, args.robot, args.episodes, out, args.seed_start, progress=progress)
    finally:
        bar.close()
    print(f"{args.task}/{args.robot}: kept {stats.kept} episodes ({stats.steps} steps at 10 Hz), "
          f"discarded {stats.discarded}; seeds {stats.seeds[0]}..{stats.seeds[-1]}")
    print(f"wrote {out}")
    return 0


def _view0(text: str | None):
    from tia_drake.evaluation.conditions import parse_eye_target

    return None if text is None else parse_eye_target(text, "--view0")


def _collect(args) -> int:
    from tia_drake.human.record import check_request, collect, prepare_out

    view0 = _view0(args.view0)
    check_request(args.task, args.episodes, args.wobble, view0)  # before the bar: a bad request is one line
    prepare_out(Path(args.out), args.overwrite)
    tool_visual = None
    if args.tool_visual is not None:
        from tia_drake.human.scanned_tool import align_scan
        from tia_drake.perception.task_frame import PerceptionError
        from tia_drake.tasks import get_task

        try:
            tool_visual = align_scan(get_task(args.task).tool, args.tool_visual, args.tool_texture)
        except PerceptionError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        print(f"{args.tool_visual}: laid into the {get_task(args.task).tool}'s frame, "
              f"{1000 * tool_visual.rms_m:.1f} mm rms between the two surfaces")
    bar, progress = _episode_bar(args.episodes, args.quiet)
    try:
        stats = collect(args.task, args.episodes, Path(args.out), args.seed, False, not args.no_playback,
                        progress=progress, wobble_deg=args.wobble, tool_visual=tool_visual,
                        view0=view0)  # --out is ready
    finally:
        bar.close()
    attempts = stats.kept + stats.discarded
    print(f"{args.task}: kept {stats.kept} demonstrations ({stats.demo_seconds:.1f} s of video at 10 Hz, two views), "
          f"discarded {stats.discarded} of {attempts} ({100.0 * stats.discarded / attempts:.0f} %); "
          f"{stats.wall_seconds / max(stats.demo_seconds, 1e-9):.2f} wall s per demonstration s")
    print(f"wrote {args.out}/episode_0000 .. episode_{stats.kept - 1:04d}")
    return 0


def _train(args) -> int:
    from tia_drake.policy.configuration import PolicyConfig
    from tia_drake.policy.train import train

    config = PolicyConfig.load(args.config) if args.config else PolicyConfig()
    if args.steps is not None:
        import dataclasses

        config = dataclasses.replace(config, train_steps=args.steps)
    result = train(args.dataset, args.out, config, resume=args.resume, progress=not args.quiet, device=args.device)
    val = f"{result.val_loss:.4f}" if result.val_loss is not None else "-"
    print(f"trained {result.steps} steps: train loss {result.train_loss:.4f}, validation loss {val}, "
          f"{result.samples_per_s:.1f} samples/s")
    print(f"wrote {result.out}/checkpoint, metrics.csv, loss.png")
    return 0


def _playback(args) -> int:
    path = Path(args.file)
    if not path.is_file():
        raise _Fail(f"{path}: file not found (expected a playback.html written by `tia simulate`)")
    handler = partial(http.server.SimpleHTTPRequestHandler, directory=str(path.parent.resolve()))
    handler.log_message = lambda *a, **k: None
    try:
        server = http.server.ThreadingHTTPServer(("127.0.0.1", args.port), handler)
    except OSError as e:
        raise _Fail(f"--port {args.port}: cannot serve on 127.0.0.1 ({e.strerror})") from None
    url = f"http://127.0.0.1:{server.server_address[1]}/{path.name}"
    print(f"serving {path} at {url}  (Ctrl-C stops)", flush=True)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()
    return 0


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="tia", description="Tool-as-Interface in Drake.")
    sub = parser.add_subparsers(dest="command", required=True)
    sim = sub.add_parser("simulate", help="run a scenario's deployment diagram and write its playback")
    sim.add_argument("scenario", nargs="?", default=str(DEFAULT_SCENARIO), help="scenario YAML (default: %(default)s)")
    sim.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    sim.add_argument("--duration", type=float, default=None, help="override the simulated seconds")
    sim.add_argument("--tool", default=None, help="override the scenario's tool (e.g. another pan)")
    sim.add_argument("--out", default=None, help="output folder (default: runs/<scenario>/<seed>)")
    sim.add_argument("--checkpoint", default=None, help="run this trained policy folder as the action source")
    sim.add_argument("--quiet", action="store_true", help="no progress bar")
    sim.set_defaults(func=_simulate)
    record = sub.add_parser("record-demos", help="record robot demonstrations (the task oracle) as a zarr dataset")
    record.add_argument("--task", required=True, help="task (hammer, soccer, scoop)")
    record.add_argument("--robot", default="ur5e", help="robot (default: %(default)s)")
    record.add_argument("--episodes", type=int, default=40, help="successful episodes to keep (default: 40)")
    record.add_argument("--seed-start", type=int, default=1000, help="first seed (default: 1000; evaluations use 0..)")
    record.add_argument("--out", required=True, help="dataset.zarr folder to write")
    record.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    record.add_argument("--quiet", action="store_true", help="no progress bar")
    record.set_defaults(func=_record)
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
    col.add_argument("--quiet", action="store_true", help="no progress bar")
    col.set_defaults(func=_collect)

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
    proc.add_argument("--quiet", action="store_true", help="no progress bar")
    proc.set_defaults(func=_process)

    nvq = sub.add_parser("novel-view-quality", help="score novel views against the episode simulated again")
    nvq.add_argument("demos", help="folder of episode_NNNN/ recordings made by `tia collect`")
    nvq.add_argument("--dataset", required=True, help="the dataset.zarr `tia process DEMOS --out` wrote (its cache)")
    nvq.add_argument("--episodes", default="0", help="episode indices, comma-separated (default: 0)")
    nvq.add_argument("--frames", default="5,15,25", help="frame indices, comma-separated (default: 5,15,25)")
    nvq.add_argument("--out", required=True, help="folder for table.md, scores.json and image grids")
    nvq.set_defaults(func=_novel_view_quality)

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
    seg.add_argument("--quiet", action="store_true", help="no progress bar")
    seg.set_defaults(func=_train_segmenter)
    tr = sub.add_parser("train", help="train the diffusion policy on a zarr dataset")
    tr.add_argument("dataset", help="dataset.zarr (data/image, data/tool_pose, data/action, meta/episode_ends)")
    tr.add_argument("--out", required=True, help="run folder: checkpoint/, state/, metrics.csv, loss.png")
    tr.add_argument("--config", default=None, help="a PolicyConfig JSON (default: the built-in defaults)")
    tr.add_argument("--steps", type=int, default=None, help="override train_steps")
    tr.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    tr.add_argument("--device", default="cpu", choices=("cpu", "cuda", "auto"),
                    help="train on the CPU (default), a CUDA GPU, or a GPU where torch sees one (auto)")
    tr.add_argument("--quiet", action="store_true", help="no progress bar")
    tr.set_defaults(func=_train)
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
    oracle.set_defaults(func=_oracle)
    from tia_drake.evaluation.cli import add_evaluate, add_experiment, add_pipeline

    add_evaluate(sub)
    add_pipeline(sub)
    add_experiment(sub)
    play = sub.add_parser("playback", help="serve a recorded playback.html on 127.0.0.1 and print its URL")
    play.add_argument("file", help="playback.html written by `tia simulate`")
    play.add_argument("--port", type=int, default=0, help="port on 127.0.0.1 (default: a free one)")
    play.set_defaults(func=_playback)
    return parser


def _novel_view_quality(args) -> int:
    from tia_drake.evaluation.novel_view_quality import run
    from tia_drake.perception.task_frame import PerceptionError

    try:
        episodes, frames = ([int(x) for x in text.split(",")] for text in (args.episodes, args.frames))
    except ValueError:
        print(f"error: --episodes {args.episodes!r} / --frames {args.frames!r}: expected comma-separated integers",
              file=sys.stderr)
        return 2
    try:
        print(run(args.demos, args.dataset, episodes, frames, args.out))
    except (PerceptionError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


def _views(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(v) for v in text.split(","))
    except ValueError:
        raise _Fail(f"--views {text!r}: expected view indices, comma-separated (e.g. 0 or 0,1)") from None


def _process(args) -> int:
    from tia_drake.perception.pipeline import process
    from tia_drake.perception.score import score
    from tia_drake.perception.task_frame import PerceptionError

    try:
        from tia_drake.perception.novel_views import NovelViewOptions

        options = NovelViewOptions(args.novel_between, args.novel_yaw, args.novel_pitch)
        summary, results = process(args.demos, args.out, args.tool_model, args.segmenter, args.quiet, args.jobs,
                                   args.novel_views, args.novel_seed, options, args.hand_fill, _views(args.views))
        print(f"{args.out}: {summary['steps']} steps in {summary['buffer_episodes']} runs from {summary['episodes']} "
              f"episodes x 2 views; {summary['frames_lost']} frames without a tool pose; cache {summary['cache']}")
        if args.score:
            print(score(results, args.tool_model, Path(args.out)))
    except PerceptionError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


def _train_segmenter(args) -> int:
    from tia_drake.perception.task_frame import PerceptionError
    from tia_drake.perception.train_hand_net import train

    try:
        summary = train(args.demos, args.out, steps=args.steps, seed=args.seed, quiet=args.quiet, init=args.init,
                        every=args.every, scale=args.scale)
    except PerceptionError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"{args.out}: {summary['steps']} steps in {summary['train_seconds']} s on {len(summary['train_episodes'])} "
          f"episodes; held-out IoU {summary['val_iou']} on {len(summary['val_episodes'])}")
    return 0


def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    from tia_drake.human.record import CollectError
    from tia_drake.policy.checkpoint import CheckpointError
    from tia_drake.policy.configuration import PolicyConfigError
    from tia_drake.policy.dataset import DatasetError
    from tia_drake.scenario import ConfigError

    try:
        return args.func(args)
    except (ConfigError, _Fail, CheckpointError, PolicyConfigError, DatasetError, CollectError) as e:
        print(f"tia: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
