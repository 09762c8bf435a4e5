"""Novel views on synthetic scenes with known geometry."""

import cv2
import numpy as np
import pytest

from tests.perception.test_tool_pose import look_at
from tia_drake.perception import novel_views as nv
from tia_drake.perception.task_frame import PerceptionError

K = np.array([[503.17, 0.0, 319.5], [0.0, 503.17, 239.5], [0.0, 0.0, 1.0]])

CAMERAS = [look_at([0.5, -0.45, 0.55], (0.0, 0.0, 0.05)), look_at([0.55, 0.35, 0.5], (0.0, 0.0, 0.05))]


def project(K, X_TaskCamera, p):
    p_C = (p - X_TaskCamera[:3, 3]) @ X_TaskCamera[:3, :3]
    return np.c_[K[0, 0] * p_C[:, 0] / p_C[:, 2] + K[0, 2], K[1, 1] * p_C[:, 1] / p_C[:, 2] + K[1, 2]]


def test_points_render_at_their_projections_nearest_in_front():
    p = np.array([[0.0, 0.0, 0.05], [0.05, 0.02, 0.0], [0.0, 0.0, 0.0]], np.float32)
    rgb = np.array([[255, 0, 0], [0, 255, 0], [0, 0, 255]], np.uint8)
    X = CAMERAS[0]
    # the third point lies on the ray through the first, farther: hidden behind it
    ray = p[0] - X[:3, 3]
    p[2] = X[:3, 3] + 1.2 * ray
    scene = nv.PointScene(p, rgb, np.full(3, 1e-4, np.float32))
    image, covered = nv.render(scene, K, X, (480, 640), fill=False)
    uv = np.round(project(K, X, p.astype(float))).astype(int)
    np.testing.assert_array_equal(image[uv[0, 1], uv[0, 0]], [255, 0, 0])  # the near point, not the blue one
    np.testing.assert_array_equal(image[uv[1, 1], uv[1, 0]], [0, 255, 0])
    assert covered.sum() == 2


def plane_view(X, K=K, shape=(480, 640), h=0.08, seed=3):
    """A camera's image of a randomly textured 40 cm square at height h above the task origin, grey around."""
    side, size = 512, 0.4  # texture pixels across the square
    texture = cv2.resize(np.random.default_rng(seed).integers(0, 256, (64, 64, 3), dtype=np.uint8), (side, side),
                         interpolation=cv2.INTER_LINEAR)
    corners = np.array([[-size / 2, -size / 2, h], [size / 2, -size / 2, h], [size / 2, size / 2, h],
                        [-size / 2, size / 2, h]])
    H = cv2.getPerspectiveTransform(np.float32([[0, 0], [side, 0], [side, side], [0, side]]) - 0.5,
                                    np.float32(project(K, X, corners)))
    return cv2.warpPerspective(texture, H, shape[::-1], flags=cv2.INTER_LINEAR, borderValue=(90, 90, 90))


def test_a_textured_plane_is_reconstructed_at_its_height_and_rendered_from_between():
    """Two views of a textured plane 8 cm above the table: its points come back at that height, and a view
    halfway between the cameras shows the plane's texture where the plane's own projection puts it."""
    h = 0.08
    view = plane_view
    images = [view(X) for X in CAMERAS]
    scene = nv.reconstruct(images, [K, K], CAMERAS)
    on_plane = (np.abs(scene.p_Task[:, 0]) < 0.15) & (np.abs(scene.p_Task[:, 1]) < 0.15)
    heights = scene.p_Task[on_plane, 2]
    assert np.median(np.abs(heights - h)) < 0.003, np.median(np.abs(heights - h))
    assert np.mean(np.abs(heights - h) < 0.01) > 0.8
    X = nv.interpolated_pose(CAMERAS[0], CAMERAS[1], 0.5)
    novel = nv.render_view(scene, K, X, (480, 640))  # the dataset's 128x128 view
    K_view = nv.crop_intrinsics(K, (480, 640), 128)
    truth = cv2.resize(view(X, nv.crop_intrinsics(K, (480, 640), 512), (512, 512)), (128, 128),
                       interpolation=cv2.INTER_AREA)  # drawn finer and area-averaged, as a camera integrates
    inner = np.zeros((128, 128), np.uint8)
    uv = project(K_view, X, np.array([[-0.12, -0.12, h], [0.12, -0.12, h], [0.12, 0.12, h], [-0.12, 0.12, h]]))
    cv2.fillConvexPoly(inner, np.round(uv).astype(np.int32), 1)
    error = np.abs(novel.astype(float) - truth.astype(float))[inner > 0].mean()
    assert error < 12.0, error  # measured 9.5 grey levels, of a texture whose contrast is about 70


