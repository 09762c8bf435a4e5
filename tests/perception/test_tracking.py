"""The tracker over whole rendered sequences: a fast swing, and a frame the hand hides the tool in."""

import cv2
import numpy as np

from tests.perception.test_tool_pose import CAMERAS, K, pose
from tia_drake import MODELS_DIR
from tia_drake.perception.segmentation import background
from tia_drake.perception.silhouette import render_silhouette
from tia_drake.perception.tool_model import load_tool_model
from tia_drake.perception.tool_tracking import LOST, ToolTracker, TrackerConfig, pose_error


def _filmed(tracker, truth, hidden_frames=()):
    """Two views of a textured scene with the tool at `truth` [T, 4, 4] in its own colour; in `hidden_frames`
    a hand-coloured blob covers it in both views (and the hand masks say so)."""
    tool = tracker.model
    T = len(truth)
    scene = cv2.GaussianBlur(np.random.default_rng(2).integers(60, 200, (480, 640, 3)).astype(np.uint8), (0, 0), 5)
    frames, hands = [], []
    for X_TC in CAMERAS:
        view, hand = np.repeat(scene[None], T, 0), np.zeros((T, 480, 640), bool)
        for t in range(T):
            sil = render_silhouette(tool, np.linalg.inv(X_TC) @ truth[t], K, (480, 640)).astype(bool)
            view[t][sil] = (150, 152, 158)
            if t in hidden_frames:
                hand[t] = cv2.dilate(sil.astype(np.uint8), np.ones((31, 31), np.uint8)) > 0
                view[t][hand[t]] = (200, 160, 130)
        frames.append(view)
        hands.append(hand)
    return frames, np.stack([np.stack([X_TC] * T) for X_TC in CAMERAS]), hands


def _strike(T: int) -> np.ndarray:
    """A hammer swung down through 100 degrees and 12 cm in T frames, most of it in the middle frames."""
    s = 0.5 - 0.5 * np.cos(np.linspace(0.0, np.pi, T))
    return np.stack([pose([10.0, -100.0 * a + 40.0, 30.0], [0.02 + 0.04 * a, -0.02, 0.22 - 0.12 * a]) for a in s])


def test_the_tracker_follows_a_rendered_tool_through_a_fast_swing():
    """Frame to frame the head moves up to 3 cm and the handle turns up to 17 degrees (a strike at 10 Hz):
    every frame is tracked within 3 mm and 2 degrees, and the global search runs no more than at the start."""
    tracker = ToolTracker(load_tool_model(MODELS_DIR / "tools" / "hammer"), TrackerConfig(rotations=200))
    truth = _strike(10)
    steps = [pose_error(a, b) for a, b in zip(truth[1:], truth[:-1])]
    assert max(s[1] for s in steps) > 15.0 and max(s[0] for s in steps) > 0.02  # fast indeed
    frames, X_TaskCamera, hands = _filmed(tracker, truth)
    track = tracker.track(frames, [K, K], X_TaskCamera, hands)
    assert not (track.status == LOST).any()
    for t in range(len(truth)):
        mm, deg = pose_error(track.X_TaskTool[t], truth[t], tracker.model.symmetries)
        assert mm < 0.003 and deg < 2.0, (t, mm, deg)
    assert track.searches <= 2, track.searches
    # the background it hands on (pipeline.filled_frames fills the hand from it) is the hand-free median's
    for view, hand, still in zip(frames, hands, track.backgrounds):
        np.testing.assert_array_equal(still, background(view, hand))


def test_the_tracker_recovers_after_a_frame_where_the_hand_hides_the_tool():
    """The hand covers the whole tool in frame 4 of a swing: that frame is lost or guessed from its
    neighbours, never fitted to nothing, and frames 5 on are found again within 3 mm and 2 degrees."""
    tracker = ToolTracker(load_tool_model(MODELS_DIR / "tools" / "hammer"), TrackerConfig(rotations=200))
    truth = _strike(9)
    frames, X_TaskCamera, hands = _filmed(tracker, truth, hidden_frames=(4,))
    track = tracker.track(frames, [K, K], X_TaskCamera, hands)
    if track.status[4] != LOST:
        assert pose_error(track.X_TaskTool[4], truth[4], tracker.model.symmetries)[0] < 0.03
    for t in [0, 1, 2, 3, 5, 6, 7, 8]:
        assert track.status[t] != LOST
        mm, deg = pose_error(track.X_TaskTool[t], truth[t], tracker.model.symmetries)
        assert mm < 0.003 and deg < 2.0, (t, mm, deg)


