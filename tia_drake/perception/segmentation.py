"""Embodiment segmentation: which pixels of a view are the person's hand and arm, which may be the tool.

Behind `SegmentationBackend` (the pipeline's default is the learned hand_net, a SAM-style model can
replace it); this module holds the protocol and the colour model with morphology, whose lookup
table the learned backend also takes as a cue. It is prompted, as a SAM model is prompted with a click, by
the colours of what it looks for: the person's skin and sleeve (`Appearance`: `meta.json`'s "hand" entry, which
`tia collect` writes and a user of a real recording writes by sampling one pixel of each) and the
tool's own colours (from the tool model). A colour matches a prompt when its chromaticity is
close and its brightness is what shading can make of the albedo — a lookup table over the RGB
cube, so a frame costs one indexing. The hand mask is then opened and closed, grown over the
1-2 px of blended colour at its rim, and kept only where a connected region moves somewhere in
the video (a static brown table part the colour of skin is not a hand).
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import cv2
import numpy as np

from tia_drake.perception.image_kernels import channel_difference, colour_lookup, masked_median
from tia_drake.perception.task_frame import PerceptionError

RGB = tuple[float, float, float]
LEVELS = 64  # lookup-table bins per channel (4 intensity levels a bin)


@dataclass(frozen=True)
class Appearance:
    """The colour prompt for the person: albedo RGB in [0, 1] of the skin and the sleeve."""

    skin: RGB
    sleeve: RGB

    @staticmethod
    def from_meta(path: str | Path) -> "Appearance":
        path = Path(path)
        try:
            hand = json.loads(path.read_text())["hand"]
            return Appearance(tuple(map(float, hand["skin_rgb"])), tuple(map(float, hand["sleeve_rgb"])))
        except FileNotFoundError:
            raise PerceptionError(f"{path}: not found (expected the demonstrator's skin and sleeve colours)") from None
        except (ValueError, KeyError, TypeError) as e:
            raise PerceptionError(f"{path}: no usable 'hand' entry ({e}); expected "
                                  f"{{'hand': {{'skin_rgb': [r, g, b], 'sleeve_rgb': [r, g, b]}}}} in [0, 1]") from None


def colour_table(albedos: list[RGB], chroma_tol: float = 0.035,
                 shade: tuple[float, float] = (0.15, 1.15)) -> np.ndarray:
    """[LEVELS]^3 bool, read-only: the RGB bins whose colour a lit surface of one of `albedos` can show (kept
    once worked out: every episode's tracker asks for the same tool's tables)."""
    return _colour_table(tuple(tuple(map(float, a)) for a in albedos), float(chroma_tol), tuple(map(float, shade)))


@functools.lru_cache(maxsize=64)
def _colour_table(albedos: tuple, chroma_tol: float, shade: tuple[float, float]) -> np.ndarray:
    q = (np.arange(LEVELS) * (256 // LEVELS) + (128 // LEVELS)) / 255.0
    c = np.stack(np.meshgrid(q, q, q, indexing="ij"), -1).reshape(-1, 3)
    s = c.sum(axis=1)
    chroma = c / np.maximum(s, 1e-6)[:, None]
    table = np.zeros(len(c), bool)
    for albedo in albedos:
        a = np.asarray(albedo, float)
        if a.sum() < 0.6:  # a dark surface: its chromaticity is noise, match the shaded colour itself
            shades = np.outer(np.linspace(*shade, 12), a)
            table |= np.min(np.linalg.norm(c[:, None] - shades[None], axis=2), axis=1) < 1.5 * chroma_tol
        else:
            ratio = s / a.sum()
            table |= (np.linalg.norm(chroma - a / a.sum(), axis=1) < chroma_tol) & (ratio > shade[0]) & \
                (ratio < shade[1]) & (s > 0.12)
    table = table.reshape(LEVELS, LEVELS, LEVELS)
    table.setflags(write=False)
    return table


def lookup(table: np.ndarray, image: np.ndarray) -> np.ndarray:
    """[...] bool: each pixel's bin of a colour table (colour_table) of an image [..., 3] uint8."""
    flat = np.ascontiguousarray(image, np.uint8).reshape(-1, 3)
    return colour_lookup(np.ascontiguousarray(table), flat, 8 - int(np.log2(LEVELS))).reshape(image.shape[:-1])


