"""`tia simulate`: one scenario's deployment diagram, its playback and summary."""

from pathlib import Path

from tqdm import tqdm

from tia_drake.errors import TiaError
from tia_drake.scenario import load_scenario, replace
from tia_drake.simulate import MakeMeshcat, run_scenario, write_run


def run(args) -> int:
    path = Path(args.scenario)
    scenario = load_scenario(path)
    if args.seed is not None:
        scenario = replace(scenario, seed=args.seed)
    if args.duration is not None:
        scenario = replace(scenario, duration=args.duration)
    if args.tool is not None:
        scenario = replace(scenario, tool=args.tool)
    if args.checkpoint is not None:
        scenario = replace(scenario)
        scenario.policy.source, scenario.policy.checkpoint = "checkpoint", args.checkpoint
    scenario.validate()
    out = Path(args.out) if args.out else Path("runs") / path.stem / str(scenario.seed)
    if out.exists() and not out.is_dir():
        raise TiaError(f"--out {out}: exists and is not a folder")
    meshcat = MakeMeshcat(scenario.meshcat.port) if scenario.meshcat.enabled else None
    bar = tqdm(total=round(scenario.duration, 1), unit="sim s", bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} sim s "
               "[{elapsed}<{remaining}]", disable=args.quiet, mininterval=0.5)

    def progress(t):
        bar.n = round(t, 1)
        bar.refresh()

    try:
        result = run_scenario(scenario, progress=progress, meshcat=meshcat)
    finally:
        bar.close()  # before any error line, so that the error is the last thing printed
    written = write_run(result, out)
    _print_summary(scenario, result.summary)
    print(f"wrote {', '.join(str(p) for p in written)}")
    return 0


def _print_summary(scenario, s: dict) -> None:
    err = s["tracking_error_in_task_frame"]
    track = (f"tool error rms {err['position_rms_mm']:.2f} mm / {err['rotation_rms_deg']:.2f} deg, "
             f"max {err['position_max_mm']:.2f} mm" if err.get("samples") else "no tracking samples")
    print(f"{scenario.robot} + {scenario.tool}, seed {scenario.seed}: {s['duration_s']:.1f} s simulated in "
          f"{s['wall_time_s']:.1f} s (real-time factor {s['real_time_factor']:.2f}); {track}")
    if scenario.task != "none":
        outcome = (f"success in {s['completion_time_s']:.2f} s" if s["success"] else "FAILED")
        paper_time = s["paper"].get("completion_time_s")
        print(f"task {scenario.task}: {outcome} (paper: {s['paper']['success']}"
              + (f", {paper_time:.1f} s)" if paper_time else ")"))
