"""The embodiment-mask gap: how far a human-video policy's plan moves when the robot arm's black mask
replaces the human forearm's.

Renders the deployment scenario of a `tia pipeline` run for 0.2 s (the robot at its start pose, its
arm blacked out by the masker), pastes those black pixels into the first frame of the dataset's first
episodes, and compares the policy's plan (end of the predicted chunk, task-frame xy) with and without
the paste against the demonstrated actions. A policy that ignores the black arm keeps both the error
and the spread of its targets (they follow the nail); one that does not collapses onto one spot.
Then whether it looks at all: how far another episode's images (same proprio) move its plan.

    python benchmarks/embodiment_gap.py runs/pipeline/hammer_ur5e [--checkpoint DIR] [--episodes 24]
"""

import argparse
from pathlib import Path

import numpy as np
import torch

from tia_drake.policy.checkpoint import load_policy
from tia_drake.policy.dataset import ReplayBuffer
from tia_drake.policy.runtime import configure_torch
from tia_drake.scenario import load_scenario, replace
from tia_drake.simulate import run_scenario


def deployment_arm(scenario_path: Path) -> np.ndarray:
    """[H, W] bool: the pixels the masker blacks out 0.2 s into the deployment scenario."""
    scenario = replace(load_scenario(scenario_path), duration=0.2)
    scenario.meshcat.enabled = False
    image = run_scenario(scenario, record=False).last_image
    return image.max(axis=-1) == 0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path, help="a `tia pipeline` output folder (scenario.yaml, dataset.zarr, train/)")
    parser.add_argument("--checkpoint", type=Path, default=None, help="default: RUN/train/checkpoint")
    parser.add_argument("--episodes", type=int, default=24, help="dataset episodes whose first frame is tried")
    args = parser.parse_args()
    policy = load_policy(args.checkpoint or args.run / "train" / "checkpoint").eval()
    configure_torch(policy.config.torch_threads)
    buffer = ReplayBuffer(args.run / "dataset.zarr", policy.config.image_size)
    arm = deployment_arm(args.run / "scenario.yaml")
    episodes = buffer.episode_slices()[:args.episodes]
    starts = np.array([e.start for e in episodes])
    last, to = policy.config.horizon - 1, policy.config.n_obs_steps
    images = np.repeat(buffer.image[starts][:, None], to, axis=1)  # frame 0, padded as the sampler pads
    poses = torch.from_numpy(np.repeat(buffer.tool_pose[starts][:, None], to, axis=1))
    # plan step k is the action k - (To - 1) steps after "now" (the last observation step)
    demo = buffer.action[[min(e.start + last - (to - 1), e.stop - 1) for e in episodes]]
    pasted = images.copy()
    pasted[:, :, arm] = 0
    print(f"{args.run}: {arm.sum()} arm pixels pasted into frame 0 of {len(starts)} episodes; "
          f"plan step {last} vs the demonstrated action")
    rows = {}
    for name, ims in (("clean", images), ("arm pasted", pasted)):
        with torch.no_grad():
            plan = policy.predict_action(torch.from_numpy(ims), poses, torch.Generator().manual_seed(0)).numpy()
        xy = plan[:, last, :2]
        error = 1000 * np.linalg.norm(xy - demo[:, :2], axis=1)
        spread = 1000 * float(np.linalg.norm(xy.std(axis=0)))
        rows[name] = (float(np.median(error)), spread)
        print(f"  {name:10s}  xy error median {rows[name][0]:6.1f} mm   spread of targets {spread:6.1f} mm")
    print(f"  demonstrated spread {1000 * float(np.linalg.norm(demo[:, :2].std(axis=0))):6.1f} mm")
    print(f"  ratio pasted / clean: error {rows['arm pasted'][0] / rows['clean'][0]:.2f}, "
          f"spread {rows['arm pasted'][1] / rows['clean'][1]:.2f}  (1.0: the arm is ignored)")
    image_reliance(policy, buffer, episodes)


def image_reliance(policy, buffer: ReplayBuffer, episodes: list[slice]) -> None:
    """Does the policy look? Its plan (end xy) from each episode's frame t with that frame's own images and with
    another episode's images at the same t, same proprio. 0 mm: the images are ignored (a proprio copycat)."""
    last, to = policy.config.horizon - 1, policy.config.n_obs_steps
    others = np.roll(np.arange(len(episodes)), 7)
    for t in (0, 4, 8):
        now = [min(e.start + t, e.stop - 1) for e in episodes]
        steps = np.array([[max(e.start, n - (to - 1 - k)) for k in range(to)] for e, n in zip(episodes, now)])
        poses = torch.from_numpy(buffer.tool_pose[steps])
        plans = []
        for images in (buffer.image[steps], buffer.image[steps][others]):
            with torch.no_grad():
                plans.append(policy.predict_action(torch.from_numpy(images), poses,
                                                   torch.Generator().manual_seed(0)).numpy()[:, last, :2])
        moved = 1000 * np.linalg.norm(plans[0] - plans[1], axis=1)
        print(f"  frame {t}: another episode's images move the plan by {np.median(moved):5.1f} mm (median)")


if __name__ == "__main__":
    main()