def test_the_share_of_a_silhouette_on_its_evidence_is_counted_where_nothing_hides_the_tool():
    """ToolTracker.on_evidence against masks drawn independently (render_silhouette): view 0's evidence is the
    whole silhouette and more, view 1's only the silhouette's left half, and a box hides part of view 1 (its
    pixels count neither way)."""
    tracker = ToolTracker(load_tool_model(MODELS_DIR / "tools" / "hammer"), TrackerConfig(rotations=10))
    X = _strike(3)[1]
    sils = [render_silhouette(tracker.model, np.linalg.inv(X_TC) @ X, K, (480, 640)).astype(bool) for X_TC in CAMERAS]
    near = [cv2.dilate(sils[0].astype(np.uint8), np.ones((9, 9), np.uint8)) > 0, sils[1].copy()]
    x_mid = int(np.median(np.nonzero(sils[1])[1]))
    near[1][:, x_mid:] = False
    hands = [np.zeros((480, 640), bool), np.zeros((480, 640), bool)]
    ys, xs = np.nonzero(sils[1])
    hands[1][: int(np.median(ys)), :] = True  # the upper half of the image hides the tool in view 1
    seen = sils[1] & ~hands[1]
    expected = (1.0 + np.count_nonzero(seen & near[1]) / np.count_nonzero(seen)) / 2
    share = tracker.on_evidence(X, hands, near, [K, K], CAMERAS)
    assert 0.55 < expected < 0.97 and abs(share - expected) < 0.03, (share, expected)
    assert tracker.on_evidence(X, hands, [np.zeros((480, 640), bool)] * 2, [K, K], CAMERAS) == 0.0


def test_a_fit_under_the_lost_iou_that_lies_on_its_evidence_is_not_searched_for():
    """A swing tracked with a lost IoU over what its first tracking's fits reach, `covered_share` 0.9: where every
    fit is said to lie on its evidence (ToolTracker.on_evidence), those under the lost IoU are not searched for
    (only frames with no start to fit from are); where none is, they are. With covered_share None (the default)
    they are searched for wherever they lie. Every run tracks every frame within 3 mm and 2 degrees."""
    truth = _strike(8)
    runs, on_evidence = {}, ToolTracker.on_evidence
    for share, lies_on in ((0.9, True), (0.9, False), (None, True)):
        tracker = ToolTracker(load_tool_model(MODELS_DIR / "tools" / "hammer"),
                              TrackerConfig(rotations=200, lost_iou=0.7, covered_share=share))
        frames, X_TaskCamera, hands = _filmed(tracker, truth)
        try:
            ToolTracker.on_evidence = lambda self, *args, **kwargs: 1.0 if lies_on else 0.0
            runs[share, lies_on] = track = tracker.track(frames, [K, K], X_TaskCamera, hands)
        finally:
            ToolTracker.on_evidence = on_evidence
        for t in range(len(truth)):
            mm, deg = pose_error(track.X_TaskTool[t], truth[t], tracker.model.symmetries)
            assert mm < 0.003 and deg < 2.0, (share, lies_on, t, mm, deg)
    searches = {k: r.searches for k, r in runs.items()}
    assert searches[0.9, True] <= searches[0.9, False] - 3, searches
    assert searches[None, True] == searches[0.9, False], searches


