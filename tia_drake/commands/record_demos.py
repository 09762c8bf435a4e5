"""`tia record-demos`: the task oracle executed by a robot, recorded as a zarr dataset."""

from pathlib import Path

from tia_drake.commands.bars import episode_bar
from tia_drake.errors import TiaError
from tia_drake.oracle import scenario_for
from tia_drake.policy.robot_demos import record_robot_demos


def run(args) -> int:
    out = Path(args.out)
    if out.exists() and not args.overwrite:
        raise TiaError(f"--out {out}: already exists; pass --overwrite to replace it")
    if args.episodes < 1:
        raise TiaError(f"--episodes {args.episodes}: expected at least 1")
    if args.seed_start < 0:
        raise TiaError(f"--seed-start {args.seed_start}: expected a seed >= 0")
    scenario_for(args.task, args.robot)  # a missing scenario fails here, before the bar starts
    bar, progress = episode_bar(args.episodes, args.quiet)
    try:
        stats = record_robot_demos(args.task, args.robot, args.episodes, out, args.seed_start, progress=progress)
    finally:
        bar.close()
    print(f"{args.task}/{args.robot}: kept {stats.kept} episodes ({stats.steps} steps at 10 Hz), "
          f"discarded {stats.discarded}; seeds {stats.seeds[0]}..{stats.seeds[-1]}")
    print(f"wrote {out}")
    return 0