def background(frames: np.ndarray, *exclude: np.ndarray, least: float = 0.0,
               known: tuple[np.ndarray, np.ndarray] | None = None, only: np.ndarray | None = None) -> np.ndarray:
    """A view's static background: the per-pixel median over (a subsample of) its frames, leaving out
    the pixels `exclude` marks ([T, H, W] bool, e.g. the hand) where any frame shows something else.
    Several masks, strictest first: where one leaves a pixel no frame (or under `least` of them: a few
    frames left over are its outliers), the next is tried, then none. `known`, (an image [H, W, 3], where [H, W]
    bool): the pixels where the caller knows the result is that image's, which are not worked out again; `only`
    [H, W] bool: the pixels the caller reads (the others are 0)."""
    sub = np.ascontiguousarray(subsampled(frames))
    if len(exclude) == 1:  # one mask: no stacked copy of it
        masks = np.ascontiguousarray(subsampled(exclude[0]), bool)[None]
    else:
        masks = np.stack([subsampled(m) for m in exclude]) if exclude else np.zeros((0, *sub.shape[:3]), bool)
    image, where = known if known is not None else (np.zeros(sub.shape[1:], np.uint8), np.zeros(sub.shape[1:3], bool))
    todo = ~where if only is None else only & ~where
    return masked_median(sub, masks, max(1.0, least * len(sub)), np.ascontiguousarray(image, np.uint8), todo)


def subsampled(frames: np.ndarray) -> np.ndarray:
    """The frames (or masks) [T, ...] that background() takes its median over."""
    return frames[:: max(1, len(frames) // 24)]


def unchanged_by(added: np.ndarray, hands: np.ndarray, was_lax: bool) -> np.ndarray:
    """[H, W] bool: where a background with `added` [T, H, W] joined to each of its masks, and a tenth of the
    frames needed (least=0.1), is the one before: `added` is free there in every frame it takes, and, where the
    one before was `was_lax` (the hand mask alone, one free frame enough), the hand leaves a tenth of them free,
    or none. For background()'s `known`."""
    same = ~subsampled(added).any(axis=0)
    if was_lax:
        free = (~subsampled(hands)).sum(axis=0)
        same &= (free >= max(1.0, 0.1 * len(subsampled(hands)))) | (free == 0)
    return same


def seldom_free(covered: np.ndarray, least: float) -> np.ndarray:
    """[H, W] bool: the pixels `covered` ([T, H, W] bool) leaves free in under `least` of the frames that
    background() takes its median over (its background is then a guess)."""
    sub = subsampled(covered)
    return (~sub).sum(axis=0) < max(1.0, least * len(sub))


def moving_parts(mask: np.ndarray, changed: np.ndarray, fraction: float, min_px: int = 0) -> np.ndarray:
    """The connected regions of `mask` ([H, W] bool) of which at least `fraction` of the pixels, and at
    least `min_px`, are `changed`: a hand moves somewhere in a video, a static table part never does."""
    bx, by, bw, bh = cv2.boundingRect(mask.astype(np.uint8))  # every region lies in the mask's bounding box
    if bw == 0:
        return mask.astype(bool)
    box = (slice(by, by + bh), slice(bx, bx + bw))
    count, labels = cv2.connectedComponents(mask[box].astype(np.uint8))
    if count <= 1:
        return mask.astype(bool)
    moved = np.bincount(labels[changed[box]], minlength=count)
    keep = moved >= np.maximum(min_px, fraction * np.bincount(labels.ravel(), minlength=count))
    keep[0] = False
    out = np.zeros(mask.shape, bool)
    out[box] = keep[labels]
    return out


def attached_to_arm(mask: np.ndarray, reach_px: int = 40) -> np.ndarray:
    """The connected regions of `mask` ([H, W] bool) within `reach_px` of one that runs out of the image:
    the person's forearm always leaves the frame, so a blob far from it (a bun in the air, the brown
    of a sleeve's colour) is not the hand; the fist itself, split off the forearm by the handle across
    it, is near. Where no region reaches the image's edge, all of them."""
    # worked out in the mask's bounding box: every region lies in it, and only the mask's pixels are asked
    bx, by, bw, bh = cv2.boundingRect(mask.astype(np.uint8))
    if bw == 0:
        return mask.astype(bool)
    box = (slice(by, by + bh), slice(bx, bx + bw))
    count, labels, stats, _ = cv2.connectedComponentsWithStats(mask[box].astype(np.uint8), connectivity=8)
    if count <= 2:
        return mask.astype(bool)
    h, w = mask.shape
    x, y = stats[:, cv2.CC_STAT_LEFT] + bx, stats[:, cv2.CC_STAT_TOP] + by
    edge = (x == 0) | (y == 0) | (x + stats[:, cv2.CC_STAT_WIDTH] == w) | (y + stats[:, cv2.CC_STAT_HEIGHT] == h)
    edge[0] = False
    if not edge.any():
        return mask.astype(bool)
    arm = edge[labels].astype(np.uint8)
    near = cv2.dilate(arm, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * reach_px + 1,) * 2)) > 0
    keep = np.zeros(count, bool)
    keep[np.unique(labels[near & (labels > 0)])] = True
    keep[0] = False
    out = np.zeros(mask.shape, bool)
    out[box] = keep[labels]
    return out


