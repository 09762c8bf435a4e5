"""The colour-prompted hand segmentation and the process command's refusals, on synthetic inputs."""

import json

import numpy as np
import pytest

from tia_drake.perception.pipeline import crop_resize, episode_folders
from tia_drake.perception.segmentation import (
    Appearance,
    ColourSegmenter,
    background,
    moving_parts,
    seldom_free,
    without_still_regions,
)
from tia_drake.perception.task_frame import PerceptionError

SKIN, SLEEVE, TABLE = (0.80, 0.60, 0.45), (0.15, 0.25, 0.55), (0.47, 0.44, 0.38)


def shaded(mask_shape, albedo, shade):
    return (np.asarray(albedo)[None, None] * shade[..., None] * 255).astype(np.uint8)


def test_a_moving_arm_is_found_and_a_still_patch_of_its_colour_is_not():
    h, w, frames = 120, 160, 6
    yy, xx = np.mgrid[:h, :w]
    shade = 0.6 + 0.35 * (xx / w)  # light falling off across the image
    truth, video = [], []
    for t in range(frames):
        image = shaded((h, w), TABLE, np.full((h, w), 0.9))
        arm = (np.abs(yy - (40 + 6 * t) - 0.3 * (xx - 80)) < 9) & (xx > 30 + 5 * t)  # the sleeve
        hand = (np.abs(yy - (40 + 6 * t) - 0.3 * (xx - 80)) < 7) & (xx <= 30 + 5 * t) & (xx > 12 + 5 * t)
        still = (yy < 14) & (xx > 120)  # a skin-coloured box that never moves, apart from the arm
        for region, albedo in ((arm, SLEEVE), (hand, SKIN), (still, SKIN)):
            image[region] = shaded((h, w), albedo, shade)[region]
        video.append(image)
        truth.append(arm | hand)
    masks = ColourSegmenter(Appearance(SKIN, SLEEVE), rim_px=0).hand_masks(np.stack(video))
    for found, true in zip(masks, truth):
        assert (found & true).sum() / (found | true).sum() > 0.95
    assert not masks[:, :12, 125:].any()


def test_a_region_of_the_hand_mask_that_shows_the_background_is_dropped_and_the_hand_kept():
    h, w, frames = 60, 80, 12
    rng = np.random.default_rng(0)
    scene = rng.integers(40, 200, (h, w, 3)).astype(np.uint8)  # a textured, static scene
    video = np.repeat(scene[None], frames, axis=0)
    masks = np.zeros((frames, h, w), bool)
    for t in range(frames):  # a hand sweeping across, every pixel of it unlike the scene
        video[t, 10:30, 4 + 5 * t:16 + 5 * t] = 255 - scene[10:30, 4 + 5 * t:16 + 5 * t]
        masks[t, 10:30, 4 + 5 * t:16 + 5 * t] = True
    video[:, 10:14, 4:8] = scene[10:14, 4:8]  # ... but for a 16-px speck of the hand that matches the scene
    masks[6, 40:56, 10:40] = True  # the segmenter took a static block for the hand (480 px) in one frame
    masks[:, 40:50, 60:75] = True  # a region it marks in every frame: its background is unknown, kept
    out = without_still_regions(video, masks)
    assert not out[6, 40:56, 10:40].any()
    assert (out[:, 10:30] == masks[:, 10:30]).all() and out[:, 40:50, 60:75].all()
    assert (out[[t for t in range(frames) if t != 6]] == masks[[t for t in range(frames) if t != 6]]).all()
    assert without_still_regions(video, masks, min_px=500)[6, 40:56, 10:40].all()  # under the region size: kept


def test_a_mask_keeps_the_regions_that_moved_and_drops_a_static_one():
    mask = np.zeros((40, 60), bool)
    mask[5:15, 5:25] = True  # 200 px, 80 of them changed: kept
    mask[25:35, 30:55] = True  # 250 px, 25 changed: dropped at 30 %
    changed = np.zeros_like(mask)
    changed[5:15, 5:13] = True
    changed[25:35, 30:32] = True
    changed[25:26, 32:37] = True
    kept = moving_parts(mask, changed, 0.3)
    assert kept[5:15, 5:25].all() and not kept[25:35, 30:55].any()
    assert moving_parts(mask, changed, 0.05)[25:35, 30:55].all()