def test_novel_camera_poses_are_where_they_say():
    target = nv.look_point(CAMERAS)
    np.testing.assert_allclose(target, [0.0, 0.0, 0.05], atol=1e-9)  # both look at it
    np.testing.assert_allclose(nv.interpolated_pose(CAMERAS[0], CAMERAS[1], 0.0), CAMERAS[0], atol=1e-9)
    np.testing.assert_allclose(nv.interpolated_pose(CAMERAS[0], CAMERAS[1], 1.0), CAMERAS[1], atol=1e-9)
    for yaw in (10.0, 20.0, 30.0):
        X = nv.orbited_pose(CAMERAS[0], target, yaw)
        assert nv.view_angle_deg(X, target, [CAMERAS[0]]) == pytest.approx(yaw, abs=1e-6)
        # still looking at the target: it projects to the image centre
        np.testing.assert_allclose(project(K, X, target[None])[0], K[:2, 2], atol=1e-6)
    rng_a, rng_b = np.random.default_rng(7), np.random.default_rng(7)
    for _ in range(5):  # seeded: the same seed, the same cameras
        (kind_a, A), (kind_b, B) = nv.sample_pose(CAMERAS, rng_a), nv.sample_pose(CAMERAS, rng_b)
        assert kind_a == kind_b and np.array_equal(A, B)


def test_render_view_matches_the_datasets_crop_and_resize():
    from tia_drake.perception.pipeline import crop_resize

    rng = np.random.default_rng(0)
    p = np.c_[rng.uniform(-0.3, 0.3, (200000, 2)), np.zeros(200000)].astype(np.float32)
    rgb = (np.c_[p[:, 0] * 300 + 128, p[:, 1] * 300 + 128, np.full(len(p), 60)]).clip(0, 255).astype(np.uint8)
    scene = nv.PointScene(p, rgb, np.full(len(p), 0.002, np.float32))
    full, _ = nv.render(scene, K, CAMERAS[0], (480, 640))
    small = nv.render_view(scene, K, CAMERAS[0], (480, 640))
    assert small.shape == (128, 128, 3)
    assert np.abs(small.astype(float) - crop_resize(full).astype(float)).mean() < 3.0


def test_empty_or_degenerate_inputs_are_clear_errors():
    empty = nv.PointScene(np.zeros((0, 3), np.float32), np.zeros((0, 3), np.uint8), np.zeros(0, np.float32))
    with pytest.raises(PerceptionError, match="empty"):
        nv.render(empty, K, CAMERAS[0], (480, 640))
    behind = nv.PointScene(np.array([[0.0, 0.0, 5.0]], np.float32), np.zeros((1, 3), np.uint8),
                           np.full(1, 1e-3, np.float32))
    with pytest.raises(PerceptionError, match="in view"):
        nv.render(behind, K, CAMERAS[0], (480, 640))
    blank = [np.full((480, 640, 3), 128, np.uint8)] * 2
    with pytest.raises(PerceptionError, match="texture"):
        nv.reconstruct(blank, [K, K], CAMERAS)
    with pytest.raises(PerceptionError, match="same place"):
        nv.reconstruct([np.zeros((480, 640, 3), np.uint8)] * 2, [K, K], [CAMERAS[0], CAMERAS[0]])
    with pytest.raises(PerceptionError, match="camera pose"):
        nv.reconstruct(blank, [K, K], [CAMERAS[0], np.full((4, 4), np.nan)])


def test_novel_steps_keep_the_real_actions_and_are_seeded():
    from pathlib import Path

    from tia_drake.perception.pipeline import EpisodePerception, filled_frames, masked_steps, novel_steps
    from tia_drake.perception.tool_tracking import TRACKED

    T = 3
    poses = np.stack([np.eye(4)] * T)
    poses[:, 0, 3] = np.arange(T) * 0.01
    X_TaskCamera = np.stack([np.stack([X] * T) for X in CAMERAS])
    hands = np.zeros((2, T, 480, 640), bool)
    frames = [np.stack([plane_view(X)] * T) for X in CAMERAS]
    result = EpisodePerception(Path("x"), X_TaskCamera, np.zeros((2, T)), hands, poses, np.full(T, TRACKED),
                               np.ones(T))
    filled = filled_frames(result, frames)
    real = list(masked_steps(result, filled))
    runs = [list(novel_steps(result, filled, [K, K], 2, np.random.default_rng(5))) for _ in range(2)]
    assert len(runs[0]) == 2  # one run of steps (0, 1), two cameras
    for (k, kind, X, first, images, tool_pose, action), again in zip(runs[0], runs[1]):
        assert first == 0 and images.shape == (2, 128, 128, 3) and kind in ("between", "around")
        np.testing.assert_array_equal(tool_pose, real[0][3])  # the same task-frame poses and actions as the real views
        np.testing.assert_array_equal(action, real[0][4])
        assert np.array_equal(images, again[4]) and np.array_equal(X, again[2])  # the same seed, the same views
        assert images.std() > 20  # the plane's texture, not a blank


