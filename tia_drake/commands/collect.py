"""`tia collect`: simulated human demonstrations as two-view video."""

from pathlib import Path

from tia_drake.commands.bars import episode_bar
from tia_drake.evaluation.conditions import parse_eye_target
from tia_drake.human.record import check_request, collect, prepare_out
from tia_drake.human.scanned_tool import align_scan
from tia_drake.tasks import get_task


def run(args) -> int:
    view0 = None if args.view0 is None else parse_eye_target(args.view0, "--view0")
    check_request(args.task, args.episodes, args.wobble, view0, args.seed)  # before the bar: a bad request is one line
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
                        view0=view0)  # --out is ready
    finally:
        bar.close()
    attempts = stats.kept + stats.discarded
    print(f"{args.task}: kept {stats.kept} demonstrations ({stats.demo_seconds:.1f} s of video at 10 Hz, two views), "
          f"discarded {stats.discarded} of {attempts} ({100.0 * stats.discarded / attempts:.0f} %); "
          f"{stats.wall_seconds / max(stats.demo_seconds, 1e-9):.2f} wall s per demonstration s")
    print(f"wrote {args.out}/episode_0000 .. episode_{stats.kept - 1:04d}")
    return 0