def test_the_background_takes_the_strictest_exclusion_that_leaves_a_frame():
    frames = np.full((5, 2, 3, 3), 100, np.uint8)
    frames[:3, 0, 0] = 200  # a held tool covers pixel (0, 0) in three of five frames
    frames[:, 1, 1] = 50  # a table of the tool's colour: pixel (1, 1) is tool-coloured in every frame
    tool = np.zeros((5, 2, 3), bool)
    tool[:3, 0, 0] = tool[:, 1, 1] = True
    hand = np.zeros_like(tool)
    assert background(frames)[0, 0, 0] == 200  # the plain median takes the tool for background
    still = background(frames, tool, hand)
    assert still[0, 0, 0] == 100 and still[1, 1, 0] == 50 and still[0, 2, 0] == 100
    frames[:4, 0, 1] = 200  # a sky of the tool's colour under the arm: the one frame left is an outlier
    frames[4, 0, 1] = 30
    tool[:4, 0, 1] = True
    assert background(frames, tool, hand)[0, 1, 0] == 30
    assert background(frames, tool, hand, least=0.3)[0, 1, 0] == 200


def test_a_pixel_covered_in_nine_frames_of_ten_has_no_background_to_go_by():
    """A tool held still over one spot for most of the video leaves its background there a guess (the median
    takes the tool's colours): those pixels are the ones seldom_free marks, over the frames background() uses."""
    covered = np.zeros((48, 2, 3), bool)
    covered[:46, 0, 0] = True  # free in 2 of 48 frames (1 of the 24 the median takes)
    covered[:40, 0, 1] = True  # free in 8 of 48 (4 of 24): enough
    covered[:, 1, 2] = True  # never free
    found = seldom_free(covered, 0.1)
    np.testing.assert_array_equal(found, [[True, False, False], [False, False, True]])
    assert not seldom_free(covered, 0.0)[0, 0] and seldom_free(covered, 0.0)[1, 2]  # no frame at all: still unknown


def test_bad_prompts_and_folders_fail_in_one_line(tmp_path):
    with pytest.raises(PerceptionError, match="not found"):
        Appearance.from_meta(tmp_path / "meta.json")
    (tmp_path / "meta.json").write_text(json.dumps({"task": "hammer"}))
    with pytest.raises(PerceptionError, match="no usable 'hand' entry"):
        Appearance.from_meta(tmp_path / "meta.json")
    with pytest.raises(PerceptionError, match="not a folder of recordings"):
        episode_folders(tmp_path / "nowhere")
    with pytest.raises(PerceptionError, match="no episode_NNNN"):
        episode_folders(tmp_path)


def test_crop_then_resize_keeps_the_centre_square():
    image = np.zeros((480, 640, 3), np.uint8)
    image[:, 80:560] = 200  # the centred 480 x 480 square
    out = crop_resize(image)
    assert out.shape == (128, 128, 3) and (out == 200).all()