STILL_LEVELS = 12  # a pixel within this many grey levels of its hand-free background shows that background
STILL_REGION_PX = 200  # a region of the hand's mask this large that shows its background is not the hand


def without_still_regions(frames: np.ndarray, masks: np.ndarray, least: float = 0.1,
                          min_px: int = STILL_REGION_PX) -> np.ndarray:
    """[T, H, W] bool: the hand masks of one view's [T, H, W, 3] frames less the regions that show the
    scene's background where the hand is said to be. The background is the median over the frames the
    masks leave a pixel free (where that is under `least` of them it is a guess, and the mask stays); a
    masked pixel within STILL_LEVELS of it in every channel shows the background, and a connected region
    of `min_px` such pixels or more is the scene, not the hand (the network can mark a whole nail block as
    the hand when the hammer strikes it, and the tracker then sees the hammer's head alone). A true hand
    pixel shows its background only where a colour happens to match: scattered specks, below `min_px`."""
    still = background(frames, masks, only=masks.any(axis=0))  # read where a mask is only
    guessed = seldom_free(masks, least)
    out = masks.copy()
    for t, (image, mask) in enumerate(zip(frames, masks)):
        bx, by, bw, bh = cv2.boundingRect(mask.astype(np.uint8))  # worked out where the mask is
        box = (slice(by, by + bh), slice(bx, bx + bw))
        shows = mask[box] & ~guessed[box] & ~moving(image[box], still[box], STILL_LEVELS)
        if np.count_nonzero(shows) < min_px:
            continue
        _, labels, stats, _ = cv2.connectedComponentsWithStats(shows.astype(np.uint8), connectivity=8)
        big = np.zeros(len(stats), bool)
        big[1:] = stats[1:, cv2.CC_STAT_AREA] >= min_px  # label 0 is what is not `shows`
        out[t][box] &= ~big[labels]
    return out


MOVING_LEVELS = 20  # a pixel differs from its background by more than this many grey levels in some channel


def moving(image: np.ndarray, still: np.ndarray, threshold: int = MOVING_LEVELS) -> np.ndarray:
    return channel_difference(image, still) > threshold


class SegmentationBackend(Protocol):
    def hand_masks(self, frames: np.ndarray) -> np.ndarray:
        """[T, H, W] bool hand-and-arm masks of one view's [T, H, W, 3] RGB frames."""


class ColourSegmenter:
    """The default backend: a colour model of the prompted skin and sleeve, with morphology."""

    def __init__(self, appearance: Appearance, rim_px: int = 2, min_moving_px: int = 30):
        self.table = colour_table([appearance.skin, appearance.sleeve])
        self.rim = np.ones((2 * rim_px + 1,) * 2, np.uint8)
        self.min_moving_px = min_moving_px

    def hand_mask(self, image: np.ndarray, still: np.ndarray) -> np.ndarray:
        m = lookup(self.table, image).astype(np.uint8)
        m = cv2.morphologyEx(m, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
        m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8))
        return moving_parts(cv2.dilate(m, self.rim), moving(image, still), 0.02, self.min_moving_px)

    def hand_masks(self, frames: np.ndarray) -> np.ndarray:
        still = background(frames)
        return np.stack([attached_to_arm(self.hand_mask(f, still)) for f in frames])
