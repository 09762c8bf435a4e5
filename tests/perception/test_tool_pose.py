"""Two-view geometry and the tool's pose on synthetic inputs with known answers."""

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tia_drake import MODELS_DIR
from tia_drake.perception.contour_fit import SilhouetteView, fit_contours
from tia_drake.perception.silhouette import MeshModel, project, render_silhouette, transform
from tia_drake.perception.stereo import fundamental_matrix, projection_matrix, triangulate
from tia_drake.perception.tool_model import load_tool_mesh, load_tool_model
from tia_drake.perception.tool_tracking import TrackerConfig, pose_error

K = np.array([[503.17, 0.0, 319.0], [0.0, 503.17, 239.0], [0.0, 0.0, 1.0]])


def look_at(eye, target=(0.0, 0.0, 0.1)) -> np.ndarray:
    """X_TaskCamera of an OpenCV camera (z forward, y down) at `eye` looking at `target`."""
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    z = (target - eye) / np.linalg.norm(target - eye)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    X = np.eye(4)
    X[:3, :3], X[:3, 3] = np.c_[x, np.cross(z, x), z], eye
    return X


CAMERAS = [look_at([0.55, -0.55, 0.55]), look_at([0.6, 0.45, 0.5])]


def pose(rpy_deg, xyz) -> np.ndarray:
    X = np.eye(4)
    X[:3, :3], X[:3, 3] = Rotation.from_euler("xyz", rpy_deg, degrees=True).as_matrix(), xyz
    return X


def test_triangulation_and_the_epipolar_constraint_recover_known_points():
    rng = np.random.default_rng(0)
    points = rng.uniform([-0.2, -0.2, 0.0], [0.2, 0.2, 0.3], (50, 3))
    P = [projection_matrix(K, X) for X in CAMERAS]
    uv = [(np.c_[points, np.ones(50)] @ Pi.T) for Pi in P]
    uv = [x[:, :2] / x[:, 2:] for x in uv]
    found, error = triangulate(P[0], P[1], uv[0], uv[1])
    np.testing.assert_allclose(found, points, atol=1e-9)
    assert error.max() < 1e-6
    F = fundamental_matrix(K, CAMERAS[0], K, CAMERAS[1])
    residual = np.einsum("ni,ij,nj->n", np.c_[uv[1], np.ones(50)], F, np.c_[uv[0], np.ones(50)])
    assert np.abs(residual).max() < 1e-9 * np.abs(F).max() * 1e6
    # a pixel off the epipolar line is noticed
    wrong = np.einsum("i,ij,j->", np.r_[uv[1][0] + [0, 5.0], 1], F, np.r_[uv[0][0], 1])
    assert abs(wrong) > 100 * np.abs(residual).max()


