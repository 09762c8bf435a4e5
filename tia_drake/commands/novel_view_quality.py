"""`tia novel-view-quality`: novel views scored against the episode simulated again from those cameras."""

from tia_drake.errors import TiaError
from tia_drake.evaluation.novel_view_quality import run as score_novel_views


def run(args) -> int:
    try:
        episodes, frames = ([int(x) for x in text.split(",")] for text in (args.episodes, args.frames))
    except ValueError:
        raise TiaError(f"--episodes {args.episodes!r} / --frames {args.frames!r}: expected comma-separated "
                       "integers") from None
    try:
        print(score_novel_views(args.demos, args.dataset, episodes, frames, args.out))
    except ValueError as e:  # an episode or frame index the recordings do not have
        raise TiaError(str(e)) from None
    return 0