def test_a_far_surface_seen_through_gaps_in_a_nearer_one_is_flagged_not_a_wide_one():
    depth = np.full((60, 80), 2.0, np.float32)  # the table
    depth[10:40, 10:40] = 1.0  # a pan, with 1-2 px gaps where the table's points won the z-buffer
    depth[20, 20], depth[25:27, 30:32] = 2.0, 2.0
    depth[50, 70] = np.inf  # an empty pixel is not a surface
    flagged = nv.seen_through(depth)
    assert flagged[20, 20] and flagged[25:27, 30:32].all()
    assert flagged.sum() == 5  # the table round the pan, wider than a gap, stays as it is


def test_holes_are_parted_by_the_image_edges_and_filled_on_their_own_rims_plane():
    """A dark textureless disc lifted 10 cm above a textureless table: without edges the disc's hole runs into
    the table's and fits no plane; parted by the image's edges it lies on its matched rim's plane."""
    X = CAMERAS[0]
    shape = (120, 160)
    Ks = nv._scaled(K, 0.25)
    table = nv._table_depth(Ks, X, shape)
    rays = nv._rays(Ks, shape) @ X[:3, :3].T
    lifted = (0.10 - X[2, 3]) / rays[..., 2]  # depth of the plane z = 0.10
    p = nv._points(lifted, Ks, X)
    disc = np.hypot(p[..., 0], p[..., 1]) < 0.06
    ring = disc & (np.hypot(p[..., 0], p[..., 1]) > 0.05) & (p[..., 1] > 0.0)  # half its rim has texture
    image = np.full(shape + (3,), 200, np.uint8)
    image[disc] = 20
    depth = np.where(ring, lifted, np.nan)  # only that half of the rim was matched
    depth[~disc & (np.arange(shape[1])[None, :] < 20)] = table[~disc & (np.arange(shape[1])[None, :] < 20)]
    filled = nv.fill_holes(depth, Ks, X, image=image)
    inner = disc & (np.hypot(p[..., 0], p[..., 1]) < 0.045)
    np.testing.assert_allclose(filled[inner], lifted[inner], rtol=1e-3)
    assert np.isnan(nv.fill_holes(depth, Ks, X)[inner]).all()  # one hole with the table's: no plane fits


def test_mesh_depth_is_the_depth_of_the_nearest_face_at_each_pixel():
    """A 10 cm cube seen face-on: every pixel of its front face at the face's depth, exactly; outside its
    projection nothing; and a second cube behind it hidden where the first covers it."""
    import trimesh

    from tia_drake.perception.silhouette import mesh_depth

    cube = trimesh.creation.box([0.1, 0.1, 0.1])
    X_CameraTool = np.eye(4)
    X_CameraTool[:3, 3] = [0.0, 0.0, 0.55]  # the front face at z = 0.5 m
    depth = mesh_depth(cube.vertices, cube.faces, X_CameraTool, K, (480, 640))
    half = 0.05 / 0.5 * K[0, 0]  # the face's half width in pixels
    du, dv = np.abs(np.arange(640) - K[0, 2])[None, :], np.abs(np.arange(480) - K[1, 2])[:, None]
    inside = (du < half - 1) & (dv < half - 1)
    np.testing.assert_allclose(depth[inside], 0.5, atol=1e-9)
    outside = (du > half + 1) | (dv > half + 1)
    assert np.isinf(depth[outside]).all()
    both = trimesh.util.concatenate([cube, cube.copy().apply_translation([0.06, 0.0, 0.3])])
    depth = mesh_depth(both.vertices, both.faces, X_CameraTool, K, (480, 640))
    np.testing.assert_allclose(depth[inside], 0.5, atol=1e-9)  # the far cube hidden behind the near one
    assert np.isclose(depth[240, int(K[0, 2] + 0.09 / 0.8 * K[0, 0])], 0.8)  # and seen past its side


