"""The tool's 6-D pose in every frame: X_TaskTool from two views, the tool model and the hand masks.

The tool's evidence in a view is what changed against the view's background (the median of the frames where
neither the hand nor the tool's colours the scene lacks cover a pixel) and is not the hand; what changed but
cannot be the tool (a bottle on a hook), and where the tool's own colours cover a pixel nine frames in ten
(its background unknown), hide it as the hand does, except for the pixels there that show one of the tool's
own colours (evidence.observed). A frame with no pose to go by is
initialised globally, with no hint: the tool's 3-D position from the two views (triangulated SIFT matches on
the tool, else the centres of the changed regions that hold tool colours), rotations about the triangulated
long axis and about the direction to the hand (then a seeded random set; where the last frame has a pose, its
rotation and its turns too) scored by the two-view silhouette IoU, the best few refined by the contour fit;
the best three's turns by 5 to 45 degrees about three axes (a basin two of them share, once) scored the same
way and the best of those refit.
Every fit pulls the tool's grip into the hand where a view shows it outside (a pan's handle, thin, leaves its
outline weak: a pan spun about its rim's axis fits nearly as well). Where the fit and its half turn about the
handle score alike (a spoon bowl up or down), the one with the hand on the side the tool model says a person
holds it from. Later frames start from the last pose and a constant-velocity prediction (`prior_pairs` > 0 pulls
each such fit back to its start, so what the outline cannot tell keeps the neighbour's value), look only near it,
and search afresh where the fit is lost (global_search.py; with `relocate`, first those starts placed on the
tool's evidence in both views, taken where one fits to `relocate_iou`); a backward and a second forward sweep
refit fair frames from a neighbour that
fitted better. A frame still without a good fit is flagged lost,
never guessed. The camera poses come in per frame (X_TaskCamera), so X_TaskTool = X_TaskCamera · X_CameraTool
holds even for a moving camera.
"""
from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, replace

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from tia_drake.perception.contour_fit import (
    SilhouetteView,
    fit_contours,
    nearest_maps,
    nearest_occluder_pixel,
    silhouette_share,
)
from tia_drake.perception.evidence import CHANGED_LEVELS, ToolEvidence
from tia_drake.perception.global_search import GlobalSearch
from tia_drake.perception.image_kernels import channel_difference
from tia_drake.perception.poses import pose_error
from tia_drake.perception.segmentation import background, lookup, seldom_free, unchanged_by
from tia_drake.perception.silhouette import MeshModel, drawn_box, project, render_silhouette, transform
from tia_drake.perception.stereo import FeatureStereo, StereoBackend, projection_matrix, triangulate
from tia_drake.perception.tool_model import ToolModel
from tia_drake.perception.tracking_pass import INITIALISED, LOST, TRACKED, ToolTrack, TrackingPass

__all__ = ["INITIALISED", "LOST", "TRACKED", "ToolTrack", "ToolTracker", "TrackerConfig", "pose_error"]