def test_the_tracking_on_fit_threads_is_the_tracking_one_fit_after_another():
    """A frame's fits and the search's candidate scores run on `fit_threads` threads: a swing with a hidden frame
    (searched for after it) comes out the same, pose for pose and IoU for IoU, on one, two and three threads."""
    model = load_tool_model(MODELS_DIR / "tools" / "hammer")
    truth = _strike(7)
    tracks = []
    for threads in (1, 2, 3):
        tracker = ToolTracker(model, TrackerConfig(rotations=300, fit_threads=threads))
        if threads == 1:
            frames, X_TaskCamera, hands = _filmed(tracker, truth, hidden_frames=(3,))
        tracks.append(tracker.track(frames, [K, K], X_TaskCamera, hands))
    assert tracks[0].searches >= 1  # the search ran, its scores in parts on several threads
    for track in tracks[1:]:
        np.testing.assert_array_equal(track.X_TaskTool, tracks[0].X_TaskTool)
        np.testing.assert_array_equal(track.iou, tracks[0].iou)
        np.testing.assert_array_equal(track.status, tracks[0].status)


def test_a_tool_that_jumps_out_of_the_fits_reach_is_found_again_without_a_global_search():
    """A swing whose last two frames are 12 cm further along (the tool turned 9 degrees from frame 7 to 8): the
    fit from the neighbour's pose is lost, and its start placed on the tool's evidence in both views fits it
    again (a relocation, not a search), within 3 mm and 2 degrees. With relocation off that frame needs the
    global search."""
    truth = _strike(10)
    truth[8:, 0, 3] += 0.12
    counts = {}
    for relocate in (True, False):
        tracker = ToolTracker(load_tool_model(MODELS_DIR / "tools" / "hammer"),
                              TrackerConfig(rotations=200, relocate=relocate))
        frames, X_TaskCamera, hands = _filmed(tracker, truth)
        track = tracker.track(frames, [K, K], X_TaskCamera, hands)
        assert not (track.status == LOST).any()
        for t in range(len(truth)):
            mm, deg = pose_error(track.X_TaskTool[t], truth[t], tracker.model.symmetries)
            assert mm < 0.003 and deg < 2.0, (relocate, t, mm, deg)
        counts[relocate] = (track.searches, track.relocations)
    assert counts[True][1] >= 1 and counts[False][1] == 0, counts
    assert counts[True][0] < counts[False][0], counts


def test_a_frame_lost_after_a_searched_one_is_searched_again_not_relocated():
    """The jump of the test above, with frame 7 taken as the global search's (status INITIALISED): relocated from
    a search's pose, a fit keeps whatever turn the search took (flip_bun seed 1: a pan turned over, then 31 frames
    so), so frame 8 is searched instead, and found within 3 mm and 2 degrees."""
    from tia_drake.perception.tracking_pass import INITIALISED, TrackingPass

    truth = _strike(10)
    truth[8:, 0, 3] += 0.12
    accept = TrackingPass.accept

    def searched_at_7(self, t, X, iou, how, step):
        accept(self, t, X, iou, INITIALISED if t == 7 else how, step)

    counts = {}
    for searched in (False, True):
        tracker = ToolTracker(load_tool_model(MODELS_DIR / "tools" / "hammer"), TrackerConfig(rotations=200))
        frames, X_TaskCamera, hands = _filmed(tracker, truth)
        try:
            if searched:
                TrackingPass.accept = searched_at_7
            track = tracker.track(frames, [K, K], X_TaskCamera, hands)
        finally:
            TrackingPass.accept = accept
        mm, deg = pose_error(track.X_TaskTool[8], truth[8], tracker.model.symmetries)
        assert mm < 0.003 and deg < 2.0, (searched, mm, deg)
        counts[searched] = (track.searches, track.relocations)
    assert counts[False][1] >= 1 and counts[True][1] == counts[False][1] - 1, counts
    assert counts[True][0] == counts[False][0] + 1, counts