def test_dataset_steps_pair_each_pose_with_the_next_and_skip_lost_frames():
    from pathlib import Path

    from pydrake.math import RigidTransform

    from tia_drake.frames import pose_to_vector9
    from tia_drake.perception.pipeline import EpisodePerception, blacked_frames, filled_frames, masked_steps
    from tia_drake.perception.tool_tracking import LOST, TRACKED

    T, h, w = 6, 48, 64
    poses = np.stack([np.eye(4)] * T)
    poses[:, 0, 3] = np.arange(T) * 0.01  # the tool slides 1 cm a frame
    status = np.full(T, TRACKED)
    status[3] = LOST
    poses[3] = np.nan
    hands = np.zeros((2, T, h, w), bool)
    for t in range(T):
        hands[:, t, :10, 10 * t:10 * t + 10] = True  # a hand moving along the top
    frames = [np.where(hands[v][..., None], 255, np.full((T, h, w, 3), 50)).astype(np.uint8) for v in range(2)]
    result = EpisodePerception(Path("x"), np.zeros((2, T, 4, 4)), np.zeros((2, T)), hands, poses, status, np.ones(T))
    runs = list(masked_steps(result, filled_frames(result, frames)))
    # steps 0 and 1 (step 2's next pose is lost), then step 4 (to 5), in each view
    assert [(v, first, len(images)) for v, first, images, _, _ in runs] == [(0, 0, 2), (0, 4, 1), (1, 0, 2), (1, 4, 1)]
    for v, first, images, tool_pose, action in runs:
        steps = range(first, first + len(images))
        np.testing.assert_allclose(tool_pose[:, 0], [0.01 * t for t in steps])
        np.testing.assert_allclose(action, [pose_to_vector9(RigidTransform(poses[t + 1])) for t in steps])
        assert images.shape[1:] == (128, 128, 3) and (images == 50).all()  # the hand filled from behind it
    # blacked out instead, as the robot's arm is at deployment: black exactly where the hand was
    blacked = blacked_frames(result, frames)
    for v in range(2):
        np.testing.assert_array_equal(blacked[v][hands[v]], 0)
        np.testing.assert_array_equal(blacked[v][~hands[v]], 50)
    # the fill is np.where's, pixel for pixel, whatever lies under the hand
    from tia_drake.perception.pipeline import under_hand
    rng = np.random.default_rng(0)
    video, fill, mask = rng.integers(0, 256, (T, h, w, 3), np.uint8), rng.integers(0, 256, (h, w, 3), np.uint8), \
        rng.random((T, h, w)) < 0.3
    np.testing.assert_array_equal(under_hand(video, mask, fill), np.where(mask[..., None], fill, video))


def test_hand_regions_away_from_the_arm_that_leaves_the_image_are_dropped():
    from tia_drake.perception.segmentation import attached_to_arm

    mask = np.zeros((120, 160), bool)
    mask[60:80, 0:50] = True  # the forearm, running out of the image's left edge
    mask[62:78, 55:70] = True  # the fist, split off it by a handle 5 px wide: near, kept
    mask[20:35, 120:135] = True  # a brown bun in the air, far from the arm: dropped
    kept = attached_to_arm(mask)
    assert kept[70, 10] and kept[70, 60] and not kept[25, 125]
    assert kept.sum() == mask.sum() - 15 * 15
    inside = np.zeros_like(mask)
    inside[40:60, 40:60] = inside[90:100, 120:130] = True  # nothing reaches the edge: all kept
    np.testing.assert_array_equal(attached_to_arm(inside), inside)


def test_the_region_tests_in_the_masks_box_are_the_whole_images():
    """attached_to_arm and moving_parts work in the mask's bounding box only: the same result as over the whole
    image (random blobs, many touching the image's edges, some masks empty)."""
    import cv2

    from tia_drake.perception.segmentation import attached_to_arm

    def whole_image(mask, reach_px):
        count, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
        if count <= 2:
            return mask
        x, y, w, h = (stats[:, i] for i in (cv2.CC_STAT_LEFT, cv2.CC_STAT_TOP, cv2.CC_STAT_WIDTH, cv2.CC_STAT_HEIGHT))
        edge = (x == 0) | (y == 0) | (x + w == mask.shape[1]) | (y + h == mask.shape[0])
        edge[0] = False
        if not edge.any():
            return mask
        arm = np.isin(labels, np.flatnonzero(edge)).astype(np.uint8)
        near = cv2.dilate(arm, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * reach_px + 1,) * 2)) > 0
        keep = np.zeros(count, bool)
        keep[np.unique(labels[near & mask])] = True
        keep[0] = False
        return keep[labels]

    def moving_whole(mask, changed, fraction):
        count, labels = cv2.connectedComponents(mask.astype(np.uint8))
        if count <= 1:
            return mask
        moved = np.bincount(labels[changed], minlength=count)
        keep = moved >= fraction * np.bincount(labels.ravel(), minlength=count)
        keep[0] = False
        return keep[labels]

    rng = np.random.default_rng(0)
    for _ in range(200):
        mask = np.zeros((120, 160), np.uint8)
        for _ in range(rng.integers(0, 8)):
            centre = (int(rng.integers(-20, 180)), int(rng.integers(-20, 140)))
            cv2.circle(mask, centre, int(rng.integers(2, 30)), 1, -1)
        changed = rng.uniform(size=mask.shape) < rng.uniform(0.1, 0.6)
        np.testing.assert_array_equal(attached_to_arm(mask > 0, 25), whole_image(mask > 0, 25))
        np.testing.assert_array_equal(moving_parts(mask > 0, changed, 0.3), moving_whole(mask > 0, changed, 0.3))


