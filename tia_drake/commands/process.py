"""`tia process`: two-view human video -> tool poses in the task frame -> dataset.zarr."""

from pathlib import Path

from tia_drake.errors import TiaError
from tia_drake.perception.novel_views import NovelViewOptions
from tia_drake.perception.pipeline import process
from tia_drake.perception.score import score


def run(args) -> int:
    options = NovelViewOptions(args.novel_between, args.novel_yaw, args.novel_pitch)
    summary, results = process(args.demos, args.out, args.tool_model, args.segmenter, args.quiet, args.jobs,
                               args.novel_views, args.novel_seed, options, args.hand_fill, _views(args.views),
                               sync=args.sync, rate=args.rate)
    print(f"{args.out}: {summary['steps']} steps in {summary['buffer_episodes']} runs from {summary['episodes']} "
          f"episodes x 2 views; {summary['frames_lost']} frames without a tool pose; cache {summary['cache']}")
    starts = {round(float(r.starts_s[1]), 3) for r in results if r.starts_s is not None}
    if args.sync == "auto":
        print(f"view1 started {', '.join(f'{s:+.3f}' for s in sorted(starts))} s on view0's clock (auto sync)")
    if args.score:
        print(score(results, args.tool_model, Path(args.out)))
    return 0


def _views(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(v) for v in text.split(","))
    except ValueError:
        raise TiaError(f"--views {text!r}: expected view indices, comma-separated (e.g. 0 or 0,1)") from None
