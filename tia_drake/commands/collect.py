"""`tia collect`: simulated human demonstrations as two-view video."""

from pathlib import Path

from tia_drake.commands.bars import episode_bar
from tia_drake.errors import TiaError
from tia_drake.evaluation.conditions import parse_eye_target
from tia_drake.human.record import Perturbations, Rig, check_request, collect, prepare_out
from tia_drake.human.scanned_tool import align_scan
from tia_drake.recording.lens import check_distortion
from tia_drake.tasks import get_task


def run(args) -> int:
    view0 = None if args.view0 is None else parse_eye_target(args.view0, "--view0")
    check_request(args.task, args.episodes, args.wobble, view0, args.seed)  # before the bar: a bad request is one line
    rig = _rig(args)
    perturbations = Perturbations(args.perturb_share, parse_window(args.perturb_window))
    prepare_out(Path(args.out), args.overwrite)
    tool_visual = None
    if args.tool_visual is not None:
        tool_visual = align_scan(get_task(args.task).tool, args.tool_visual, args.tool_texture)
        print(f"{args.tool_visual}: laid into the {get_task(args.task).tool}'s frame, "
              f"{1000 * tool_visual.rms_m:.1f} mm rms between the two surfaces")
    bar, progress = episode_bar(args.episodes, args.quiet)
    try:
        stats = collect(args.task, args.episodes, Path(args.out), args.seed, False, not args.no_playback,
                        progress=progress, wobble_deg=args.wobble, tool_visual=tool_visual,
                        view0=view0, rig=rig, perturbations=perturbations)  # --out is ready
    finally:
        bar.close()
    attempts = stats.kept + stats.discarded
    print(f"{args.task}: kept {stats.kept} demonstrations ({stats.demo_seconds:.1f} s of video at "
          f"{rig.frame_rate_hz:g} Hz, two views), "
          f"discarded {stats.discarded} of {attempts} ({100.0 * stats.discarded / attempts:.0f} %); "
          f"{stats.wall_seconds / max(stats.demo_seconds, 1e-9):.2f} wall s per demonstration s")
    print(f"wrote {args.out}/episode_0000 .. episode_{stats.kept - 1:04d}")
    return 0


def _rig(args) -> Rig:
    try:
        width, height = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        raise TiaError(f"--size {args.size!r}: expected WIDTHxHEIGHT in pixels, e.g. 1280x720") from None
    if not (64 <= width <= 4096 and 64 <= height <= 4096):
        raise TiaError(f"--size {args.size}: expected 64 to 4096 pixels each way")
    fps = Rig.for_task(args.task).frame_rate_hz if args.fps is None else args.fps
    if not 1.0 <= fps <= 120.0:
        raise TiaError(f"--fps {fps}: expected 1 to 120 frames per second")
    if not 10.0 <= args.fov_y <= 120.0:
        raise TiaError(f"--fov-y {args.fov_y}: expected 10 to 120 degrees")
    if not 0.0 <= args.view1_start <= 2.0:
        raise TiaError(f"--view1-start {args.view1_start}: expected 0 to 2 seconds")
    distortion = ()
    if args.distortion is not None:
        try:
            values = [float(v) for v in args.distortion.split(",")]
        except ValueError:
            raise TiaError(f"--distortion {args.distortion!r}: expected comma-separated numbers") from None
        distortion = tuple(float(v) for v in check_distortion(values, "--distortion"))
    return Rig(width, height, args.fov_y, fps, distortion, args.view1_start)


def parse_window(text: str) -> tuple[float, float]:
    try:
        a, b = (float(v) for v in text.split(","))
    except ValueError:
        raise TiaError(f"--perturb-window {text!r}: expected A,B in seconds, e.g. 1.0,2.5") from None
    return a, b
