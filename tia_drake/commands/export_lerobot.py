"""`tia export-lerobot`: a replay buffer as a LeRobotDataset (v3.0)."""

from tia_drake.recording.lerobot import export_lerobot


def run(args) -> int:
    info = export_lerobot(args.dataset, args.out, args.repo_id)
    keys = ", ".join(k for k in info["features"] if "." in k or k == "action")
    print(f"wrote {args.out}: LeRobotDataset {info['codebase_version']}, {info['total_episodes']} episodes, "
          f"{info['total_frames']} frames at {info['fps']:g} fps ({keys})")
    return 0