def test_a_frames_starts_are_its_neighbours_pose_and_the_constant_velocity_prediction():
    """TrackingPass.starts: from frame 2 forward, frame 1's pose and frame 1 moved on by the step from frame 0 to 1
    (the same step again); backward from frame 0, frame 1's pose alone; where the neighbour is lost, nothing; and only a
    neighbour that fitted to good_iou anchors a fit (trusted)."""
    from tia_drake.perception.tracking_pass import TRACKED, TrackingPass

    tracker = ToolTracker(load_tool_model(MODELS_DIR / "tools" / "hammer"), TrackerConfig(rotations=10))
    T = 4
    blank = [np.zeros((T, 8, 8, 3), np.uint8)] * 2
    tracking = TrackingPass(tracker, blank, [K, K], np.tile(np.eye(4), (2, T, 1, 1)), [np.zeros((T, 8, 8), bool)] * 2,
                            [np.zeros((8, 8, 3), np.uint8)] * 2, [np.zeros((8, 8), bool)] * 2)
    truth = _strike(T)
    for t in (0, 1):  # set as found (accept would take the symmetric pose nearest the neighbour's)
        tracking.poses[t], tracking.status[t], tracking.ious[t] = truth[t], TRACKED, 0.9 if t else 0.5
    starts = tracking.starts(2, 1)
    assert len(starts) == 2
    np.testing.assert_allclose(starts[0], truth[1])
    step = truth[1] @ np.linalg.inv(truth[0])
    np.testing.assert_allclose(starts[1], step @ truth[1], atol=1e-12)
    backward = tracking.starts(0, -1)  # frame 1 is its neighbour, and frame 2 has no pose yet
    assert len(backward) == 1 and np.array_equal(backward[0], truth[1])
    assert tracking.starts(1, -1) == [] and tracking.starts(3, 1) == []
    assert tracking.trusted(0) is None and tracking.trusted(1) is not None


def test_the_forward_sweep_repeats_no_fit_of_the_forward_pass():
    """Every frame is a sweep candidate (sweep_iou 1): the forward sweep skips the frames whose neighbours are as
    the forward pass left them, which it would fit from the same starts again. The poses are those of a tracking
    that refits them all, with fewer fits."""
    from tia_drake.perception.tracking_pass import TrackingPass

    truth = _strike(8)
    results = {}
    for skip in (True, False):
        tracker = ToolTracker(load_tool_model(MODELS_DIR / "tools" / "hammer"),
                              TrackerConfig(rotations=200, sweep_iou=1.0, rebackground_px=0))
        fits, fit = [0], tracker._fit

        def counted(*args, **kwargs):
            fits[0] += 1
            return fit(*args, **kwargs)

        tracker._fit = counted
        frames, X_TaskCamera, hands = _filmed(tracker, truth)
        original = TrackingPass.as_forward_left
        try:
            if not skip:
                TrackingPass.as_forward_left = lambda self, t: False
            track = tracker.track(frames, [K, K], X_TaskCamera, hands)
        finally:
            TrackingPass.as_forward_left = original
        results[skip] = (track.X_TaskTool, fits[0])
    np.testing.assert_array_equal(results[True][0], results[False][0])
    assert results[True][1] < results[False][1], (results[True][1], results[False][1])


def test_the_search_turns_a_basin_two_of_its_fits_share_once():
    """GlobalSearch._apart: of fits best first, one within 0.5 mm and 0.5 degrees of a better one is dropped, the
    hammer's symmetric twin of a better fit too; a fit 3 degrees off stays."""
    from scipy.spatial.transform import Rotation

    tracker = ToolTracker(load_tool_model(MODELS_DIR / "tools" / "hammer"), TrackerConfig(rotations=10))
    X = _strike(3)[1]
    twin = X @ tracker.model.symmetries[1]
    twin[:3, 3] += [0.0002, 0.0, 0.0]
    turned = X.copy()
    turned[:3, :3] = Rotation.from_rotvec(np.radians(3.0) * np.array([0.0, 0.0, 1.0])).as_matrix() @ X[:3, :3]
    kept = tracker._apart([(X, 0.9), (twin, 0.89), (turned, 0.8), (X.copy(), 0.7)])
    assert [iou for _, iou in kept] == [0.9, 0.8]