@dataclass(frozen=True)
class TrackerConfig:
    """The tracker's tuning: what a fit must score, how widely it looks, how hard the global search tries."""

    rotations: int = 1500  # seeded random rotations of the global search, for a view where no axis is seen
    roi_px: int = 24  # a fit looks this far round its start's silhouette
    window_px: int = 48  # the evidence is worked out this far round that, where a start is known
    lost_iou: float = 0.55  # a fit under this is lost: the global search runs
    good_iou: float = 0.7  # a fit this good anchors its neighbour and ends the global search early
    enough_iou: float = 1.0  # a frame's first start that fits this well is taken without trying the others
    sweep_iou: float = 0.8  # the sweeps refit frames under this from their neighbours ...
    sweep_gain: float = 0.0  # ... that fitted better by this much (-inf: from any neighbour)
    seed: int = 0
    flip_tie: float = 0.03  # IoUs this close cannot tell a half turn about the handle
    grip_decisive_m: float = 0.04  # the hand says which half turn by this much or more ...
    decisive_tie: float = 0.07  # ... unless the other fits better by this
    hop_deg: float = 45.0  # the global search's winners turned up to this far ...
    hop_step_deg: float = 5.0  # ... in these steps about three axes
    hop_refits: int = 3  # of the turns, this many refit
    search_keep: int = 5  # the global search refines this many of its best-placed candidates ...
    hop_top: int = 3  # ... and turns this many of the refined
    prior_pairs: float = 0.5  # the pull of a fit back to its neighbour's pose, as that many outline pairs
    rebackground_px: int = 200  # 0: one background; else tracked again where it moved this many pixels
    hint_alone: bool = False  # tracked again, a frame that fitted well starts from its own pose only
    fit_iterations: int = 12  # point-to-point pairings of a fit before its point-to-line ones
    gauss_newton_steps: int = 3  # a fit's steps per pairing of outline and contour
    contour_spacing_m: float = 0.001  # a fit pairs one model contour point this far apart along each rim edge
    settle_rad: float = 2e-4  # a fit's phase ends where a pairing's steps turn the tool less than this ...
    settle_m: float = 2e-5  # ... and move it less than this
    coarse_rad: float = 0.0  # the point-to-point phase ends (at its least reach) on a round under this ...
    coarse_m: float = 0.0  # ... and this
    coarse_stride: int = 1  # the point-to-point phase pairs every such outline pixel (contour points as sparse)
    rim_stale_px: float = 0.0  # a fit draws the silhouette's outline again once its vertices moved this far
    relocate: bool = True  # a lost fit is first tried from its starts moved onto the tool's seen centre ...
    relocate_iou: float = 0.8  # ... and taken without a global search where one fits this well
    first_sweeps: bool = True  # False: a first tracking that a second follows is not swept (the second is)
    fit_threads: int = 2  # a frame's independent fits run on this many threads (the fit kernel releases the GIL)
    # a fit under lost_iou whose silhouettes lie on evidence by this share (the views' mean) is not searched for
    # (a shadow beside a strike lowers a right fit's IoU); None: off, as a wrong fit can lie on evidence as much
    covered_share: float | None = None