def test_the_background_is_numpys_masked_median_value_for_value():
    """segmentation.background (a compiled per-pixel median) against np.nanmedian over the frames each pixel's
    first mask with enough free frames leaves, then np.median over all: odd and even counts, a subsampled
    video, pixels that no mask leaves free, and values that span the whole range or a few levels."""
    import warnings

    from tia_drake.perception.segmentation import background

    rng = np.random.default_rng(0)
    for count, least, spread in ((1, 0.0, 256), (2, 0.0, 256), (5, 0.0, 256), (24, 0.1, 256), (50, 0.3, 256),
                                 (24, 0.0, 4), (37, 0.1, 2)):  # a still pixel's few levels too
        frames = (rng.integers(0, 257 - spread, (1, 30, 40, 3)) + rng.integers(0, spread, (count, 30, 40, 3))
                  ).astype(np.uint8)
        masks = [rng.random((count, 30, 40)) < p for p in (0.8, 0.4)]
        step = max(1, count // 24)
        sub = frames[::step].astype(np.float64)
        expected = np.median(sub, axis=0)
        todo = np.ones((30, 40), bool)
        for mask in masks:
            stack = sub.copy()
            stack[mask[::step]] = np.nan
            free = (~mask[::step]).sum(axis=0) >= max(1.0, least * len(sub))
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)  # the pixels without a value
                median = np.nanmedian(stack, axis=0)
            expected[todo & free] = median[todo & free]
            todo &= ~free
        np.testing.assert_array_equal(background(frames, *masks, least=least), expected.astype(np.uint8))
        np.testing.assert_array_equal(background(frames), np.median(sub, axis=0).astype(np.uint8))


def test_a_background_worked_out_only_where_a_mask_was_added_is_the_whole_computation():
    """The tracker's second background (the tracked tool's cover joined to every mask) is worked out only where
    that cover is ever set (segmentation.unchanged_by); elsewhere it keeps the first one's value. Against the
    full computation, after a lax first background (the hand alone) and after a strict one (two masks, a tenth)."""
    from tia_drake.perception.segmentation import background, unchanged_by

    rng = np.random.default_rng(3)
    for count in (12, 30, 50):
        frames = rng.integers(0, 256, (count, 24, 32, 3), dtype=np.uint8)
        hand = rng.random((count, 24, 32)) < rng.random((24, 32))  # some pixels nearly always covered
        added = np.zeros_like(hand)
        added[:, 5:15, 8:20] = rng.random((count, 10, 12)) < 0.3
        colour = rng.random((count, 24, 32)) < 0.2
        lax = background(frames, hand)
        np.testing.assert_array_equal(
            background(frames, hand | added, hand, least=0.1, known=(lax, unchanged_by(added, hand, True))),
            background(frames, hand | added, hand, least=0.1))
        strict = background(frames, hand | colour, hand, least=0.1)
        np.testing.assert_array_equal(
            background(frames, hand | added | colour, hand | added, hand, least=0.1,
                       known=(strict, unchanged_by(added, hand, False))),
            background(frames, hand | added | colour, hand | added, hand, least=0.1))
        assert unchanged_by(added, hand, False).sum() < 24 * 32  # the shortcut was taken somewhere
