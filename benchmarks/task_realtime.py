"""Physics timing of each task: real-time factor of the oracle run (simulated s / wall s).

Runs each task's scenario (diagrams/<task>_<robot>.yaml: the demonstrator, one 128x128 camera
at 10 Hz, no meshcat) to the end of its episode, one process, and prints the median over
seeds with the contact model each task uses. A real-time factor below 1 is slower than real time.

    python benchmarks/task_realtime.py [--seeds 3]
"""

import argparse
import logging
import statistics

from tia_drake.oracle import scenario_for
from tia_drake.scenario import replace
from tia_drake.simulate import run_scenario

CONTACT = {"hammer": "point (cylinders)", "soccer": "point (sphere, boxes, cylinders)",
           "scoop": "hydroelastic (compliant meatball, rigid spoon mesh and pan)",
           **{f"flip_{food}": f"hydroelastic (compliant {food}, rigid pan mesh)" for food in ("egg", "bun", "patty")},
           "wine": "hydroelastic (compliant bottle, rigid hook mesh, rest and holder); point (pads, screws)"}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3, help="episodes per task and robot")
    parser.add_argument("--tasks", nargs="+", default=list(CONTACT), help="tasks (default: all)")
    parser.add_argument("--robots", nargs="+", default=["ur5e", "gen3"], help="robots (default: both)")
    args = parser.parse_args()
    logging.getLogger("drake").setLevel(logging.ERROR)
    print(f"{'task':10} {'robot':6} {'RTF median':>10} {'min':>6} {'max':>6} {'sim s':>6}  contact")
    for task in args.tasks:
        for robot in args.robots:
            factors, simulated = [], []
            for seed in range(args.seeds):
                scenario = replace(scenario_for(task, robot), seed=seed)
                scenario.meshcat.enabled = False
                summary = run_scenario(scenario).summary
                factors.append(summary["real_time_factor"])
                simulated.append(summary["duration_s"])
            print(f"{task:10} {robot:6} {statistics.median(factors):>10.2f} {min(factors):>6.2f} {max(factors):>6.2f} "
                  f"{statistics.median(simulated):>6.1f}  {CONTACT[task]}")


if __name__ == "__main__":
    main()
