"""`tia oracle`: every task's demonstrator executed by each robot over seeds, as a table."""

import json
from pathlib import Path

from tqdm import tqdm

from tia_drake.errors import TiaError
from tia_drake.files import write_atomic
from tia_drake.oracle import sweep, table
from tia_drake.robots import ROBOTS
from tia_drake.tasks import TASKS
from tia_drake.tools import available_tools


def run(args) -> int:
    args.tasks = args.tasks or list(TASKS)
    _check(args)
    bar = tqdm(total=len(args.tasks) * len(args.robots) * len(args.tools or [None]) * args.seeds, unit="episode",
               disable=args.quiet)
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


def _check(args) -> None:
    for task in args.tasks:
        if task not in TASKS:
            raise TiaError(f"unknown task {task!r}; expected one of {sorted(TASKS)}")
    for robot in args.robots:
        if robot not in ROBOTS:
            raise TiaError(f"unknown robot {robot!r}; expected one of {sorted(ROBOTS)}")
    if args.seeds < 1:
        raise TiaError(f"--seeds {args.seeds}: expected at least 1")
    for tool in args.tools or []:
        if tool not in available_tools():
            raise TiaError(f"unknown tool {tool!r}; expected one of {available_tools()}")
        for task in args.tasks:
            if tool not in TASKS[task].allowed_tools():
                raise TiaError(f"--tools {tool}: task {task!r} is done with {' | '.join(TASKS[task].allowed_tools())}")
    if args.checkpoint and not Path(args.checkpoint).is_dir():
        raise TiaError(f"--checkpoint {args.checkpoint}: checkpoint folder not found")