class ToolTracker(GlobalSearch):
    """The tool's pose in every frame of an episode (the module docstring); the global search is GlobalSearch's."""

    def __init__(self, tool: ToolModel, config: TrackerConfig = TrackerConfig(), stereo: StereoBackend | None = None):
        self.config = c = config
        self.model = MeshModel.from_trimesh(tool.mesh)
        self.held, self.flip_tie = tool.held, c.flip_tie
        self.grip_decisive_m, self.decisive_tie = c.grip_decisive_m, c.decisive_tie
        self.flip = _turn(self.model.long_axis, self.model.centroid)
        axes = np.linalg.svd(np.eye(3) - np.outer(self.model.long_axis, self.model.long_axis))[0][:, :2]
        steps = np.arange(c.hop_step_deg, c.hop_deg + 1e-9, c.hop_step_deg)
        self.hops = [_turn(a, self.model.centroid, np.radians(s * d))
                     for d in steps for a in (self.model.long_axis, *axes.T) for s in (-1, 1)]
        self.hop_refits = c.hop_refits
        self.turns = [Rotation.from_rotvec(np.radians(d) * a).as_matrix()
                      for a in (self.model.long_axis, *axes.T) for d in (-90, -30, 30, 90, 180)]
        self.flip_symmetric = any(pose_error(S, self.flip)[1] < 5.0 for S in self.model.symmetries)
        if self.flip_symmetric:
            self.held = None  # the half turn is a symmetry: both poses look and score the same
        self.evidence = ToolEvidence(tool.colours, tool.colours_complete)
        self.stereo = stereo or FeatureStereo()
        self.rotations = Rotation.random(c.rotations, random_state=c.seed).as_matrix()
        self.roi = np.ones((2 * c.roi_px + 1,) * 2, np.uint8)
        self.lost_iou, self.good_iou, self.sweep_iou = c.lost_iou, c.good_iou, c.sweep_iou
        self.prior_pairs, self.fit_iterations = c.prior_pairs, c.fit_iterations
        self.settle, self.coarse = (c.settle_rad, c.settle_m), (c.coarse_rad, c.coarse_m)
        self.rebackground_px = c.rebackground_px
        self._nearest = None  # (hand masks, their nearest-hand-pixel maps) of the frame last fitted
        self._hidden = None  # (hand and other masks, what hides the tool per view, stacked) of the frame last fitted
        self._remembered = None  # while fits_remembered: {(start, anchor): (X, IoU)} of this frame's evidence
        self._pool = None  # (process id, the fit threads), made where first needed in that process

    # -- evidence and fits ----------------------------------------------------------------
    def _silhouettes(self, X_TaskTool, Ks, X_TaskCameras, shape, scale=1.0, supersample=4):
        out = []
        for K, X_TC in zip(Ks, X_TaskCameras):
            Ks_ = np.diag([scale, scale, 1.0]) @ K
            out.append(render_silhouette(self.model, np.linalg.inv(X_TC) @ X_TaskTool, Ks_, shape,
                                         supersample).astype(bool))
        return out

    def _reach_box(self, X_TaskTool, K, X_TaskCamera, shape) -> tuple[np.ndarray, tuple] | None:
        """(bool [y1 - y0, x1 - x0], (x0, y0, x1, y1)): the pixels within roi_px (a square) of the tool's silhouette
        at X_TaskTool, in the silhouette's box grown by that much (nothing outside it is reached); None where the
        silhouette is outside the image."""
        drawn = drawn_box(self.model, np.linalg.inv(X_TaskCamera) @ X_TaskTool, K, shape)
        if drawn is None:
            return None
        box, x0, y0 = drawn
        r, (h, w) = self.config.roi_px, shape
        top, left = max(y0 - r, 0), max(x0 - r, 0)
        bottom, right = min(y0 + box.shape[0] + r, h), min(x0 + box.shape[1] + r, w)
        grown = np.zeros((bottom - top, right - left), np.uint8)
        grown[y0 - top:y0 - top + box.shape[0], x0 - left:x0 - left + box.shape[1]] = box
        return cv2.dilate(grown, self.roi) > 0, (left, top, right, bottom)

    def _better_neighbour(self, ious, status, t, step) -> bool:
        """Whether frame t's neighbour before it in a sweep (t - step) fitted better than t by `sweep_gain`."""
        n = t - step
        return 0 <= n < len(ious) and status[n] != LOST and ious[n] > ious[t] + self.config.sweep_gain

    def _windows(self, poses, Ks, X_TaskCameras, shape) -> list[tuple[int, int, int, int]]:
        """Per view (x0, y0, x1, y1): the box about the projections of the tool at `poses`, grown by the fit's
        reach and `window_px`; the whole image where no pose is given."""
        h, w = shape
        if not len(poses):
            return [(0, 0, w, h)] * len(Ks)
        grow = self.config.roi_px + self.config.window_px
        out = []
        for K, X_TC in zip(Ks, X_TaskCameras):
            uv = np.concatenate([project(K, transform(np.linalg.inv(X_TC) @ X, self.model.vertices)) for X in poses])
            x0, y0 = np.clip(np.floor(uv.min(axis=0)).astype(int) - grow, 0, [w, h])
            x1, y1 = np.clip(np.ceil(uv.max(axis=0)).astype(int) + grow + 1, 0, [w, h])
            out.append((int(x0), int(y0), int(max(x1, x0)), int(max(y1, y0))))
        return out

    @contextmanager
    def fits_remembered(self):
        """Within it, a fit from a start already fitted is not run again: the caller fits one frame's evidence
        throughout (a relocation's fits are the search's first candidates again)."""
        self._remembered = {}
        try:
            yield
        finally:
            self._remembered = None

    def _fit(self, X0, contrasts, hands, colours, Ks, X_TaskCameras, others=None, anchor=None):
        if self._remembered is None:
            return self._fit_now(X0, contrasts, hands, colours, Ks, X_TaskCameras, others, anchor)
        key = (np.asarray(X0, float).tobytes(), None if anchor is None else np.asarray(anchor, float).tobytes())
        if key not in self._remembered:
            self._remembered[key] = self._fit_now(X0, contrasts, hands, colours, Ks, X_TaskCameras, others, anchor)
        return self._remembered[key]

    def fit_all(self, starts, contrasts, hands, colours, Ks, X_TaskCameras, others=None, anchors=None) -> list:
        """[(X, IoU)]: _fit from each of `starts` (with its anchor of `anchors`), as fitting them one after another
        gives, on `fit_threads` threads: an episode that a worker has to itself (the last of a `tia process`) then
        uses the idle core too."""
        anchors = [None] * len(starts) if anchors is None else anchors
        jobs = [(X0, contrasts, hands, colours, Ks, X_TaskCameras, others, anchor)
                for X0, anchor in zip(starts, anchors)]
        return self.on_threads(lambda job: self._fit(*job), jobs)

    def threads_for(self, parts: int) -> int:
        """How many of the fit threads `parts` pieces of work can keep busy (at least 1)."""
        return max(1, min(parts, self.config.fit_threads))

    def on_threads(self, work, items: list) -> list:
        """[work(item) for item in items], on the fit threads where there are several items and threads."""
        if len(items) < 2 or self.config.fit_threads < 2:
            return [work(item) for item in items]
        if self._pool is None or self._pool[0] != os.getpid():  # a forked copy of a tracker makes its own threads
            self._pool = (os.getpid(), ThreadPoolExecutor(self.config.fit_threads, thread_name_prefix="tool-fit"))
        return list(self._pool[1].map(work, items))

    def _fit_now(self, X0, contrasts, hands, colours, Ks, X_TaskCameras, others=None, anchor=None):
        """Contour fit from X0 to the masks `colours`, looking only near X0's silhouette; `contrasts`, per
        view the image's difference from its background (or None), places the outline within its pixels;
        `others`, per view what else hides the tool (ToolEvidence.not_the_tool), an occluder as the hand is except for
        the grip. `anchor`, the neighbour's pose: the fit is pulled back to it as `prior_pairs` outline pairs
        in its point-to-line steps (contour_fit): where the outline says little (a hook's roll, its bend behind
        the bottle) the pose keeps the neighbour's. Not to a constant-velocity start: its extrapolation of
        what the outline cannot see is noise doubled. Returns (X, mean IoU)."""
        views = []
        hidden, occluders = self._occluders(hands, others)
        shape = hands[0].shape
        for K, X_TC, colour, occluder, contrast in zip(Ks, X_TaskCameras, colours, hidden, contrasts):
            mask, box = np.zeros(shape, bool), (0, 0, 0, 0)
            reached = self._reach_box(X0, K, X_TC, shape)
            if reached is not None:  # the colours cut to the reach in its box only
                roi, box = reached
                cut = (slice(box[1], box[3]), slice(box[0], box[2]))
                mask[cut] = colour[cut] & roi
            views.append(SilhouetteView(K, X_TC, mask, occluder, contrast, box))
        c = self.config
        options = dict(settle=self.settle, coarse=self.coarse, coarse_stride=c.coarse_stride,
                       steps=c.gauss_newton_steps, spacing=c.contour_spacing_m, anchor=anchor,
                       rim_stale_px=c.rim_stale_px, occluders=occluders,
                       prior_pairs=0.0 if anchor is None else self.prior_pairs)
        if self.held is not None:
            # the hand's nearest-pixel map, once per hand mask (a frame's fits all share it)
            if self._nearest is None or any(a is not b for a, b in zip(self._nearest[0], hands)):
                self._nearest = (list(hands), nearest_maps([nearest_occluder_pixel(SilhouetteView(K, X_TC, h, h))
                                                            for K, X_TC, h in zip(Ks, X_TaskCameras, hands)],
                                                           hands[0].shape))
            options.update(grip=self.held[0], nearest=self._nearest[1])
        return _as_pair(fit_contours(self.model, views, X0, self.fit_iterations, **options))

    def on_evidence(self, X_TaskTool, hands, near, Ks, X_TaskCameras, others=None) -> float:
        """The share of pose X's silhouettes, where nothing hides the tool, that lies on the evidence `near`
        (the mean of the views; contour_fit.silhouette_share)."""
        hidden, _ = self._occluders(hands, others)
        return float(np.mean([silhouette_share(self.model, X_TaskTool, SilhouetteView(K, X_TC, evidence, occluder))
                              for K, X_TC, evidence, occluder in zip(Ks, X_TaskCameras, near, hidden)]))

    def _occluders(self, hands, others) -> tuple[list, np.ndarray]:
        """Per view what hides the tool (the hand, and `others` where given) and those masks stacked [V, H, W], kept
        while the same masks come in (a frame's fits all share them)."""
        key = [*hands, *(others or ())]
        if self._hidden is None or len(self._hidden[0]) != len(key) or any(a is not b for a, b in
                                                                          zip(self._hidden[0], key)):
            hidden = list(hands) if others is None else [h | o for h, o in zip(hands, others)]
            self._hidden = (key, hidden, np.stack([m.astype(bool) for m in hidden]))
        return self._hidden[1], self._hidden[2]

    # -- global initialisation ----------------------------------------------------------------
    def half_turn_choice(self, fit, other, hands, Ks, X_TaskCameras):
        """Of two fits (pose, IoU) a half turn apart about the handle, the better one; where their IoUs are
        within `flip_tie`, the one that puts the hand on the side a person holds the tool from. Where the hand
        says so by `grip_decisive_m` or more, its side wins unless the other fits better by `decisive_tie`:
        food in a spoon's bowl, or the pot's rim over it, can favour the bowl turned over by 0.05 IoU."""
        agree = [self.grip_agreement(f[0], hands, Ks, X_TaskCameras) for f in (fit, other)]
        tie = self.decisive_tie if abs(agree[1] - agree[0]) >= self.grip_decisive_m else self.flip_tie
        if abs(other[1] - fit[1]) > tie:
            return max(fit, other, key=lambda f: f[1])
        return other if agree[1] > agree[0] else fit

    def unheld_half_turn(self, fit, other, previous: np.ndarray | None):
        """Of two fits (pose, IoU) a half turn apart about the long axis of a tool with no grip to go by
        (a scan in its own frame), the better one; within `flip_tie`, the one nearer the `previous` frame's
        pose where there is one (a scanned hammer's head turned over about its handle fits only a little worse,
        and once taken it is tracked that way)."""
        if abs(other[1] - fit[1]) > self.flip_tie or previous is None:
            return max(fit, other, key=lambda f: f[1])
        return min(fit, other, key=lambda f: pose_error(f[0], previous)[1])

    def against_hand(self, X_TaskTool, hands, Ks, X_TaskCameras) -> bool:
        """Whether pose X's half turn about the handle puts the hand on the side a person holds the tool from
        by `grip_decisive_m` more than X does (False for a tool whose half turn is a symmetry)."""
        if self.held is None:
            return False
        agree = [self.grip_agreement(X, hands, Ks, X_TaskCameras) for X in (X_TaskTool, X_TaskTool @ self.flip)]
        return agree[1] - agree[0] >= self.grip_decisive_m

    def grip_agreement(self, X_TaskTool, hands, Ks, X_TaskCameras) -> float:
        """Metres by which pose X puts the hand on the side of the tool a person holds it from (the model's
        `held` direction from the grip's end): the hand is where the two views' hand-mask centroids
        triangulate to (0 when a view has no hand or they do not meet within 30 px)."""
        centres = []
        for hand in hands:
            m = cv2.moments(hand.astype(np.uint8), binaryImage=True)
            if m["m00"] < 50:
                return 0.0
            centres.append([[m["m10"] / m["m00"], m["m01"] / m["m00"]]])
        P = [projection_matrix(K, X_TC) for K, X_TC in zip(Ks, X_TaskCameras)]
        p, error = triangulate(P[0], P[1], centres[0], centres[1])
        if error[0] > 30.0:
            return 0.0
        grip, side = self.held
        p_Tool = transform(np.linalg.inv(X_TaskTool), p)[0]
        return float(np.dot(p_Tool - grip, side))

    def equivalent(self, X: np.ndarray, previous: np.ndarray | None) -> np.ndarray:
        """Of the poses a symmetric tool looks the same in, the one nearest `previous` (continuity); with
        no previous pose the one whose tool z axis points lowest in the task frame (a hammer's face down)."""
        options = [X @ S for S in self.model.symmetries]
        if previous is None:
            return min(options, key=lambda Y: Y[2, 2])
        return min(options, key=lambda Y: np.linalg.norm(Y[:3, :3] - previous[:3, :3]))

    # -- the whole episode ------------------------------------------------------------------------
    def track(self, frames: list[np.ndarray], Ks: list[np.ndarray], X_TaskCamera: np.ndarray,
              hand_masks: list[np.ndarray], progress=None) -> ToolTrack:
        """`frames`: per view [T, H, W, 3]; X_TaskCamera [V, T, 4, 4] (nan where the board was unseen);
        hand_masks: per view [T, H, W] bool. A forward pass, then a backward and a second forward sweep
        that refit each poor frame from its neighbour's pose (a first frame found late, a fast swing).
        Then the background again, without the pixels the tracked tool covered: where the tool rested
        for most of the video (a scanned hammer held up, its greys the scene's) the median took it in, and
        a ghost of it was in the evidence; where that background differs, the episode is tracked again,
        each frame from its first tracking's pose too (where `first_sweeps` is off, only the second tracking
        is swept)."""
        # a pixel's background is its median over the frames where neither the hand nor any of the tool's
        # colours that the scene lacks covers it: a tool held still for most of the video (a pan before and
        # after the flip, a scanned hammer's blue handle) is not taken for background; where that leaves
        # under a tenth of the frames, over those without the hand; then over all
        # (the views' medians side by side on the fit threads: the median kernel releases the GIL)
        plain = self.on_threads(lambda fm: background(*fm), list(zip(frames, hand_masks)))
        table = self.evidence.distinct_table(plain)
        coloured = [None if table is None else np.stack([lookup(table, im) for im in f]) for f in frames]
        stills = self.on_threads(lambda view: _still(*view), list(zip(frames, hand_masks, coloured, plain)))
        unknown = self.evidence.unknown_background(frames, hand_masks, plain)
        own = self.evidence.own_table(plain)
        first = TrackingPass(self, frames, Ks, X_TaskCamera, hand_masks, stills, unknown, own)
        first.forward(progress)
        if not self.rebackground_px or self.config.first_sweeps:
            first.sweeps()
        track = replace(first.result(), backgrounds=plain)
        if not self.rebackground_px:
            return track
        covered = self.covered(track, Ks, X_TaskCamera, hand_masks[0].shape[1:])
        again = self.on_threads(lambda view: _still_again(*view),
                                list(zip(frames, hand_masks, covered, coloured, stills)))
        if max(np.count_nonzero(channel_difference(a, s) > CHANGED_LEVELS)
               for a, s in zip(again, stills)) < self.rebackground_px:
            if not self.config.first_sweeps:  # not tracked again after all: this tracking is the one
                first.sweeps()
                track = replace(first.result(), backgrounds=plain)
            return track
        before = unknown
        unknown = [u | (cv2.dilate(seldom_free(m | k, 0.1).astype(np.uint8), np.ones((5, 5), np.uint8)) > 0)
                   for u, m, k in zip(unknown, hand_masks, covered)]
        # a frame whose evidence near its pose is as before keeps its fit (only the background moved)
        moved = [(channel_difference(a, s) > CHANGED_LEVELS) | (u != b)
                 for a, s, u, b in zip(again, stills, unknown, before)]
        again = self._track(frames, Ks, X_TaskCamera, hand_masks, again, unknown, hints=track, own=own, moved=moved)
        return ToolTrack(again.X_TaskTool, again.status, again.iou, track.searches + again.searches,
                         relocations=track.relocations + again.relocations, backgrounds=plain)

    def covered(self, track: ToolTrack, Ks, X_TaskCamera, shape, grow_px: int = 4) -> list[np.ndarray]:
        """Per view [T, H, W] bool: the tracked tool's silhouettes, grown by `grow_px` (none where lost)."""
        out = []
        kernel = np.ones((2 * grow_px + 1,) * 2, np.uint8)
        for v, K in enumerate(Ks):
            masks = np.zeros((len(track.status), *shape), bool)
            for t in np.nonzero(track.status != LOST)[0]:
                if not np.isnan(X_TaskCamera[v, t]).any():
                    sil = self._silhouettes(track.X_TaskTool[t], [K], [X_TaskCamera[v, t]], shape, supersample=2)[0]
                    masks[t] = cv2.dilate(sil.astype(np.uint8), kernel) > 0
            out.append(masks)
        return out

    def _track(self, frames, Ks, X_TaskCamera, hand_masks, stills, unknown, progress=None,
               hints: ToolTrack | None = None, own=None, moved=None) -> ToolTrack:
        """One tracking of the episode against these backgrounds: its forward pass and sweeps (TrackingPass)."""
        tracking = TrackingPass(self, frames, Ks, X_TaskCamera, hand_masks, stills, unknown, own, hints, moved)
        tracking.forward(progress)
        tracking.sweeps()
        return tracking.result()