@pytest.mark.parametrize("hand_covers_half", [False, True])
def test_the_contour_fit_finds_a_known_pose_from_two_silhouettes(hand_covers_half):
    model = MeshModel.from_trimesh(load_tool_mesh(MODELS_DIR / "tools" / "hammer"))
    X_true = pose([20.0, -30.0, 40.0], [0.02, -0.03, 0.15])
    views = []
    for X_TC in CAMERAS:
        mask = render_silhouette(model, np.linalg.inv(X_TC) @ X_true, K, (480, 640)).astype(bool)
        hand = np.zeros_like(mask)
        if hand_covers_half:  # a hand over the handle's grip half: those pixels say nothing of the tool
            ys, xs = np.nonzero(mask)
            grip = project(K, transform(np.linalg.inv(X_TC) @ X_true, np.array([[0.28, 0.0, -0.05]])))[0]
            near = np.argsort(np.linalg.norm(np.c_[xs, ys] - grip, axis=1))[: len(xs) // 2]
            hand[ys[near], xs[near]] = True
            hand = cv2.dilate(hand.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
        views.append(SilhouetteView(K, X_TC, mask & ~hand, hand))
    if hand_covers_half:  # half the outline gone narrows the basin: from 1 cm / 5 deg it stops at 2.8 deg
        start, off = pose([21.0, -29.0, 39.0], [0.022, -0.032, 0.151]), (0.002, 1.2)  # 3 mm, 1.4 deg
    else:
        start, off = pose([24.0, -26.0, 37.0], [0.028, -0.036, 0.157]), (0.008, 3.0)  # 1 cm, ~5 deg
    fit = fit_contours(model, views, start)
    dp, dr = pose_error(fit.X_TaskTool, X_true, model.symmetries)
    # measured: 0.2 mm / 0.10 deg whole, 0.6 mm / 0.59 deg half hidden
    assert dp < 0.001 and dr < 1.0, (dp, dr)
    assert fit.iou > 0.95
    before = pose_error(start, X_true, model.symmetries)
    assert before[0] > off[0] and before[1] > off[1]


def test_the_contour_fit_places_a_change_masks_edge_within_its_pixels():
    """A change mask takes in the pixels the tool only partly covers, so its outline lies outside the true
    edge; the pixels' contrast (in proportion to their cover) puts the edge back where it is."""
    model = MeshModel.from_trimesh(load_tool_mesh(MODELS_DIR / "tools" / "hammer"))
    X_true = pose([20.0, -30.0, 40.0], [0.02, -0.03, 0.15])
    n = 8  # each pixel's cover: the silhouette drawn 8 times finer, area-averaged
    K_fine = np.array([[n, 0, 0.5 * (n - 1)], [0, n, 0.5 * (n - 1)], [0, 0, 1.0]]) @ K
    covers = [cv2.resize(render_silhouette(model, np.linalg.inv(X_TC) @ X_true, K_fine, (480 * n, 640 * n), 1)
                         .astype(np.float32), (640, 480), interpolation=cv2.INTER_AREA) for X_TC in CAMERAS]
    start = pose([22.0, -28.0, 38.5], [0.023, -0.033, 0.153])
    errors = []
    for use_contrast in (True, False):
        views = [SilhouetteView(K, X_TC, cover > 0.1, np.zeros((480, 640), bool),
                                contrast=90.0 * cover if use_contrast else None)
                 for X_TC, cover in zip(CAMERAS, covers)]
        errors.append(pose_error(fit_contours(model, views, start).X_TaskTool, X_true, model.symmetries))
    # measured: 0.09 mm / 0.06 deg with the contrast, 0.37 mm / 0.27 deg taking the mask's pixels whole
    assert errors[0][0] < 0.00015 and errors[0][1] < 0.1, errors
    assert errors[1][0] > 2 * errors[0][0] and errors[1][1] > 2 * errors[0][1], errors


def test_a_grip_outside_the_hand_is_pulled_to_the_nearest_hand_pixel():
    from tia_drake.perception.contour_fit import nearest_maps, nearest_occluder_pixel
    from tia_drake.perception.fit_kernel import _round_pairs, rims_for
    from tia_drake.perception.silhouette import DRAWN_GROW

    model = MeshModel.from_trimesh(load_tool_mesh(MODELS_DIR / "tools" / "hammer"))
    hand = np.zeros((480, 640), bool)
    hand[200:260, 300:340] = True  # the hand: x 300..339, y 200..259
    view = SilhouetteView(K, np.eye(4), np.zeros_like(hand), hand)
    nearest = nearest_maps([nearest_occluder_pixel(view)], hand.shape)
    X = pose([0, 0, 0], [0.0, 0.0, 1.0])  # the tool a metre in front of the camera (task frame = camera frame)
    outline = np.array([[5.0, 5.0]])  # one outline pixel, out of every contour point's reach: only the grip pairs

    def grip_pairs(pixel):
        grip = transform(np.linalg.inv(X), np.array([[(pixel[0] - K[0, 2]) / K[0, 0],
                                                       (pixel[1] - K[1, 2]) / K[1, 1], 1.0]]))[0]
        view_, points, targets, normals, _, _ = _round_pairs(
            X, model.vertices, model.faces, model.edges, model.edge_faces, model.face_normals, model.face_centres,
            np.eye(4)[None], K[None], hand[None], outline, np.array([[1.0, 0.0]]), np.array([0, 1]), 0.5, 0.001,
            DRAWN_GROW, grip, 5, nearest, 1, rims_for(1, *hand.shape, len(model.vertices), 0.0))
        return points, targets, normals

    points, targets, normals = grip_pairs((250.0, 230.0))
    assert len(points) == 5
    np.testing.assert_allclose(targets[0], [300.0, 230.0])  # the hand's left edge, straight across
    np.testing.assert_allclose(normals[0], [-1.0, 0.0], atol=1e-9)  # the offset points away from the hand
    assert len(grip_pairs((320.0, 230.0))[0]) == 0  # held: no pull
    no_hand = SilhouetteView(K, np.eye(4), np.zeros_like(hand), np.zeros_like(hand))
    assert nearest_occluder_pixel(no_hand) is None


def test_symmetries_are_found_only_where_the_mesh_has_them():
    hammer = MeshModel.from_trimesh(load_tool_mesh(MODELS_DIR / "tools" / "hammer"))
    spoon = MeshModel.from_trimesh(load_tool_mesh(MODELS_DIR / "tools" / "spoon"))
    assert len(spoon.symmetries) == 1  # identity only: the bowl opens one way
    assert len(hammer.symmetries) == 2  # the claw-less head looks the same both ways round
    S = hammer.symmetries[1]
    np.testing.assert_allclose(S[:3, :3], np.diag([1.0, -1.0, -1.0]), atol=1e-9)  # a half-turn about the handle
    np.testing.assert_allclose(S[:3, 3], [0.0, 0.0, -0.10], atol=2e-3)  # about the handle's axis (z = -5 cm)
    X = pose([10.0, 20.0, 30.0], [0.1, 0.0, 0.2])
    assert pose_error(X @ S, X, hammer.symmetries) == pytest.approx((0.0, 0.0), abs=1e-6)
    assert pose_error(X @ S, X)[1] == pytest.approx(180.0, abs=0.5)


def test_tool_colours_come_from_the_model():
    hammer = load_tool_model(MODELS_DIR / "tools" / "hammer")
    assert set(hammer.colours) == {(0.62, 0.64, 0.68), (0.55, 0.36, 0.18)}  # steel head, wooden handle


@pytest.mark.parametrize("tool", ["hammer", "spoon", "hook"])
def test_a_noisy_half_point_cloud_is_registered_to_the_mesh_without_a_hint(tool):
    import trimesh

    from tia_drake.perception.registration import SurfaceModel, register

    mesh = load_tool_mesh(MODELS_DIR / "tools" / tool)
    rng = np.random.default_rng(3)
    points = trimesh.sample.sample_surface(mesh, 3000, seed=1)[0]
    half = points[points[:, 1] < np.median(points[:, 1])]  # the far side is missing (a camera sees one side)
    X_PointsModel = pose([35.0, -60.0, 120.0], [0.3, -0.2, 0.1])  # where the scan saw the tool
    seen = half @ X_PointsModel[:3, :3].T + X_PointsModel[:3, 3] + rng.normal(0.0, 0.001, half.shape)  # 1 mm noise
    found = register(SurfaceModel(mesh), seen)
    symmetries = MeshModel.from_trimesh(mesh).symmetries
    dp, dr = pose_error(np.linalg.inv(found.X_ModelPoints), X_PointsModel, symmetries)
    assert dp < 0.002 and dr < 1.5, (dp, dr)
    assert found.rms < 0.0015  # the noise, not a wrong fit


def test_smoothing_quiets_jitter_but_keeps_a_strike():
    from tia_drake.perception.poses import smooth

    rng = np.random.default_rng(0)
    T = 20
    truth = np.stack([pose([0.0, 0.0, 5.0 * t], [0.01 * t, 0.0, 0.1]) for t in range(T)])  # steady motion
    noisy = truth.copy()
    noisy[:, :3, 3] += rng.normal(0.0, 0.0008, (T, 3))
    valid = np.ones(T, bool)
    before = np.linalg.norm(noisy[1:-1, :3, 3] - truth[1:-1, :3, 3], axis=1).mean()
    after = np.linalg.norm(smooth(noisy, valid)[1:-1, :3, 3] - truth[1:-1, :3, 3], axis=1).mean()
    assert after < 0.85 * before
    strike = truth.copy()
    strike[10, 2, 3] -= 0.05  # the head 5 cm down for one frame
    np.testing.assert_array_equal(smooth(strike, valid)[10], strike[10])
    gap = valid.copy()
    gap[5] = False  # a lost neighbour: frames 4 and 6 are left as measured
    np.testing.assert_array_equal(smooth(noisy, gap)[[4, 6]], noisy[[4, 6]])


def test_a_spoon_half_turned_about_its_handle_is_told_apart_by_where_the_hand_is():
    """Bowl up or bowl down, a shallow spoon's two silhouettes are much alike; the project's tools are held
    from their -z side, so where two fits a half turn apart score alike, the hand's place decides."""
    from tia_drake.perception.tool_tracking import ToolTracker

    tracker = ToolTracker(load_tool_model(MODELS_DIR / "tools" / "spoon"), TrackerConfig(rotations=1))
    assert tracker.held is not None
    X_true = pose([10.0, 35.0, 60.0], [0.0, 0.02, 0.12])
    flipped = X_true @ tracker.flip
    assert pose_error(flipped, X_true)[1] > 179.0 and pose_error(flipped, X_true)[0] < 0.02  # the origin: 5 mm off
    cube = np.array(np.meshgrid(*[np.linspace(-0.03, 0.03, 5)] * 3)).reshape(3, -1).T

    def hands_at(side):  # a 6 cm block beyond the handle's end, 6 cm to the tool's -z (side -1) or +z
        masks = []
        for X_TC in CAMERAS:
            X_CT = np.linalg.inv(X_TC) @ X_true
            hull = cv2.convexHull(np.round(project(K, transform(X_CT, tracker.held[0] + [0.10, 0.0, 0.06 * side]
                                                                 + cube))).astype(np.int32))
            masks.append(cv2.fillConvexPoly(np.zeros((480, 640), np.uint8), hull, 1).astype(bool))
        return masks

    below, above = hands_at(-1.0), hands_at(1.0)
    agree = tracker.grip_agreement(X_true, below, [K, K], CAMERAS)
    assert 0.04 < agree < 0.09  # metres to the -z side: the block's centre is 6 cm off the grip, at 45 deg from x
    assert tracker.grip_agreement(flipped, below, [K, K], CAMERAS) < -0.04
    tie, better, clear = (flipped, 0.80), (flipped, 0.87), (flipped, 0.95)
    assert tracker.half_turn_choice((X_true, 0.81), tie, below, [K, K], CAMERAS)[0] is X_true
    assert tracker.half_turn_choice((X_true, 0.81), tie, above, [K, K], CAMERAS)[0] is flipped
    # a hand 6 cm to one side outweighs an IoU 0.06 better (food in the bowl), not one 0.14 better
    assert tracker.half_turn_choice((X_true, 0.81), better, below, [K, K], CAMERAS)[0] is X_true
    assert tracker.half_turn_choice((X_true, 0.81), clear, below, [K, K], CAMERAS)[0] is flipped
    level = hands_at(0.0)  # beyond the handle's end on its axis: the hand says nothing, the IoU decides
    assert tracker.half_turn_choice((X_true, 0.81), better, level, [K, K], CAMERAS)[0] is flipped
    assert tracker.against_hand(flipped, below, [K, K], CAMERAS) and not tracker.against_hand(X_true, below, [K, K],
                                                                                               CAMERAS)
    assert not tracker.against_hand(flipped, level, [K, K], CAMERAS)
    assert tracker.grip_agreement(X_true, [np.zeros((480, 640), bool)] * 2, [K, K], CAMERAS) == 0.0  # no hand


def test_tool_colours_that_are_the_scenes_do_not_mark_the_tool_out_of_its_background():
    """A scanned hammer's greys match most of a grey table: they would keep every frame of the table out of
    its background. Colours matching half a hand-free background or more are dropped, distinct ones kept."""
    from tia_drake.perception.evidence import ToolEvidence
    from tia_drake.perception.segmentation import lookup

    blue, grey = (0.11, 0.23, 0.39), (0.54, 0.53, 0.49)
    evidence = ToolEvidence([blue, grey])
    still = np.zeros((40, 40, 3), np.uint8)
    still[:, :] = np.round(np.array(grey) * 255)  # a grey table ...
    still[:10] = (200, 220, 240)  # ... under a pale sky
    table = evidence.distinct_table([still, still])
    patch = np.zeros((2, 2, 3), np.uint8)
    assert lookup(table, patch + np.round(np.array(blue) * 255).astype(np.uint8)).all()
    assert not lookup(table, still).any()  # the grey is the scene's
    still[:20] = np.round(np.array(blue) * 255)  # half blue, half grey: no colour of its own left
    still[20:] = np.round(np.array(grey) * 255)
    assert evidence.distinct_table([still, still]) is None


def test_the_tools_own_colour_shows_it_where_its_background_is_a_guess():
    """A handle held in one place for most of the video is its own background there (unknown): nothing changed
    marks it. A colour of its own (one the scene lacks) still shows it, at full contrast; the scene's colours there
    stay hidden, and the hand stays the hand. Without the tool's own colours, all of it is hidden."""
    from tia_drake.perception.evidence import ToolEvidence

    blue, grey = (0.11, 0.23, 0.39), (0.54, 0.53, 0.49)
    evidence = ToolEvidence([blue, grey])
    still = np.zeros((40, 40, 3), np.uint8)
    still[:] = np.round(np.array(grey) * 255)  # a grey table
    own = evidence.own_table([still])
    image = still.copy()
    image[10:20, 5:35] = np.round(np.array(blue) * 255)  # the handle ...
    hand = np.zeros((40, 40), bool)
    hand[10:20, 30:35] = True  # ... with the fist over its end
    handle = np.zeros((40, 40), bool)
    handle[10:20, 5:30] = True
    unknown = np.zeros((40, 40), bool)
    unknown[5:25] = True
    still_there = np.zeros((40, 40), np.float32)  # the median took the handle in: no contrast anywhere
    near, placed, others = evidence.observed([image], [hand], [still_there], [unknown], own)
    assert near[0][handle].all() and not near[0][~handle].any()
    assert (placed[0][handle] == 255).all() and not placed[0][~handle].any()
    assert not others[0][handle].any() and others[0][unknown & ~handle].all()
    near, _, others = evidence.observed([image], [hand], [still_there], [unknown], None)
    assert not near[0].any() and others[0][unknown].all()


def test_a_tool_with_no_grip_to_go_by_takes_the_half_turn_that_fits_better():
    """A scan in its own frame says nothing of how it is held: of two fits a half turn apart about its long
    axis, the better IoU wins; within the tie, the one nearer the previous frame's pose (continuity)."""
    import trimesh

    from tia_drake.perception.tool_model import ToolModel
    from tia_drake.perception.tool_tracking import ToolTracker

    handle = trimesh.creation.box([0.25, 0.025, 0.02])  # a handle along x, a head at one end, a claw one side
    head = trimesh.creation.box([0.03, 0.11, 0.03], transform=trimesh.transformations.translation_matrix([0.11, 0.0,
                                                                                                          0.0]))
    claw = trimesh.creation.box([0.02, 0.04, 0.05], transform=trimesh.transformations.translation_matrix([0.11, 0.07,
                                                                                                          0.01]))
    mesh = trimesh.util.concatenate([handle, head, claw])
    tracker = ToolTracker(ToolModel(mesh, ((0.5, 0.5, 0.5),)), TrackerConfig(rotations=1))
    assert tracker.held is None and not tracker.flip_symmetric
    X = pose([5.0, -10.0, 30.0], [0.0, 0.0, 0.1])
    turned = X @ tracker.flip
    assert tracker.unheld_half_turn((X, 0.59), (turned, 0.76), previous=X)[0] is turned  # fits better: wins
    assert tracker.unheld_half_turn((X, 0.75), (turned, 0.76), previous=X)[0] is X  # a tie: the previous pose's
    assert tracker.unheld_half_turn((X, 0.75), (turned, 0.76), previous=turned)[0] is turned
    assert tracker.unheld_half_turn((X, 0.75), (turned, 0.76), previous=None)[0] is turned
    # the project's claw-less hammer looks the same either way round: no such check
    assert ToolTracker(load_tool_model(MODELS_DIR / "tools" / "hammer"), TrackerConfig(rotations=1)).flip_symmetric


def test_a_big_moving_thing_of_other_colours_beside_the_tool_is_not_its_evidence():
    """A bottle swinging on a hook changes more pixels than the tool's whole silhouette, in colours that are
    not the tool's: it hides the tool (as the hand does) instead of counting as it. A thing smaller than
    the silhouette, and the tool's own pixels, stay evidence."""
    from tia_drake.perception.tool_tracking import ToolTracker

    tracker = ToolTracker(load_tool_model(MODELS_DIR / "tools" / "hammer"), TrackerConfig(rotations=1))
    X = pose([0.0, 0.0, 30.0], [0.0, 0.0, 0.1])
    sils = tracker._silhouettes(X, [K, K], CAMERAS, (480, 640))
    steel = np.round(np.array(tracker.evidence.colours[0]) * 255).astype(np.uint8)

    def scene(area_ratio):
        """Per view: (image, changed pixels, the green block) with a block of area_ratio x the silhouette's
        area touching the silhouette's lowest row."""
        out = []
        for sil in sils:
            image = np.full((480, 640, 3), 120, np.uint8)
            image[sil] = steel
            ys, xs = np.nonzero(sil)
            side, x0 = int(np.sqrt(area_ratio * sil.sum())) + 1, int(xs.mean())
            block = np.zeros((480, 640), bool)
            block[ys.max():ys.max() + side, x0:x0 + side] = True
            block &= ~sil
            image[block] = (30, 110, 40)
            out.append((image, sil | block, block))
        return out

    big = scene(2.0)
    others = tracker.evidence.not_the_tool([v[0] for v in big], [v[1] for v in big], sils)
    for other, (_, _, block), sil in zip(others, big, sils):
        assert other[block].mean() > 0.8  # all but the band within 7 px of the tool's colours (measured 0.86)
        assert not other[sil].any()
    small = scene(0.3)
    assert not any(o.any() for o in tracker.evidence.not_the_tool([v[0] for v in small], [v[1] for v in small], sils))


def test_a_turn_the_outline_cannot_see_keeps_the_start_and_one_it_sees_is_fitted():
    """A hook's rod is round: with its bend behind a bottle, its roll about the rod is not in the outline, and
    an unanchored fit wanders off (measured 17.7 mm / 4.5 deg from an 8 deg roll); the tracker's pull back to
    the start (prior_pairs, its default of half an outline pair, in the point-to-line steps) keeps the start's
    pose (1.5 mm / 0.5 deg from it). With the bend in sight the same pull leaves 1.3 deg of the 8 (0.07
    without it): the lag a fast turn pays."""
    model = MeshModel.from_trimesh(load_tool_mesh(MODELS_DIR / "tools" / "hook"))
    prior = 0.5
    X_true = pose([10.0, -20.0, 30.0], [0.02, -0.03, 0.15])
    start = X_true @ pose([8.0, 0.0, 0.0], [0.0, 0.0, 0.0])  # rolled 8 deg about the rod (tool x)
    yy, xx = np.mgrid[:480, :640]
    fits = {}
    for hidden in (False, True):
        views = []
        for X_TC in CAMERAS:
            mask = render_silhouette(model, np.linalg.inv(X_TC) @ X_true, K, (480, 640)).astype(bool)
            bend = project(K, transform(np.linalg.inv(X_TC) @ X_true, np.zeros((1, 3))))[0]  # origin: the bend
            bottle = (np.hypot(xx - bend[0], yy - bend[1]) < 45) if hidden else np.zeros_like(mask)
            views.append(SilhouetteView(K, X_TC, mask & ~bottle, bottle))
        for pairs in (0.0, prior):
            fits[hidden, pairs] = fit_contours(model, views, start, prior_pairs=pairs).X_TaskTool
    assert pose_error(fits[False, 0.0], X_true)[1] < 0.3
    assert pose_error(fits[False, prior], X_true)[1] < 2.0  # seen: most of the 8 deg made good
    assert pose_error(fits[True, 0.0], X_true)[0] > 0.01  # unseen, unanchored: it wanders
    moved = pose_error(fits[True, prior], start)
    assert moved[0] < 0.003 and moved[1] < 1.0, moved  # unseen, anchored: it stays where it started


def test_a_thing_of_colours_the_tool_lacks_in_its_bowl_hides_it_and_its_own_shade_does_not():
    """A meatball in a spoon's bowl changed against the background as the spoon did: counted as the spoon it
    pulls the fit to cover it. Where the tool's colours are all its surface has (the project's SDF
    materials), a blob of another colour is foreign: it hides the tool as the hand does. The spoon's own
    shaded neck (too dark for its colour to mean anything) is not; a blob darker than any shade of the tool (a dark
    hand's shadowed underside) is; a scan's texture colours say nothing."""
    from tia_drake.perception.evidence import ToolEvidence

    spoon = load_tool_model(MODELS_DIR / "tools" / "spoon")
    assert spoon.colours_complete
    model = MeshModel.from_trimesh(spoon.mesh)
    X = pose([0.0, 0.0, 30.0], [0.0, 0.0, 0.1])
    sil = render_silhouette(model, np.linalg.inv(CAMERAS[0]) @ X, K, (480, 640)).astype(bool)
    image = np.full((480, 640, 3), 120, np.uint8)
    image[sil] = np.round(np.array(spoon.colours[0]) * 255).astype(np.uint8)
    ys, xs = np.nonzero(sil)
    yy, xx = np.mgrid[:480, :640]
    ball = np.hypot(xx - xs[np.argmax(xs)], yy - ys[np.argmax(xs)]) < 8  # on the tool's far end
    image[ball] = (150, 80, 45)
    shade = sil & (np.abs(xx - xs.mean()) < 6)  # a band across the tool in deep shadow
    image[shade] = (12, 11, 10)
    # beside the other end, a dark hand's shadowed underside: darker than any shade of steel
    fist = (np.hypot(xx - xs[np.argmin(xs)] + 10, yy - ys[np.argmin(xs)]) < 8) & ~sil
    image[fist] = (9, 6, 2)
    near = sil | ball | fist
    found = ToolEvidence(spoon.colours, complete=True).foreign(image, near)
    assert found[ball].mean() > 0.95 and found[fist].mean() > 0.95
    grown = cv2.dilate(ball.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    grown |= cv2.dilate(fist.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    assert not found[sil & ~grown].any()  # neither the tool's lit pixels nor its shade
    assert not ToolEvidence(spoon.colours, complete=False).foreign(image, near).any()
    # a tool with a near-black colour (a golf club's shaft): any dark pixel may be its own shade, none is foreign
    image[fist] = (1, 1, 1)  # as black as its shade in shadow gets
    club = ToolEvidence([*spoon.colours, (0.12, 0.12, 0.13)], complete=True).foreign(image, near)
    assert club[ball].mean() > 0.95 and not club[fist].any()


def test_the_tracked_tools_silhouettes_keep_a_resting_tool_out_of_its_background():
    """A tool that rests in one place for most of the video is the median background there (a ghost of it,
    then, is in every later frame's evidence). The tracked silhouettes, grown a little and left out of the
    median, give back the scene behind it; a lost frame covers nothing."""
    from tia_drake.perception.segmentation import background, seldom_free
    from tia_drake.perception.tool_tracking import LOST, TRACKED, ToolTrack, ToolTracker

    tool = load_tool_model(MODELS_DIR / "tools" / "hammer")
    tracker = ToolTracker(tool, TrackerConfig(rotations=1))
    T, rest, X_TC = 12, pose([0.0, 0.0, 30.0], [0.0, 0.0, 0.1]), CAMERAS[0]
    poses = np.stack([rest] * 9 + [pose([0.0, 0.0, 60.0], [0.05, 0.03, 0.1])] * 3)
    status = np.array([TRACKED] * 11 + [LOST])
    scene = cv2.GaussianBlur(np.random.default_rng(0).integers(40, 220, (480, 640, 3)).astype(np.uint8), (0, 0), 5)
    frames = np.repeat(scene[None], T, 0)
    sils = [render_silhouette(tracker.model, np.linalg.inv(X_TC) @ X, K, (480, 640)).astype(bool) for X in poses]
    for frame, sil in zip(frames, sils):
        frame[sil] = (160, 163, 170)
    track = ToolTrack(poses, status, np.ones(T))
    covered = tracker.covered(track, [K], np.array([[X_TC] * T]), (480, 640))[0]
    assert covered.shape == (T, 480, 640) and not covered[11].any()
    assert covered[0][sils[0]].all() and covered[0].sum() > sils[0].sum()  # grown past the silhouette
    none = np.zeros((T, 480, 640), bool)
    ghost = np.abs(background(frames, none).astype(int) - scene).max(axis=-1) > 12
    assert ghost[sils[0]].mean() > 0.9  # the tool at rest is the plain median there
    cleared = np.abs(background(frames, covered, none, least=0.1).astype(int) - scene).max(axis=-1) > 12
    free = ~seldom_free(covered, 0.1)  # where the tool lay in every frame but the lost one: unknown
    assert free[sils[0]].mean() > 0.5 and not cleared[sils[0] & free].any()


def test_a_second_tracking_started_from_the_first_needs_no_global_search_where_the_first_fits():
    """Tracked again (against a background without the tool's ghost), every frame's fit also starts from the
    first tracking's pose: a strike too fast for the neighbour's pose is searched for globally once, not twice,
    and the frames come out where they are."""
    from tia_drake.perception.tool_tracking import LOST, TRACKED, ToolTrack, ToolTracker

    tool = load_tool_model(MODELS_DIR / "tools" / "hammer")
    tracker = ToolTracker(tool, TrackerConfig(rotations=1))
    truth = np.stack([pose([0.0, 0.0, 30.0], [0.0, 0.0, 0.1])] * 2 +
                     [pose([50.0, -20.0, 100.0], [0.06, 0.04, 0.14])] * 2)
    T = len(truth)
    scene = cv2.GaussianBlur(np.random.default_rng(1).integers(60, 200, (480, 640, 3)).astype(np.uint8), (0, 0), 5)
    colour = np.round(255 * np.array(tool.colours[0])).astype(np.uint8)
    frames = []
    for X_TC in CAMERAS:
        view = np.repeat(scene[None], T, 0)
        for t in range(T):
            sil = render_silhouette(tracker.model, np.linalg.inv(X_TC) @ truth[t], K, (480, 640)).astype(bool)
            view[t][sil] = colour
        frames.append(view)
    X_TaskCamera = np.stack([np.stack([X_TC] * T) for X_TC in CAMERAS])
    hands = [np.zeros((T, 480, 640), bool)] * 2
    stills, unknown = [scene, scene], [np.zeros((480, 640), bool)] * 2
    searches = []
    search = tracker.initialise
    tracker.initialise = lambda *a, **k: searches.append(1) or search(*a, **k)
    first = tracker._track(frames, [K, K], X_TaskCamera, hands, stills, unknown)
    assert len(searches) >= 1  # the jump at frame 2 is out of the neighbour's reach
    searches.clear()
    hints = ToolTrack(truth, np.array([TRACKED] * T), np.ones(T))
    again = tracker._track(frames, [K, K], X_TaskCamera, hands, stills, unknown, hints=hints)
    assert not searches
    # a hint that fitted poorly in the first tracking is not taken (a golf club turned the wrong way won over
    # the neighbour's start): the jump is searched for again
    poor = ToolTrack(truth, np.array([TRACKED] * T), np.full(T, tracker.good_iou - 0.1))
    tracker._track(frames, [K, K], X_TaskCamera, hands, stills, unknown, hints=poor)
    assert len(searches) >= 1
    for track in (first, again):
        assert not (track.status == LOST).any()
        for t in range(T):
            mm, deg = pose_error(track.X_TaskTool[t], truth[t], tracker.model.symmetries)
            assert mm < 0.003 and deg < 2.0, (t, mm, deg)