def test_a_start_fitted_twice_within_fits_remembered_is_fitted_once(monkeypatch):
    """Within ToolTracker.fits_remembered a second fit from the same start and anchor returns the first's pose
    and IoU without running the contour fit again (a relocation's fit is the search's first candidate); a new
    start runs it, and outside the block every fit runs."""
    import tia_drake.perception.tool_tracking as tool_tracking

    tracker = ToolTracker(load_tool_model(MODELS_DIR / "tools" / "hammer"), TrackerConfig(rotations=10))
    truth = _strike(3)
    _, X_TaskCamera, hands = _filmed(tracker, truth)
    masks = [render_silhouette(tracker.model, np.linalg.inv(X_TC) @ truth[0], K, (480, 640)).astype(bool)
             for X_TC in CAMERAS]
    runs = []
    real = tool_tracking.fit_contours
    monkeypatch.setattr(tool_tracking, "fit_contours", lambda *a, **k: runs.append(1) or real(*a, **k))
    args = ([None, None], [h[0] for h in hands], masks, [K, K], list(X_TaskCamera[:, 0]))
    start, other = truth[0].copy(), truth[0].copy()
    other[0, 3] += 0.005
    with tracker.fits_remembered():
        first = tracker._fit(start, *args)
        again = tracker._fit(start.copy(), *args)
        assert len(runs) == 1 and np.array_equal(first[0], again[0]) and first[1] == again[1]
        tracker._fit(other, *args)
        assert len(runs) == 2
    tracker._fit(start, *args)
    assert len(runs) == 3
    assert pose_error(first[0], truth[0], tracker.model.symmetries)[0] < 0.003


def _half_turn_pass(decisive_after: bool, lost_between: bool = False):
    """A TrackingPass over 12 frames whose first 6 are tracked turned half round about x and the last 6 the right
    way up; a stand-in fit scores the right way up 0.85 in the last 6 (turned over 0.6: `decisive_after`, else
    0.85 too) and either way 0.8 in the first 6, where the two silhouettes agree."""
    from types import SimpleNamespace

    from tia_drake.perception.tracking_pass import TRACKED, TrackingPass

    flip = np.diag([1.0, -1.0, -1.0, 1.0])  # a half turn about the tool's x axis (its handle)
    right = np.eye(4)

    class Tracker:
        flip_symmetric, flip_tie = False, 0.03

        def _fit(self, X0, *args):
            upright = np.allclose(X0[:3, :3], right[:3, :3])
            if frame[0] < 6:
                return X0, 0.8
            return X0, 0.85 if upright or not decisive_after else 0.6

    frame = [0]
    tracking = TrackingPass.__new__(TrackingPass)
    tracking.tracker = Tracker()
    tracking.tracker.flip = flip
    tracking.poses = np.stack([flip] * 6 + [right] * 6)
    tracking.status = np.full(12, TRACKED)
    tracking.ious = np.array([0.8] * 6 + [0.85] * 6)
    if lost_between:
        tracking.status[6] = LOST
    tracking.Ks, tracking.X_TaskCamera = [K, K], np.zeros((2, 12, 4, 4))

    def observe(t, step, around=()):
        frame[0] = t
        return SimpleNamespace(contrasts=None, hands=None, near=None, others=None)

    tracking.observe = observe
    return tracking, right, flip


def test_a_run_that_cannot_tell_a_half_turn_takes_the_turn_of_the_run_that_can():
    """A spoon at rest in the hand fits bowl up and bowl down alike; the push that follows tells them apart. A
    half turn between two frames cannot be the tool's motion, so the tied run is turned to agree."""
    tracking, right, flip = _half_turn_pass(decisive_after=True)
    assert tracking.runs() == [(0, 6), (6, 12)]
    tracking.half_turn_runs()
    assert all(np.allclose(X, right) for X in tracking.poses)
    for decisive_after, lost_between in ((False, False), (True, True)):  # nothing tells them apart; no jump seen
        tracking, right, flip = _half_turn_pass(decisive_after, lost_between)
        tracking.half_turn_runs()
        assert all(np.allclose(X, flip) for X in tracking.poses[:6])
