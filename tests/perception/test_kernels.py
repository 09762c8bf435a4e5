"""The tracker's compiled kernels against independent computations: OpenCV's polygon fill, scipy's KD-tree,
a finite-difference Jacobian, and the silhouette IoU the tracker scores with."""

from pathlib import Path

import cv2
import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from tia_drake import MODELS_DIR
from tia_drake.perception.kernels import nearest_within, normal_equations, raster_box
from tia_drake.perception.search_kernel import place_candidates
from tia_drake.perception.silhouette import DRAWN_GROW, MeshModel, project, render_silhouette, transform
from tia_drake.perception.stereo import projection_matrix
from tia_drake.perception.tool_model import load_tool_mesh

K = np.array([[520.0, 0, 320], [0, 520.0, 240], [0, 0, 1]])


def _camera(yaw_deg: float) -> np.ndarray:
    """X_TaskCamera 0.9 m from the origin, looking at it from 30 degrees above, turned `yaw_deg` about z."""
    R = Rotation.from_euler("xyz", [150.0, 0.0, yaw_deg], degrees=True).as_matrix()
    X = np.eye(4)
    X[:3, :3], X[:3, 3] = R, R @ np.array([0.0, 0.0, -0.9])
    return X


def _pose(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    X = np.eye(4)
    X[:3, :3], X[:3, 3] = Rotation.random(random_state=seed).as_matrix(), rng.normal(0.0, 0.05, 3)
    return X


def _filled(model: MeshModel, X_CameraTool: np.ndarray, n: int) -> np.ndarray:
    """The silhouette as OpenCV draws it: each front triangle filled n times finer, area-averaged, >= 128."""
    uv = project(K, transform(X_CameraTool, model.vertices))
    eye = np.linalg.inv(X_CameraTool)[:3, 3]
    front = np.einsum("ij,ij->i", model.face_normals, eye - model.face_centres) > 0
    fine = np.zeros((480 * n, 640 * n), np.uint8)
    for triangle in np.round(((uv + 0.5) * n - 0.5) * 4)[model.faces[front]].astype(np.int32):
        cv2.fillConvexPoly(fine, triangle, 255, lineType=cv2.LINE_8, shift=2)
    return cv2.resize(fine, (640, 480), interpolation=cv2.INTER_AREA) >= 128


def test_the_silhouette_raster_covers_what_opencvs_polygon_fill_covers():
    model = MeshModel.from_trimesh(load_tool_mesh(MODELS_DIR / "tools" / "hammer"))
    for seed in range(12):
        X_CameraTool = np.linalg.inv(_camera(0.0)) @ _pose(seed)
        for n in (1, 4):
            ours = render_silhouette(model, X_CameraTool, K, (480, 640), n).astype(bool)
            drawn = _filled(model, X_CameraTool, n)
            assert drawn.sum() > 200
            assert (ours & drawn).sum() / (ours | drawn).sum() > (0.95 if n == 1 else 0.98)
            assert abs(ours.sum() / drawn.sum() - 1.0) < 0.04


def test_the_supersampled_raster_counts_its_fine_grid_exactly():
    """raster_box at n x n samples a pixel (its 32- and 16-bit word counts at 4 and 2) is the raster drawn n times
    finer at one sample a pixel, each n x n block counted by numpy: covered where half its samples are."""
    model = MeshModel.from_trimesh(load_tool_mesh(MODELS_DIR / "tools" / "hammer"))
    for seed in range(6):
        X_CameraTool = np.linalg.inv(_camera(40.0 * seed)) @ _pose(seed)
        uv = project(K, transform(X_CameraTool, model.vertices))
        front = np.einsum("ij,ij->i", model.face_normals,
                          np.linalg.inv(X_CameraTool)[:3, 3] - model.face_centres) > 0
        x0, y0 = (int(v) for v in np.floor(uv.min(axis=0)) - 1)
        w, h = (int(v) for v in np.ceil(uv.max(axis=0)) + 2 - [x0, y0])
        for n in (2, 3, 4):
            fine = raster_box((uv - [x0, y0] + 0.5) * n - 0.5, model.faces, front, 0, 0, w * n, h * n, 1, DRAWN_GROW)
            expected = 2 * fine.reshape(h, n, w, n).astype(int).sum(axis=(1, 3)) >= n * n
            ours = raster_box(uv, model.faces, front, x0, y0, w, h, n, DRAWN_GROW)
            assert expected.sum() > 200
            np.testing.assert_array_equal(ours.astype(bool), expected)


def test_nearest_within_is_the_kd_trees_nearest_neighbour():
    """Points spread over a square and points along an outline (a circle, most grid cells empty), for reaches
    read as one 3 x 3 block of cells and as rings of smaller cells."""
    rng = np.random.default_rng(0)
    angle = rng.uniform(0, 2 * np.pi, 400)
    outline = np.stack([100 + 80 * np.cos(angle), 100 + 60 * np.sin(angle)], axis=1)
    for points in (rng.uniform(0, 200, (700, 2)), outline):
        queries = rng.uniform(-20, 220, (900, 2))
        tree = cKDTree(points)
        for reach in (3.0, 7.5, 20.0, 45.0):
            index, distance = nearest_within(queries, points, reach)
            d, k = tree.query(queries, distance_upper_bound=reach)
            found = np.isfinite(d)
            np.testing.assert_array_equal(index >= 0, found)
            np.testing.assert_array_equal(index[found], k[found])
            np.testing.assert_allclose(distance[found], d[found])
    assert (nearest_within(queries, points[:0], 5.0)[0] == -1).all()


def test_the_normal_equations_are_those_of_the_residuals_finite_differences():
    """H = J^T W J and g = J^T W r, with J the residuals' derivative in the pose update [rotation vector about
    the centre, translation], taken numerically here."""
    rng = np.random.default_rng(1)
    cameras = [_camera(0.0), _camera(50.0)]
    X_CameraTask = np.stack([np.linalg.inv(c) for c in cameras])
    Ks = np.stack([K, K])
    X = _pose(3)
    points = rng.normal(0.0, 0.05, (60, 3))
    view = np.repeat([0, 1], 30)
    pixels = np.array([project(K, transform(X_CameraTask[v] @ X, p[None]))[0] for v, p in zip(view, points)])
    targets = pixels + rng.normal(0.0, 2.0, pixels.shape)
    normals = rng.normal(size=(60, 2))
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    centre = transform(X, np.array([[0.01, 0.0, 0.02]]))[0]
    scale, slide = 0.7, 0.5

    def residuals(x):
        R = Rotation.from_rotvec(x[:3]).as_matrix()
        moved = (transform(X, points) - centre) @ R.T + centre + x[3:]
        uv = np.array([project(K, transform(X_CameraTask[v], p[None]))[0] for v, p in zip(view, moved)])
        d = uv - targets
        across = (normals * d).sum(1)
        along = slide * (normals[:, 0] * d[:, 1] - normals[:, 1] * d[:, 0])
        return across, along

    across, along = residuals(np.zeros(6))
    J = np.zeros((120, 6))
    for i in range(6):
        e = np.zeros(6)
        e[i] = 1e-6
        plus, minus = residuals(e), residuals(-e)
        J[:, i] = np.concatenate([(plus[0] - minus[0]), (plus[1] - minus[1])]) / 2e-6
    w = np.tile(1.0 / np.sqrt(1.0 + (across**2 + along**2) / scale**2), 2)
    r = np.concatenate([across, along])
    H, g, got = normal_equations(points, targets, normals, view, X, X_CameraTask, Ks, centre, scale, slide)
    np.testing.assert_allclose(got, across, atol=1e-9)
    np.testing.assert_allclose(H, (J * w[:, None]).T @ J, rtol=1e-4, atol=1e-3)
    np.testing.assert_allclose(g, (J * w[:, None]).T @ r, rtol=1e-4, atol=1e-3)


def _mean_iou(model, R, t, cameras, evidence, hidden, K_small, shape) -> float:
    """The two views' mean IoU of the tool's silhouettes (drawn 2x finer) at [R, t] with the evidence, hidden
    pixels left out."""
    X = np.eye(4)
    X[:3, :3], X[:3, 3] = R, t
    ious = []
    for c, e, h in zip(cameras, evidence, hidden):
        sil = render_silhouette(model, np.linalg.inv(c) @ X, K_small, shape, 2).astype(bool)
        ious.append(((sil & e) & ~h).sum() / ((sil | e) & ~h).sum())
    return float(np.mean(ious))


def test_a_placed_candidate_scores_the_iou_of_its_silhouettes_and_the_true_rotation_wins():
    model = MeshModel.from_trimesh(load_tool_mesh(MODELS_DIR / "tools" / "hammer"))
    cameras = [_camera(0.0), _camera(60.0)]
    scale, small = 0.5, (240, 320)
    Ks = np.stack([np.diag([scale, scale, 1.0]) @ K] * 2)
    X_true = _pose(5)
    evidence = np.stack([render_silhouette(model, np.linalg.inv(c) @ X_true, Ks[0], small).astype(bool)
                         for c in cameras])
    hidden = np.zeros_like(evidence)
    hidden[0, 100:120, 150:170] = True
    targets = np.array([[np.nonzero(e & ~h)[1].mean(), np.nonzero(e & ~h)[0].mean()] for e, h in zip(evidence, hidden)])
    centre = transform(X_true, model.centroid[None])[0]
    rotations = np.concatenate([Rotation.random(40, random_state=2).as_matrix(), [X_true[:3, :3]]])
    scores, translations = place_candidates(
        rotations, centre, model.centroid, model.vertices, model.faces, model.face_normals, model.face_centres,
        np.stack([np.linalg.inv(c) for c in cameras]), Ks, np.stack([projection_matrix(K, c) for c in cameras]),
        targets, evidence, hidden, scale, 2, DRAWN_GROW)
    assert np.argmax(scores) == len(rotations) - 1 and scores[-1] > 0.9
    np.testing.assert_allclose(translations[-1], X_true[:3, 3], atol=0.002)
    for i in (0, 7, 19):  # a candidate's score: the IoU of its silhouettes where it was placed, shift aside
        iou = _mean_iou(model, rotations[i], translations[i], cameras, evidence, hidden, Ks[0], small)
        assert abs(scores[i] - iou) < 0.08, (i, scores[i], iou)


def test_unplaced_candidates_score_exactly_the_iou_of_their_silhouettes_where_they_are():
    model = MeshModel.from_trimesh(load_tool_mesh(MODELS_DIR / "tools" / "hammer"))
    cameras = [_camera(0.0), _camera(60.0)]
    scale, small = 0.5, (240, 320)
    Ks = np.stack([np.diag([scale, scale, 1.0]) @ K] * 2)
    X_true = _pose(8)
    evidence = np.stack([render_silhouette(model, np.linalg.inv(c) @ X_true, Ks[0], small).astype(bool)
                         for c in cameras])
    hidden = np.zeros_like(evidence)
    hidden[1, 60:140, 100:180] = True
    centre = transform(X_true, model.centroid[None])[0]
    rotations = Rotation.from_rotvec(np.radians(np.linspace(-40, 40, 9))[:, None] * [[0.0, 0.6, 0.8]]).as_matrix()
    rotations = rotations @ X_true[:3, :3]
    scores, translations = place_candidates(
        rotations, centre, model.centroid, model.vertices, model.faces, model.face_normals, model.face_centres,
        np.stack([np.linalg.inv(c) for c in cameras]), Ks, np.stack([projection_matrix(K, c) for c in cameras]),
        np.zeros((2, 2)), evidence, hidden, scale, 2, DRAWN_GROW, False)
    for R, t, score in zip(rotations, translations, scores):
        np.testing.assert_allclose(R @ model.centroid + t, centre, atol=1e-12)
        assert score == _mean_iou(model, R, t, cameras, evidence, hidden, Ks[0], small)
    assert np.argmax(scores) == 4


def test_the_fit_kernels_rotation_vector_inverts_rodrigues_up_to_a_half_turn():
    from tia_drake.perception.fit_kernel import rotation, rotation_vector

    rng = np.random.default_rng(3)
    axes = rng.normal(size=(40, 3))
    axes /= np.linalg.norm(axes, axis=1)[:, None]
    angles = np.r_[rng.uniform(0, np.pi, 34), 1e-9, 1e-4, np.pi - 1e-6, np.pi - 1e-3, 2.0, 3.0]
    for axis, angle in zip(axes, angles):
        r = angle * axis
        R = rotation(r)
        np.testing.assert_allclose(R, Rotation.from_rotvec(r).as_matrix(), atol=1e-12)
        found = rotation_vector(R)
        if angle < np.pi - 1e-5:
            np.testing.assert_allclose(found, r, atol=1e-7)
            np.testing.assert_allclose(found, Rotation.from_matrix(R).as_rotvec(), atol=1e-7)
        else:  # near a half turn the vector's sign is arbitrary
            np.testing.assert_allclose(rotation(found), R, atol=1e-7)


def test_the_silhouette_iou_and_the_fits_reach_counted_in_the_box_are_the_whole_images():
    """silhouette_iou counts in the drawn silhouette's box and ToolTracker._reach_box dilates there only: both
    equal the whole-image computation (the silhouette drawn into the image, every pixel counted, dilated); a
    SilhouetteView whose mask is cut to its `box` gives the same IoU and outline as one without the box."""
    from tia_drake.perception.contour_fit import SilhouetteView, _outline, silhouette_iou
    from tia_drake.perception.tool_model import load_tool_model
    from tia_drake.perception.tool_tracking import ToolTracker

    tracker = ToolTracker(load_tool_model(MODELS_DIR / "tools" / "hammer"))
    model = tracker.model
    rng = np.random.default_rng(4)
    for seed in range(10):
        X_TaskCamera, X_TaskTool = _camera(30.0 * seed), _pose(seed)
        X_TaskTool[:3, 3] += rng.normal(0.0, 0.25, 3) * (seed % 3 == 0)  # some silhouettes cut by the border
        drawn = render_silhouette(model, np.linalg.inv(X_TaskCamera) @ X_TaskTool, K, (480, 640)).astype(bool)
        shifted = np.roll(drawn, (int(rng.integers(-6, 7)), int(rng.integers(-6, 7))), axis=(0, 1))
        mask = shifted & (rng.random((480, 640)) > 0.1)
        occluder = rng.random((480, 640)) > 0.97
        seen = ~occluder
        union = np.count_nonzero((drawn | mask) & seen)
        whole = np.count_nonzero(drawn & mask & seen) / union if union else 0.0
        assert silhouette_iou(model, X_TaskTool, SilhouetteView(K, X_TaskCamera, mask, occluder)) == whole
        reach = cv2.dilate(drawn.astype(np.uint8), tracker.roi) > 0
        found, reached = np.zeros_like(reach), tracker._reach_box(X_TaskTool, K, X_TaskCamera, (480, 640))
        if reached is not None:  # None: the silhouette is outside the image, and nothing is reached
            grown, (x0, y0, x1, y1) = reached
            found[y0:y1, x0:x1] = grown
        np.testing.assert_array_equal(found, reach)
        # a mask cut to a box that says so is counted and outlined there alone, to the same numbers
        cut = np.zeros_like(mask)
        cut[100:300, 150:500] = mask[100:300, 150:500]
        whole_view = SilhouetteView(K, X_TaskCamera, cut, occluder, contrast=rng.random((480, 640)))
        boxed = SilhouetteView(K, X_TaskCamera, cut, occluder, whole_view.contrast, box=(150, 100, 500, 300))
        assert silhouette_iou(model, X_TaskTool, boxed) == silhouette_iou(model, X_TaskTool, whole_view)
        for a, b in zip(_outline(boxed), _outline(whole_view)):
            np.testing.assert_array_equal(a, b)


def test_the_contour_fits_rim_is_drawn_again_only_once_the_silhouette_moved_past_its_staleness():
    """kernels.visible_contour with a kept rim: drawn the first time (vertex pixels inf), kept while the vertices
    moved under stale_px (the same points as the pose it was drawn at would give, from that rim), drawn again
    past it, and then the same points as a rim drawn afresh at that pose."""
    from tia_drake.perception.fit_kernel import rims_for
    from tia_drake.perception.kernels import visible_contour

    model = MeshModel.from_trimesh(load_tool_mesh(MODELS_DIR / "tools" / "hammer"))
    occluder = np.zeros((480, 640), bool)

    def contour(X_CameraTool, rims):
        rim, drawn_at, box, stale = rims
        return visible_contour(model.vertices, model.faces, model.edges, model.edge_faces, model.face_normals,
                               model.face_centres, X_CameraTool, K, occluder, 0.001, DRAWN_GROW, rim[0], drawn_at[0],
                               box[0], stale)

    X = np.linalg.inv(_camera(0.0)) @ _pose(3)
    kept = rims_for(1, 480, 640, len(model.vertices), 1.0)
    first, _ = contour(X, kept)
    assert len(first) > 100 and np.isfinite(kept[1]).all()
    drawn_at = kept[1].copy()
    nudged = X.copy()
    nudged[0, 3] += 0.0005  # about a third of a pixel at 0.9 m
    contour(nudged, kept)
    np.testing.assert_array_equal(kept[1], drawn_at)  # not drawn again
    moved = X.copy()
    moved[0, 3] += 0.005  # about 3 pixels
    again, _ = contour(moved, kept)
    assert not np.array_equal(kept[1], drawn_at)
    fresh, _ = contour(moved, rims_for(1, 480, 640, len(model.vertices), 1.0))
    np.testing.assert_array_equal(again, fresh)


def test_the_kernel_caches_are_dropped_together_when_any_kernel_file_changes(tmp_path):
    """perception.drop_stale_kernel_caches: a cached kernel whose callee's file changed is deleted (numba itself
    checks only the kernel's own file), kept while nothing changed; and every module of the package that caches
    numba kernels is one it watches."""
    from tia_drake import perception
    from tia_drake.perception import KERNEL_FILES, drop_stale_kernel_caches

    package = Path(perception.__file__).parent
    cached = sorted(p.name for p in package.glob("*.py") if "cache=True" in p.read_text())
    assert cached == sorted(KERNEL_FILES)
    for name in KERNEL_FILES:
        (tmp_path / name).write_text(f"# {name}\n")
    (tmp_path / "__pycache__").mkdir()
    kernel = tmp_path / "__pycache__" / "fit_kernel.icp-155.py311.1.nbc"
    kernel.write_bytes(b"compiled")
    assert drop_stale_kernel_caches(tmp_path) and not kernel.exists()  # no digest yet: dropped
    kernel.write_bytes(b"compiled")
    assert not drop_stale_kernel_caches(tmp_path) and kernel.exists()  # nothing changed: kept
    (tmp_path / "kernels.py").write_text("# kernels.py, edited\n")
    assert drop_stale_kernel_caches(tmp_path) and not kernel.exists()  # a callee's file changed: dropped
