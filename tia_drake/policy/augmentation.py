"""Embodiment-mask augmentation: arm-like black silhouettes pasted into training images.

The masker blacks out whatever body holds the tool: the human hand and forearm in the
demonstrations, the robot arm at deployment. Both become black (0, 0, 0) pixels, but not the same
black shape: in the hammer scene the human forearm is a thin band entering from the top edge, while
the UR5e's links are a large region that reaches down over the ChArUco board. A policy that has only
ever seen the thin band reads the large one as out of distribution: pasting the deployment's arm
pixels (rendered by the robot station) into human frames made the trained hammer policy aim every
episode at one spot, whatever the nail's position (README, "The hammer pipeline"). Pasting random
arm-like silhouettes into the upper part of the training images (chains of thick round-jointed links entering from
an image edge, like the links of a serial arm) teaches the policy that a black region says nothing
about where to go. The same silhouettes are pasted into every observation step of a sample (an arm
moves little in 0.1 s). Every random choice comes from the generator passed in.
"""

from __future__ import annotations

import cv2
import numpy as np


def arm_silhouette(rng: np.random.Generator, size: int, max_links: int = 3, reach: float = 0.6) -> np.ndarray:
    """[size, size] bool: one chain of 1..max_links thick links entering from the top, left or right edge.

    No link reaches below row `reach` * size: an arm holding a tool above the work comes from above it,
    and a silhouette over the bottom of the image would hide the work itself (the nail) and make the
    demonstrated action unpredictable from the image.
    """

    mask = np.zeros((size, size), np.uint8)
    edge = rng.integers(3)  # 0 top, 1 left, 2 right
    if edge == 0:
        point = np.array([rng.uniform(0, size), 0.0])
        heading = rng.uniform(0.15, 0.85) * np.pi  # into the image (image y points down)
    else:
        point = np.array([0.0 if edge == 1 else size - 1.0, rng.uniform(0, 0.6 * size)])
        heading = rng.uniform(-0.1, 0.35) * np.pi
        heading = heading if edge == 1 else np.pi - heading
    width = rng.uniform(0.06, 0.3) * size  # up to a UR5e's forearm and wrist close to the camera
    for _ in range(int(rng.integers(1, max_links + 1))):
        length = rng.uniform(0.15, 0.45) * size
        direction = np.array([np.cos(heading), np.sin(heading)])
        if direction[1] > 1e-6:
            length = min(length, max(0.0, (reach * size - point[1]) / direction[1]))
        end = point + length * direction
        thickness = max(1, int(round(width)))
        cv2.line(mask, tuple(int(round(v)) for v in point), tuple(int(round(v)) for v in end), 1, thickness)
        cv2.circle(mask, tuple(int(round(v)) for v in end), max(1, thickness // 2), 1, -1)
        point, heading = end, heading + rng.uniform(-0.5, 0.5) * np.pi
        width *= rng.uniform(0.7, 1.0)  # links thin towards the wrist
    return mask.astype(bool)


def paste_arm_silhouettes(image: np.ndarray, rng: np.random.Generator, probability: float,
                          max_arms: int = 2) -> np.ndarray:
    """Copy of `image` [B, To, H, W, 3] uint8 with, in each sample with `probability`, 1..max_arms black arms."""
    b, _, h, w, _ = image.shape
    if h != w:
        raise ValueError(f"paste_arm_silhouettes: expected square images, got {h}x{w}")
    out = image.copy()
    for i in range(b):
        if rng.random() >= probability:
            continue
        mask = np.zeros((h, w), bool)
        for _ in range(int(rng.integers(1, max_arms + 1))):
            mask |= arm_silhouette(rng, h)
        out[i][:, mask] = 0
    return out
