"""Contact sheet of one scenario run: the first camera's view (unmasked, 320x240) every `--every` s.

    python docs/make_frames.py diagrams/wine_ur5e.yaml --seed 0 --out docs/task_wine_ur5e_frames.png
"""

import argparse
import logging
from dataclasses import replace as replace_fields
from pathlib import Path

import cv2
import numpy as np

from tia_drake.files import write_atomic
from tia_drake.scenario import load_scenario, replace
from tia_drake.simulate import run_scenario


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--every", type=float, default=1.0, help="seconds between frames")
    parser.add_argument("--columns", type=int, default=4)
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    logging.getLogger("drake").setLevel(logging.ERROR)
    scenario = load_scenario(args.scenario)
    if not scenario.cameras:
        raise SystemExit(f"{args.scenario}: the scenario has no camera to take frames from")
    cameras = [replace_fields(scenario.cameras[0], width=320, height=240)]
    scenario = replace(scenario, seed=args.seed, cameras=cameras)
    scenario.meshcat.enabled = False
    frames = []

    def on_step(station, context):
        t = context.get_time()
        if abs(t / args.every - round(t / args.every)) < 1e-6:
            rgb = np.array(station.diagram.GetOutputPort(f"{cameras[0].name}_rgb").Eval(context))[..., :3]
            bgr = np.ascontiguousarray(rgb[..., ::-1])
            frames.append(cv2.putText(bgr, f"{t:.1f} s", (6, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 2))

    summary = run_scenario(scenario, on_step=on_step).summary
    while len(frames) % args.columns:
        frames.append(np.zeros_like(frames[0]))
    sheet = np.vstack([np.hstack(frames[k:k + args.columns]) for k in range(0, len(frames), args.columns)])
    ok, png = cv2.imencode(".png", sheet)
    write_atomic(Path(args.out), png.tobytes())
    print(f"{args.out}: {len(frames)} frames; success {summary['success']}, "
          f"completion {summary['completion_time_s']} s")


if __name__ == "__main__":
    main()
