"""Closed-loop real-time factor: one 128x128 camera at 10 Hz (colour + label, masked), base shaking,
contact on, scripted figure-eight, no meshcat. Prints the median over repeated runs per robot.

    python benchmarks/realtime_factor.py [--repeats 5] [--duration 5]
"""

import argparse
import statistics

from tia_drake import DIAGRAMS_DIR
from tia_drake.scenario import CameraScenario, load_scenario
from tia_drake.simulate import run_scenario

TARGET = 2.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="runs per robot")
    parser.add_argument("--duration", type=float, default=5.0, help="simulated seconds per run")
    args = parser.parse_args()
    for robot in ("ur5e", "gen3"):
        s = load_scenario(DIAGRAMS_DIR / "default.yaml")
        s.robot, s.duration = robot, args.duration
        s.meshcat.enabled = False
        assert len(s.cameras) == 1 and isinstance(s.cameras[0], CameraScenario)
        factors = [run_scenario(s).summary["real_time_factor"] for _ in range(args.repeats)]
        median = statistics.median(factors)
        print(f"{robot}: real-time factor median {median:.2f} (min {min(factors):.2f}, max {max(factors):.2f}, "
              f"{args.repeats} runs of {args.duration:g} s); target {TARGET:.1f}: ratio {median / TARGET:.2f}")


if __name__ == "__main__":
    main()
