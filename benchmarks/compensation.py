"""Base-motion compensation: tool tracking error with and without the measured X_BaseTask.

The tool follows the figure-eight over the table at 0.2 m/s while the base shakes 3 cm on x
and y and 5 degrees in yaw (sinusoids at 0.5 / 2 / 1 Hz, and band-limited noise 0.5-2 Hz), or
circles 1 cm at 15 Hz (the shaking experiments' base row above the 10 Hz control rate).
Prints RMS / max errors in the task frame and the ratio off / on, for both robots, at each
differential-IK rate asked (the scenarios' is 200 Hz).

    python benchmarks/compensation.py [--duration 10] [--ik-rates 200,1000]
"""

import argparse

from tia_drake.scenario import AxisMotion, Disturbance, Scenario
from tia_drake.simulate import run_scenario

SHAKES = {
    "sinusoid": Disturbance(kind="sinusoid", axes={
        "x": AxisMotion(0.03, 0.5, 0.0), "y": AxisMotion(0.03, 2.0, 45.0), "yaw": AxisMotion(5.0, 1.0, 0.0)}),
    "noise 0.5-2 Hz": Disturbance(kind="noise", band=[0.5, 2.0], axes={
        "x": AxisMotion(0.03), "y": AxisMotion(0.03), "yaw": AxisMotion(5.0)}),
    "1 cm at 15 Hz": Disturbance(kind="sinusoid", axes={
        "x": AxisMotion(0.01, 15.0, 0.0), "y": AxisMotion(0.01, 15.0, 90.0)}),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0, help="simulated seconds per run")
    parser.add_argument("--ik-rates", default="200", help="differential-IK rates (Hz), comma-separated")
    args = parser.parse_args()
    rates = [float(r) for r in args.ik_rates.split(",")]
    print(f"{'robot':6} {'IK Hz':>6} {'shake':15} {'compensation':12} {'pos rms mm':>10} {'pos max mm':>10} "
          f"{'rot rms deg':>11} {'rot max deg':>11}")
    for robot in ("ur5e", "gen3"):
        for rate in rates:
            for shake_name, shake in SHAKES.items():
                rms = {}
                for compensate in (True, False):
                    s = Scenario(robot=robot, cameras=[], duration=args.duration, metrics_start=2.5)
                    s.meshcat.enabled = False
                    s.base.disturbance = shake
                    s.control.compensate_base_motion = compensate
                    s.control.ik_rate = rate
                    e = run_scenario(s).summary["tracking_error_in_task_frame"]
                    rms[compensate] = e["position_rms_mm"]
                    print(f"{robot:6} {rate:6.0f} {shake_name:15} {'on' if compensate else 'off':12} "
                          f"{e['position_rms_mm']:10.2f} {e['position_max_mm']:10.2f} {e['rotation_rms_deg']:11.3f} "
                          f"{e['rotation_max_deg']:11.3f}", flush=True)
                print(f"{robot:6} {rate:6.0f} {shake_name:15} {'ratio off/on':12} {rms[False] / rms[True]:10.1f}")


if __name__ == "__main__":
    main()
