"""One tracking of an episode against one set of backgrounds: the forward pass and the sweeps (tool_tracking.py).

A TrackingPass holds the episode's per-frame poses, statuses and IoUs; `forward` fits every frame from its
neighbour (relocating, then searching, where the fit is lost), `sweeps` refit poor frames from a neighbour that
came out better, and `result` is the ToolTrack. The tracker (ToolTracker) supplies the fits, the evidence and
the global search.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from tia_drake.perception.image_kernels import channel_difference
from tia_drake.perception.poses import pose_error, smooth

TRACKED, INITIALISED, LOST = 0, 1, 2


@dataclass(frozen=True)
class ToolTrack:
    X_TaskTool: np.ndarray  # [T, 4, 4], nan where lost
    status: np.ndarray  # [T] TRACKED, INITIALISED (global search) or LOST
    iou: np.ndarray  # [T] mean two-view silhouette IoU of the fit
    searches: int = 0  # global searches made (a tracking again counts its own too)
    fitted: np.ndarray | None = None  # [T, 4, 4] the fits before smoothing
    relocations: int = 0  # lost fits found again from their starts placed on the tool (GlobalSearch.relocate)
    backgrounds: list | None = None  # per view [H, W, 3] the median without the hand that the evidence began from


@dataclass
class Observation:
    """A frame's images and hand masks, and the evidence its fits use (tool_tracking.ToolTracker._fit): the evidence
    near a pose, the contrasts, and what hides the tool but the hand."""
    images: list
    hands: list
    near: list
    contrasts: list
    others: list


class TrackingPass:
    """One tracking of the episode (ToolTracker.track). `hints`, an earlier tracking's poses: each frame's fit
    starts from its hint too (alone where `hint_alone` and it fitted well), so a global search is made only where
    none of the starts fits well. Only hints that fitted well (iou >= good_iou) are taken: a poor one (a golf club
    turned the wrong way in the first tracking) could win over the neighbour's start. `moved`, per view [H, W]
    bool where the backgrounds differ from the hints' tracking: a well-fitted hint with nothing moved near it
    stands as it is."""

    def __init__(self, tracker, frames, Ks, X_TaskCamera, hand_masks, stills, unknown, own=None,
                 hints: ToolTrack | None = None, moved=None):
        self.tracker, self.config = tracker, tracker.config
        self.frames, self.Ks, self.X_TaskCamera, self.hand_masks = frames, Ks, X_TaskCamera, hand_masks
        self.stills, self.unknown, self.own, self.hints, self.moved = stills, unknown, own, hints, moved
        T = len(frames[0])
        self.poses = np.full((T, 4, 4), np.nan)
        self.status = np.full(T, LOST)
        self.ious = np.zeros(T)
        self.searches = self.relocations = 0
        self.seen = [t for t in range(T) if not np.isnan(X_TaskCamera[:, t]).any()]
        self.from_neighbour = np.zeros(T, bool)  # the forward pass fitted the frame from its neighbour's starts
        self.forward_state = None  # (poses, statuses, IoUs) as the forward pass left them

    # -- per frame ------------------------------------------------------------------------------------------
    def cameras(self, t) -> list[np.ndarray]:
        return list(self.X_TaskCamera[:, t])

    def observe(self, t, step, around=()) -> Observation:
        """Frame t's observation, worked out only in the window about the poses `around` where given (outside
        it, no evidence), else in the whole image; what cannot be the tool by the neighbour's (t - step) pose
        is out of the evidence and hides the tool (the unknown background and foreign colours do too)."""
        tr = self.tracker
        images, hands = [f[t] for f in self.frames], [m[t] for m in self.hand_masks]
        cams, shape = self.cameras(t), images[0].shape[:2]
        boxes = tr._windows(around, self.Ks, cams, shape)
        cut = [(slice(b[1], b[3]), slice(b[0], b[2])) for b in boxes]
        contrasts = [channel_difference(im[c], st[c]).astype(np.float32) for im, st, c in zip(images, self.stills, cut)]
        near, contrasts, others = tr.evidence.observed([im[c] for im, c in zip(images, cut)],
                                                       [h[c] for h, c in zip(hands, cut)], contrasts,
                                                       [u[c] for u, c in zip(self.unknown, cut)], self.own)
        if self.fitted(t - step):
            sils = tr._silhouettes(self.poses[t - step], self.Ks, cams, shape)
            big = tr.evidence.not_the_tool([im[c] for im, c in zip(images, cut)], near,
                                           [sil[c] for sil, c in zip(sils, cut)])
            near = [n & ~b for n, b in zip(near, big)]
            others = [o | b for o, b in zip(others, big)]
        return Observation(images, hands, *(pasted(parts, cut, shape) for parts in (near, contrasts, others)))

    def fitted(self, t) -> bool:
        """Whether frame t is in the episode and has a pose."""
        return 0 <= t < len(self.status) and self.status[t] != LOST

    def starts(self, t, step) -> list[np.ndarray]:
        """The neighbour's pose, and a constant-velocity prediction from the two before it."""
        out = []
        if self.fitted(t - step):
            out.append(self.poses[t - step])
            if self.fitted(t - 2 * step):
                out.append(self.poses[t - step] @ np.linalg.inv(self.poses[t - 2 * step]) @ self.poses[t - step])
        return out

    def trusted(self, t) -> np.ndarray | None:
        """Frame t's pose as the anchor of its neighbour's fit, where it fitted well: anchored to a poor fit
        (a golf club's first frames) the neighbours keep its wrong turn."""
        return self.poses[t] if 0 <= t < len(self.ious) and self.ious[t] >= self.tracker.good_iou else None

    def accept(self, t, X, iou, how, step) -> None:
        neighbour = self.poses[t - step] if self.fitted(t - step) else None
        self.poses[t], self.status[t], self.ious[t] = self.tracker.equivalent(X, neighbour), how, iou

    def hinted(self, t) -> bool:
        """Whether frame t has a hint that fitted well."""
        h = self.hints
        return h is not None and h.status[t] != LOST and h.iou[t] >= self.tracker.good_iou

    def unchanged(self, t) -> bool:
        """Whether frame t's hint stands: it fitted well and nothing `moved` within its region of interest."""
        if self.moved is None or not self.hinted(t):
            return False
        sils = self.tracker._silhouettes(self.hints.fitted[t], self.Ks, self.cameras(t), self.moved[0].shape,
                                         supersample=1)
        roi = self.tracker.roi
        return not any((m & (cv2.dilate(sil.astype(np.uint8), roi) > 0)).any() for m, sil in zip(self.moved, sils))

    # -- the passes -----------------------------------------------------------------------------------------
    def forward(self, progress=None) -> None:
        """Every seen frame in order: fitted from its starts (and hint), relocated or searched where lost."""
        for t in self.seen:
            if self.unchanged(t):
                h = self.hints
                self.poses[t], self.status[t], self.ious[t] = h.fitted[t], h.status[t], h.iou[t]
            else:
                self.forward_frame(t)
            if progress is not None:
                progress()
        self.forward_state = (self.poses.copy(), self.status.copy(), self.ious.copy())

    def forward_frame(self, t) -> None:
        tr, cams = self.tracker, self.cameras(t)
        tries = []  # (start, anchor)
        if not (self.hinted(t) and self.config.hint_alone):
            tries += [(X0, self.trusted(t - 1)) for X0 in self.starts(t, 1)]
            self.from_neighbour[t] = True
        if self.hinted(t):  # anchored to itself: a neighbour a strike away would drag it back
            tries.append((self.hints.X_TaskTool[t], self.hints.X_TaskTool[t]))
        seen = self.observe(t, 1, [X0 for X0, _ in tries])
        best, best_iou, how = None, -1.0, TRACKED
        # fitted together where no start is taken before the others, else one at a time until one is
        fits = tr.fit_all([X0 for X0, _ in tries], seen.contrasts, seen.hands, seen.near, self.Ks, cams, seen.others,
                          [anchor for _, anchor in tries]) if self.config.enough_iou >= 1.0 else (
            tr._fit(X0, seen.contrasts, seen.hands, seen.near, self.Ks, cams, seen.others, anchor=anchor)
            for X0, anchor in tries)
        for X, iou in fits:
            if iou > best_iou:
                best, best_iou = X, iou
            if best_iou >= self.config.enough_iou:
                break  # the other starts would not be taken
        if best_iou < tr.lost_iou and not self.on_evidence(best, seen, cams):  # lost (or nothing to start from)
            seen, found = self.found_again(t, seen, [X0 for X0, _ in tries])
            if found[1] > best_iou:
                best, best_iou = found[:2]
                how = found[2]
        if best is None:
            return
        best, best_iou = self.half_turn(t, seen, best, best_iou)
        if best_iou >= tr.lost_iou * 0.75:
            self.accept(t, best, best_iou, how, 1)

    def on_evidence(self, X, seen: Observation, cams) -> bool:
        """Whether fit X, under the lost IoU, still lies on the evidence (TrackerConfig.covered_share)."""
        if X is None or self.config.covered_share is None:
            return False
        share = self.tracker.on_evidence(X, seen.hands, seen.near, self.Ks, cams, seen.others)
        return share >= self.config.covered_share

    def found_again(self, t, seen: Observation, starts) -> tuple[Observation, tuple]:
        """A lost frame t: its starts placed on the whole image's evidence (a relocation) where that fits to
        relocate_iou, else the global search's pose. Returns (the whole image's observation, (X, IoU, status))."""
        tr, cams = self.tracker, self.cameras(t)
        if starts:  # the search looks at the whole image
            seen = self.observe(t, 1)
        colours = [tr.evidence.initial(im, hm, st) for im, hm, st in zip(seen.images, seen.hands, self.stills)]
        centre = None  # the tool's centre in both views, found once for the relocation and the search
        with tr.fits_remembered():  # the search refines the neighbour's turn placed on the evidence, as relocating did
            if self.config.relocate and starts and self.status[t - 1] == TRACKED:  # not from a search's pose: below
                centre = tr._centre(seen.images, colours, self.Ks, cams)
                X, iou = tr.relocate(starts, seen.images, seen.hands, colours, self.Ks, cams, seen.near, seen.contrasts,
                                     centre=centre)
                if iou >= self.config.relocate_iou:
                    self.relocations += 1
                    return seen, (X, iou, TRACKED)
            self.searches += 1
            last = self.poses[t - 1] if self.fitted(t - 1) else None
            X, iou = tr.initialise(seen.images, seen.hands, colours, self.Ks, cams, seen.near, previous=last,
                                   contrasts=seen.contrasts, keep=self.config.search_keep, hop_top=self.config.hop_top,
                                   centre=centre)
        return seen, (X, iou, INITIALISED)

    def half_turn(self, t, seen: Observation, best, best_iou):
        """The better of frame t's fit and its half turn about the handle, where the hand says the fit is
        turned over (a spoon rolled slowly about its handle), or where no hand tells (a scan's own frame)."""
        tr, cams = self.tracker, self.cameras(t)
        if tr.against_hand(best, seen.hands, self.Ks, cams):
            other = tr._fit(best @ tr.flip, seen.contrasts, seen.hands, seen.near, self.Ks, cams)
            return tr.half_turn_choice((best, best_iou), other, seen.hands, self.Ks, cams)
        if tr.held is None and not tr.flip_symmetric:
            last = self.poses[t - 1] if self.fitted(t - 1) else None
            other = tr._fit(best @ tr.flip, seen.contrasts, seen.hands, seen.near, self.Ks, cams)
            return tr.unheld_half_turn((best, best_iou), other, last)
        return best, best_iou

    def sweeps(self) -> None:
        """Backward, then forward: each frame under sweep_iou refit from the neighbour that came out better by
        sweep_gain, except, going forward, a frame whose fits would be the forward pass's again."""
        for step in (-1, 1):
            for t in (reversed(self.seen) if step < 0 else self.seen):
                if self.ious[t] < self.tracker.sweep_iou and self.tracker._better_neighbour(self.ious, self.status,
                                                                                             t, step) \
                        and not (step > 0 and self.as_forward_left(t)):
                    self.sweep_frame(t, step)
        self.half_turn_runs()

    def half_turn_runs(self) -> None:
        """A tool does not turn half round about its handle between two frames: where neighbouring frames are a
        half turn apart, the run of frames on one side of that jump whose fits cannot tell the turns apart
        (every one of them turned over fits within flip_tie) is turned over to agree with the run on the other
        side, one of whose fits could (a spoon at rest in the hand, bowl up or down alike, before a push that
        tips it)."""
        tr = self.tracker
        if tr.flip_symmetric:
            return
        runs = self.runs()
        for (a, b), (c, d) in zip(runs, runs[1:]):
            if c != b:
                continue  # a lost frame between them: not a jump (runs split at nothing else where both are fitted)
            before, after = self.turned_fits(a, b), self.turned_fits(c, d)
            for (start, end), turned, other in (((a, b), before, after), ((c, d), after, before)):
                if turned is not None and other is None:
                    for t, (X, iou) in zip(range(start, end), turned):
                        self.poses[t], self.ious[t] = X, iou

    def runs(self) -> list[tuple[int, int]]:
        """[a, b) runs of consecutive fitted frames, split where neighbours are a half turn apart."""
        out, start = [], None
        for t in range(len(self.status) + 1):
            end = t == len(self.status) or not self.fitted(t) or (
                start is not None and _half_turn_apart(self.poses[t - 1], self.poses[t], self.tracker.flip))
            if end and start is not None:
                out.append((start, t))
                start = None
            if t < len(self.status) and self.fitted(t) and start is None:
                start = t
        return out

    def turned_fits(self, a, b):
        """Frames a..b-1 each fitted from its pose turned half round: [(X, IoU)] where every one fits within
        flip_tie of the frame's own fit, else None (fitting stops at the first that does not)."""
        tr, out = self.tracker, []
        for t in range(a, b):
            X0 = self.poses[t] @ tr.flip
            seen = self.observe(t, 0, [self.poses[t], X0])
            X, iou = tr._fit(X0, seen.contrasts, seen.hands, seen.near, self.Ks, self.cameras(t), seen.others)
            if iou < self.ious[t] - tr.flip_tie:
                return None
            out.append((X, iou))
        return out

    def as_forward_left(self, t) -> bool:
        """Whether frame t was fitted from its neighbour's starts in the forward pass and the two frames before it
        are as that pass left them: the forward sweep would repeat those fits."""
        if not self.from_neighbour[t] or self.forward_state is None:
            return False
        poses, status, ious = self.forward_state
        before = [n for n in (t - 1, t - 2) if n >= 0]
        return all(status[n] == self.status[n] and ious[n] == self.ious[n]
                   and np.array_equal(poses[n], self.poses[n], equal_nan=True) for n in before)

    def sweep_frame(self, t, step) -> None:
        tr, cams = self.tracker, self.cameras(t)
        around = self.starts(t, step)
        candidates = around + ([self.poses[t]] if self.status[t] != LOST else [])
        seen = self.observe(t, step, candidates)
        fits = tr.fit_all(around, seen.contrasts, seen.hands, seen.near, self.Ks, cams, seen.others,
                          [self.trusted(t - step)] * len(around))
        for X, iou in fits:
            if tr.against_hand(X, seen.hands, self.Ks, cams) and not tr.against_hand(self.poses[t], seen.hands,
                                                                                      self.Ks, cams):
                continue  # a neighbour's half-turned pose does not spread to a frame the hand holds right
            if iou > self.ious[t] and iou >= tr.lost_iou * 0.75:
                self.accept(t, X, iou, TRACKED if self.status[t] == LOST else self.status[t], step)

    def result(self) -> ToolTrack:
        return ToolTrack(smooth(self.poses, self.status != LOST), self.status.copy(), self.ious.copy(), self.searches,
                         self.poses.copy(), self.relocations)


def pasted(parts: list[np.ndarray], cuts, shape) -> list[np.ndarray]:
    """Per view, the window's array `parts[v]` placed at `cuts[v]` in a zero image of `shape`."""
    out = []
    for part, cut in zip(parts, cuts):
        full = np.zeros(shape, part.dtype)
        full[cut] = part
        out.append(full)
    return out



def _half_turn_apart(X_a: np.ndarray, X_b: np.ndarray, flip: np.ndarray) -> bool:
    """Whether pose b is pose a turned half round by `flip` (within 60 degrees) rather than near a itself."""
    return pose_error(X_a @ flip, X_b)[1] < 60.0 and pose_error(X_a, X_b)[1] > 120.0
