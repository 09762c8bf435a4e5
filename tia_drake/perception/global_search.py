"""The tracker's global search: the tool's pose in a frame with no pose to go by (or where the fit was lost).

A mixin of ToolTracker (it uses the tracker's model, evidence, stereo backend, rotations, hops and fit):
the tool's centre from the two views, candidate rotations (the seen long axis, the direction to the hand,
a seeded random set), each placed on the evidence and scored by its silhouettes' IoU in one kernel, the
best refined by the contour fit and turned about three axes.
"""

from __future__ import annotations

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from tia_drake.perception.poses import pose_error
from tia_drake.perception.search_kernel import place_candidates
from tia_drake.perception.silhouette import DRAWN_GROW, transform
from tia_drake.perception.stereo import projection_matrix, triangulate

SAME_M, SAME_DEG = 0.0005, 0.5  # two fits this close sit in one basin


class GlobalSearch:
    def _centre(self, images, evidence, Ks, X_TaskCameras) -> np.ndarray | None:
        centres = []
        for mask in evidence:
            y, x = np.nonzero(mask)
            if len(x) < 20:
                return None
            centres.append([[x.mean(), y.mean()]])
        if len(centres) != 2:
            return None
        P = [projection_matrix(K, X) for K, X in zip(Ks, X_TaskCameras)]
        p, error = triangulate(P[0], P[1], centres[0], centres[1])
        if error[0] > 25.0:
            return None
        # the triangulated tool points, where they are many, know the depth better than region centres
        found = self.stereo.points(tuple(images), tuple(Ks), tuple(X_TaskCameras), tuple(evidence))
        near = found.p_Task[np.linalg.norm(found.p_Task - p[0], axis=1) < self.model.radius]
        return np.median(near, axis=0) if len(near) >= 8 else p[0]

    def _placed(self, rotations, centre, Ks, X_TaskCameras, targets, evidence, hidden, scale, place=True):
        """Per rotation [N, 3, 3], the pose whose silhouettes' centroids fall on `targets` (one pixel per view
        of the `scale`d `evidence` and `hidden` masks), found by moving `centre` once, and the mean two-view
        IoU of its silhouettes there with the evidence: (scores [N], poses [N, 4, 4]). `place` False: the
        poses with the tool's centroid at `centre`, as they are."""
        m = self.model
        K_small = np.stack([np.diag([scale, scale, 1.0]) @ K for K in Ks])
        rest = (np.asarray(centre, float), m.centroid, m.vertices, m.faces, m.face_normals, m.face_centres,
                np.stack([np.linalg.inv(X) for X in X_TaskCameras]), K_small,
                np.stack([projection_matrix(K, X) for K, X in zip(Ks, X_TaskCameras)]),
                np.zeros((2, 2)) if targets is None else np.asarray(targets, float), np.stack(evidence),
                np.stack(hidden), scale, 2, DRAWN_GROW, place)  # a coarse score is enough
        # each candidate's score is its own: the set is scored in parts on the fit threads (the kernel releases
        # the GIL), the parts' results the whole set's
        parts = np.array_split(np.ascontiguousarray(rotations, float), self.threads_for(len(rotations) // 100))
        scored = self.on_threads(lambda part: place_candidates(part, *rest), parts)
        scores, translations = np.concatenate([a for a, _ in scored]), np.concatenate([b for _, b in scored])
        poses = np.tile(np.eye(4), (len(rotations), 1, 1))
        poses[:, :3, :3], poses[:, :3, 3] = rotations, translations
        return scores, poses

    def _axis(self, evidence, Ks, X_TaskCameras) -> np.ndarray | None:
        """The tool's long axis in the task frame: each view's principal line of the tool's pixels spans a
        plane through its camera; the two planes meet along the axis (None when they are near parallel)."""
        normals = []
        for mask, K, X_TC in zip(evidence, Ks, X_TaskCameras):
            y, x = np.nonzero(mask)
            if len(x) < 20:
                return None
            c = np.array([x.mean(), y.mean()])
            d = np.linalg.eigh(np.cov(np.c_[x, y].T))[1][:, -1]
            rays = np.linalg.inv(K) @ np.array([[*c, 1.0], [*(c + 50 * d), 1.0]]).T
            normals.append(X_TC[:3, :3] @ np.cross(rays[:, 0], rays[:, 1]))
        a = np.cross(normals[0] / np.linalg.norm(normals[0]), normals[1] / np.linalg.norm(normals[1]))
        return a / np.linalg.norm(a) if np.linalg.norm(a) > 0.2 else None

    def _grip_direction(self, hands, evidence, centre, Ks, X_TaskCameras) -> np.ndarray | None:
        """Unit vector (task frame) from the tool's centre to where the hand holds it: in each view the hand
        pixel nearest the tool's evidence, triangulated (None without a grip, a hand in both views, or
        a meeting within 30 px)."""
        if self.held is None:
            return None
        near = []
        for hand, mask in zip(hands, evidence):
            hy, hx = np.nonzero(hand)
            ty, tx = np.nonzero(mask)
            if len(hx) < 50 or len(tx) < 20:
                return None
            i = np.argmin(np.hypot(hx - tx.mean(), hy - ty.mean()))
            near.append([[hx[i], hy[i]]])
        P = [projection_matrix(K, X_TC) for K, X_TC in zip(Ks, X_TaskCameras)]
        p, error = triangulate(P[0], P[1], near[0], near[1])
        d = p[0] - centre
        return d / np.linalg.norm(d) if error[0] <= 30.0 and np.linalg.norm(d) > 1e-3 else None

    def _candidates(self, evidence, Ks, X_TaskCameras, hands=None, centre=None, rolls: int = 72) -> np.ndarray:
        """Rotations to try: the model's long axis laid along the seen axis (either way round), and its
        direction to the grip along the seen direction to the hand (a pan, round but for its handle), at
        every `rolls`-th turn about them, then the seeded random set (for a view where no axis is seen)."""
        found = []
        axis = self._axis(evidence, Ks, X_TaskCameras)
        lines = [] if axis is None else [(axis, self.model.long_axis), (-axis, self.model.long_axis)]
        to_hand = None if hands is None else self._grip_direction(hands, evidence, centre, Ks, X_TaskCameras)
        if to_hand is not None:
            lines.append((to_hand, self.held[0] - self.model.centroid))
        for direction, model_direction in lines:
            R0 = Rotation.align_vectors([direction], [model_direction])[0].as_matrix()
            for angle in np.linspace(0.0, 2 * np.pi, rolls, endpoint=False):
                found.append(Rotation.from_rotvec(angle * direction).as_matrix() @ R0)
        return np.concatenate([np.reshape(found, (-1, 3, 3)), self.rotations])

    def initialise(self, images, hands, evidence, Ks, X_TaskCameras, near=None, keep: int = 5, previous=None,
                   contrasts=(None, None), hop_top: int = 3, centre=None):
        """The best pose with no start to go by. `previous`, the last frame's pose where there is one: its
        rotation placed on the evidence is always refined too (a tool that moved far since, not turned), and
        its turns by 30, 90 and 180 degrees about the three axes join the candidates. `near` and
        `contrasts`: the evidence the refinement fits and the images' differences from the background. `centre`,
        the tool's centre (_centre) where the caller has it already."""
        centre = self._centre(images, evidence, Ks, X_TaskCameras) if centre is None else centre
        if centre is None:
            return None, 0.0
        scale = 0.5
        shrink, hidden = _shrunk(evidence, hands, scale)
        targets = _centroids(shrink)
        candidates = self._candidates(evidence, Ks, X_TaskCameras, hands, centre)
        priors = np.reshape([] if previous is None else [previous[:3, :3]] + [previous[:3, :3] @ F for F in self.turns],
                            (-1, 3, 3))
        fits = []  # (pose, IoU) of every refined candidate
        seen = evidence if near is None else near
        for g, group in enumerate((candidates[: len(candidates) - len(self.rotations)], self.rotations)):
            if g == 0:
                group = np.concatenate([priors, group])
            if not len(group):
                continue
            scores, placed = self._placed(group, centre, Ks, X_TaskCameras, targets, shrink, hidden, scale)
            chosen = list(np.argsort(-scores)[:keep]) + ([0] if g == 0 and len(priors) else [])
            fits += self.fit_all([placed[i] for i in dict.fromkeys(chosen)], contrasts, hands, seen, Ks, X_TaskCameras)
            if max(f[1] for f in fits) >= self.good_iou:  # the axis-guided search did it; no need for the random set
                break
        if not fits:
            return None, 0.0
        # the best few turned: the winner may sit in a wrong basin as deep as the right one's rim
        fits.sort(key=lambda f: -f[1])
        best, best_iou = max(self._hops(self._apart(fits[:hop_top]), contrasts, hands, seen, Ks, X_TaskCameras),
                             key=lambda f: f[1])
        if self.flip_symmetric:
            return best, best_iou
        # a half turn about the handle (a spoon's bowl up or down) changes a silhouette little: where the two
        # fit alike, the one held the way a person holds the tool; with no hand to go by (a scan's own frame)
        # the one that fits better
        other = self._hop(self._fit(best @ self.flip, contrasts, hands, seen, Ks, X_TaskCameras), contrasts,
                          hands, seen, Ks, X_TaskCameras)
        if self.held is not None:
            return self.half_turn_choice((best, best_iou), other, hands, Ks, X_TaskCameras)
        return self.unheld_half_turn((best, best_iou), other, previous)

    def relocate(self, starts, images, hands, evidence, Ks, X_TaskCameras, near, contrasts, centre=None):
        """The best fit (pose, IoU) from each of `starts` (the poses the tracking tried), unturned, placed on the
        two views' `evidence` as the search places its candidates (_placed): a strike moves the tool further in
        a frame than a fit reaches, but turns it less than the search's hops try. (None, 0.0) where the tool's
        centre is not seen; `centre` as in initialise."""
        centre = self._centre(images, evidence, Ks, X_TaskCameras) if centre is None else centre
        if centre is None or not len(starts):
            return None, 0.0
        scale = 0.5
        shrink, hidden = _shrunk(evidence, hands, scale)
        _, placed = self._placed(np.stack([X0[:3, :3] for X0 in starts]), centre, Ks, X_TaskCameras,
                                 _centroids(shrink), shrink, hidden, scale)
        seen = evidence if near is None else near
        return max(self.fit_all(list(placed), contrasts, hands, seen, Ks, X_TaskCameras), key=lambda f: f[1])

    def _apart(self, fits: list) -> list:
        """Of fits (pose, IoU), best first, those not within SAME_M and SAME_DEG of a better one (up to the tool's
        symmetries): a basin that two candidates fell into is turned about once."""
        out = []
        for fit in fits:
            if all(not _same(pose_error(fit[0], other[0], self.model.symmetries)) for other in out):
                out.append(fit)
        return out

    def _hop(self, fit, contrasts, hands, seen, Ks, X_TaskCameras):
        """The best of a fit (pose, IoU) and the fits from its turns about three axes (every hop_step_deg up
        to hop_deg either way), of which the `hop_refits` whose silhouettes best overlap the evidence (at
        half resolution) are refit: a thin part (a pan's handle) moves the outline little, and a pan spun
        10-40 degrees off about its rim's axis has its handle's outline out of the fit's reach."""
        return self._hops([fit], contrasts, hands, seen, Ks, X_TaskCameras)[0]

    def _hops(self, fits, contrasts, hands, seen, Ks, X_TaskCameras) -> list:
        """[_hop of each of `fits`], the chosen turns of all of them refit together (on the fit threads)."""
        scale = 0.5
        shrink, hidden = _shrunk(seen, hands, scale)
        starts, owners = [], []
        for k, fit in enumerate(fits):
            turned = [fit[0] @ hop for hop in self.hops]  # each turned about the tool's centroid, which stays
            centre = transform(fit[0], self.model.centroid[None])[0]
            overlap, _ = self._placed(np.stack([X[:3, :3] for X in turned]), centre, Ks, X_TaskCameras, None, shrink,
                                      hidden, scale, place=False)
            for i in np.argsort(overlap)[::-1][: self.hop_refits]:
                starts.append(turned[i])
                owners.append(k)
        best = list(fits)
        for k, (X, iou) in zip(owners, self.fit_all(starts, contrasts, hands, seen, Ks, X_TaskCameras)):
            if iou > best[k][1]:
                best[k] = (X, iou)
        return best


def _same(error: tuple[float, float]) -> bool:
    return error[0] < SAME_M and error[1] < SAME_DEG


def _shrunk(evidence, hands, scale: float):
    """The evidence and hand masks resized by `scale`, a pixel set where most of it was, as _placed takes them."""
    h, w = hands[0].shape
    small = (int(w * scale), int(h * scale))
    shrink = [cv2.resize(e.astype(np.uint8) * 255, small, interpolation=cv2.INTER_AREA) > 100 for e in evidence]
    hidden = [cv2.resize(m.astype(np.uint8) * 255, small, interpolation=cv2.INTER_AREA) > 100 for m in hands]
    return shrink, hidden


def _centroids(masks) -> list[np.ndarray]:
    """Per mask its pixels' centroid (x, y): where _placed moves each view's silhouette centroid to."""
    return [np.array([np.nonzero(m)[1].mean(), np.nonzero(m)[0].mean()]) for m in masks]
