"""Novel-view throughput: 128x128 novel views per second, and what augmenting a demo set costs.

Per frame pair of recorded episodes: the two-view reconstruction (once per frame, shared by every
novel camera) and the render of one 128x128 dataset view (2x supersampled, area-averaged), medians
in ms. Prints views per second for rendering alone (the goal: 20) and with the reconstruction
spread over K views per frame, and the hours `tia process --novel-views K` adds for the demo set.
The camera poses come from the board (task_frame); the hand is not filled (it costs the same); the
tool's mesh joins the reconstruction (novel_views.ToolPrior) at the recording's true tool pose: what
it costs does not depend on how well the pose was tracked.

    python benchmarks/novel_view_throughput.py demos/hammer [--episodes 2] [--frames 6] [--views 4]
"""

import argparse
import statistics
import time

import numpy as np

from tia_drake.perception import novel_views as nv
from tia_drake.perception.episode import open_episode
from tia_drake.perception.pipeline import episode_folders, read_frames, tool_source
from tia_drake.perception.task_frame import track_frames
from tia_drake.perception.tool_model import load_tool_mesh

GOAL = 20.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("demos")
    parser.add_argument("--episodes", type=int, default=2)
    parser.add_argument("--frames", type=int, default=6, help="frame pairs timed per episode")
    parser.add_argument("--views", type=int, default=4, help="K: novel views per frame")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    folders = episode_folders(args.demos)
    rebuild, draw = [], []
    for folder in folders[: args.episodes]:
        episode = open_episode(folder)
        frames = read_frames(episode)
        Ks = [v.K for v in episode.views]
        X = np.stack([track_frames(f, v.K, v.distortion).X_TaskCamera for f, v in zip(frames, episode.views)])
        mesh = load_tool_mesh(tool_source(folder, None)[0])
        with np.load(folder / "ground_truth.npz") as truth:
            X_TaskTool = truth["X_TaskTool"] @ truth["X_ToolVisual"] if "X_ToolVisual" in truth else truth["X_TaskTool"]
        no_hand = tuple(np.zeros(frames[0].shape[1:3], bool) for _ in frames)
        seen = [t for t in range(len(frames[0])) if not np.isnan(X[:, t]).any()]
        for t in seen[:: max(1, len(seen) // args.frames)][: args.frames]:
            cams = [X[0, t], X[1, t]]
            a = time.perf_counter()
            prior = nv.ToolPrior(np.asarray(mesh.vertices), np.asarray(mesh.faces), X_TaskTool[t], no_hand)
            scene = nv.reconstruct([frames[0][t], frames[1][t]], Ks, cams, tool=prior)
            rebuild.append(time.perf_counter() - a)
            for _ in range(args.views):
                _, pose = nv.sample_pose(cams, rng)
                a = time.perf_counter()
                nv.render_view(scene, Ks[0], pose, frames[0].shape[1:3])
                draw.append(time.perf_counter() - a)
    r, d = statistics.median(rebuild), statistics.median(draw)
    per_view = d + r / args.views
    total_frames = sum(open_episode(f).frames for f in folders)
    print(f"reconstruct  {1000 * r:8.1f} ms / frame pair ({len(rebuild)} timed)")
    print(f"render       {1000 * d:8.1f} ms / 128x128 view  -> {1 / d:.1f} views/s (goal {GOAL:g}; ratio "
          f"{1 / d / GOAL:.2f})")
    print(f"with K={args.views}     {1000 * per_view:8.1f} ms / view      -> {1 / per_view:.1f} views/s")
    print(f"augmenting {len(folders)} episodes ({total_frames} frame pairs) with K={args.views}: "
          f"{total_frames * (r + args.views * d) / 3600:.2f} h on this machine")


if __name__ == "__main__":
    main()