def _still(frames, hands, coloured, plain) -> np.ndarray:
    """A view's background without the hand nor the tool's distinct colours (`coloured`, None: it has none, and
    the hand-free `plain` is it), where a tenth of the frames leave a pixel free (ToolTracker.track)."""
    if coloured is None:
        return plain
    return background(frames, hands | coloured, hands, least=0.1, known=(plain, unchanged_by(coloured, hands, True)))


def _still_again(frames, hands, covered, coloured, still) -> np.ndarray:
    """_still without the tracked tool's silhouettes (`covered`) too: the background the episode is tracked
    again against where it differs from `still` (ToolTracker.track)."""
    if coloured is None:
        return background(frames, hands | covered, hands, least=0.1, known=(still, unchanged_by(covered, hands, True)))
    return background(frames, hands | covered | coloured, hands | covered, hands, least=0.1,
                      known=(still, unchanged_by(covered, hands, False)))


def _as_pair(fit) -> tuple[np.ndarray, float]:
    return fit.X_TaskTool, fit.iou


def _turn(axis: np.ndarray, centre: np.ndarray, angle: float = np.pi) -> np.ndarray:
    """4x4: a turn by `angle` (a half turn unless told) about `axis` through `centre` (tool frame)."""
    F = np.eye(4)
    F[:3, :3] = Rotation.from_rotvec(angle * axis / np.linalg.norm(axis)).as_matrix()
    F[:3, 3] = centre - F[:3, :3] @ centre
    return F
