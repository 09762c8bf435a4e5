"""Human-demonstration recording throughput: wall seconds per demonstration second, per task.

Records `--episodes` demonstrations of each task with `tia collect`'s recorder (two 640x480
views at 10 Hz, colour and labels, videos and ground truth written; no playback) into a
temporary folder, and prints the median over episodes with the discard rate. Goal: <= 2.

    python benchmarks/human_throughput.py [--episodes 3] [--tasks hammer wine]
"""

import argparse
import logging
import statistics
import tempfile
import time
from pathlib import Path

from tia_drake.human.record import RATE, collect
from tia_drake.tasks import TASKS


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--tasks", nargs="+", default=sorted(TASKS))
    args = parser.parse_args()
    logging.getLogger("drake").setLevel(logging.ERROR)
    print(f"{'task':10} {'wall s / demo s':>15} {'min':>5} {'max':>5} {'demo s':>7} {'discarded':>10}")
    for task in args.tasks:
        ratios, lengths, discarded, attempts = [], [], 0, 0
        with tempfile.TemporaryDirectory() as folder:
            for k in range(args.episodes):
                start = time.perf_counter()
                stats = collect(task, 1, Path(folder) / f"run{k}", seed=100 + 10 * k, playback=False)
                wall = time.perf_counter() - start
                ratios.append(wall / stats.demo_seconds)
                lengths.append(stats.demo_seconds)
                discarded += stats.discarded
                attempts += stats.kept + stats.discarded
        print(f"{task:10} {statistics.median(ratios):>15.2f} {min(ratios):>5.2f} {max(ratios):>5.2f} "
              f"{statistics.median(lengths):>7.1f} {discarded:>4}/{attempts:<4}  (frames at {RATE:g} Hz)")


if __name__ == "__main__":
    main()