def test_the_tracked_tool_gives_a_textureless_tool_its_depth():
    """A black box 12 cm over a textured table has nothing to match: the plane sweep leaves it to a hole's
    fill (on the plane of its rim, partly the table seen past it: 7 mm off). With the tool's mesh at its
    tracked pose the box's pixels come back on its surface; where the hand covers it, they do not take the
    mesh's depth."""
    import trimesh

    from tia_drake.perception.silhouette import MeshModel, render_silhouette

    box = trimesh.creation.box([0.12, 0.06, 0.03])
    X_TaskTool = np.eye(4)
    X_TaskTool[:3, 3] = [0.02, 0.0, 0.12]
    model = MeshModel.from_trimesh(box)
    images, masks = [], []
    for X in CAMERAS:
        image = plane_view(X, h=0.0)
        mask = render_silhouette(model, np.linalg.inv(X) @ X_TaskTool, K, (480, 640)).astype(bool)
        image[mask] = 12
        images.append(image)
        masks.append(mask)
    no_hand = tuple(np.zeros((480, 640), bool) for _ in CAMERAS)

    def box_error(scene):
        """Median distance (m) of view 0's points inside the box's silhouette from the box's surface."""
        small = cv2.resize(masks[0].astype(np.uint8), (320, 240), interpolation=cv2.INTER_AREA) > 0
        points = scene.p_Task[scene.view == 0][cv2.erode(small.astype(np.uint8), np.ones((3, 3))).ravel() > 0]
        off = np.abs(points - X_TaskTool[:3, 3]) - [0.06, 0.03, 0.015]  # past each half extent of the box
        outside = np.linalg.norm(np.maximum(off, 0.0), axis=1)
        return np.median(np.where(outside > 0, outside, -off.max(axis=1)))

    assert box_error(nv.reconstruct(images, [K, K], CAMERAS)) > 0.004  # measured 6.9 mm: the rim's plane
    prior = nv.ToolPrior(np.asarray(box.vertices), np.asarray(box.faces), X_TaskTool, no_hand)
    assert box_error(nv.reconstruct(images, [K, K], CAMERAS, tool=prior)) < 0.0005
    hand = tuple(np.ones((480, 640), bool) for _ in CAMERAS)  # the hand over everything: the mesh says nothing
    held = nv.ToolPrior(np.asarray(box.vertices), np.asarray(box.faces), X_TaskTool, hand)
    assert box_error(nv.reconstruct(images, [K, K], CAMERAS, tool=held)) > 0.004
    lost = nv.ToolPrior(np.asarray(box.vertices), np.asarray(box.faces), np.full((4, 4), np.nan), no_hand)
    assert box_error(nv.reconstruct(images, [K, K], CAMERAS, tool=lost)) > 0.004  # a frame lost by the tracker


def test_an_edge_pixel_with_no_filled_neighbour_stays_a_hole_even_at_the_image_border():
    """The edge pixels take their nearest filled neighbour's depth; one on the image's border whose neighbours
    are all holes has none, and must not take the erosion's border value (FLT_MAX, a point 3e38 m away)."""
    X = CAMERAS[0]
    Ks = nv._scaled(K, 0.25)
    depth = np.full((120, 160), np.nan)
    depth[50:70, 70:90] = np.random.default_rng(0).uniform(0.9, 1.0, (20, 20))  # matched, on no plane: the hole
    # round it stays a hole
    image = np.full((120, 160, 3), 200, np.uint8)
    image[:, :1] = 20  # an edge along the left border (Canny marks column 0), far from the patch
    image[47:73, 67:93][np.pad(np.zeros((20, 20), bool), 3, constant_values=True)] = 20  # one round the patch
    filled = nv.fill_holes(depth, Ks, X, image=image)
    finite = np.isfinite(filled)
    assert np.all(filled[finite] <= 1.0 + 1e-6) and np.all(filled[finite] > 0.0)
    assert np.isnan(filled[:, 0]).all()  # the border's edge pixels had no filled neighbour
    edges = nv.edge_map(image) & np.isnan(depth)
    beside = edges & (cv2.dilate(np.isfinite(depth).astype(np.uint8), np.ones((3, 3), np.uint8)) > 0)
    assert beside.sum() > 20 and np.isfinite(filled[beside]).all()  # edge pixels beside the patch took its depths
