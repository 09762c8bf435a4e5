"""What in a view is the tool's evidence: the tool's colours, and which changed pixels can be the tool.

The tracker (tool_tracking) fits the mesh's silhouette to the pixels that changed against a view's
background and are not the hand. This module says which changed pixels those are: where the tool's
colours are (`table`), which of its colours the scene lacks (`distinct_table`: those keep a still tool
out of its background), where the background itself is a guess (`unknown_background`), which changed
regions cannot be the tool (`not_the_tool`: a bottle on a hook; `foreign`: a meatball in a spoon, a shadow
on a wooden stand), and, with no pose to go by, where the tool is at all (`initial`).
"""

from __future__ import annotations

import cv2
import numpy as np

from tia_drake.perception.image_kernels import channel_sum
from tia_drake.perception.segmentation import colour_table, lookup, moving, seldom_free

CHANGED_LEVELS = 12  # a pixel of the tool's evidence differs from its background by more grey levels than this


def tool_table(colours) -> np.ndarray:
    """The RGB bins a tool's albedos can show lit (shaded down to 0.2, lit up to 1.6)."""
    return colour_table(list(colours), chroma_tol=0.04, shade=(0.2, 1.6))


FOREIGN_MIN_PX = 20  # a blob of colours the tool lacks this large (after a 3x3 opening) is something else
FOREIGN_BRIGHT = 90  # sum of RGB levels under which a pixel's colour says nothing (a steel neck in shadow)
# a pixel darker than this fraction of the tool's darkest albedo is not the tool (a dark hand's shadowed
# underside is darker than any shade of the spoon's steel; a higher fraction takes the spoon's shaded side too)
DARKEST_SHADE = 0.05
# ... unless the tool has a near-black colour itself (an albedo summing under this, colour_table's dark surface):
# then any dark pixel may be its shade (a golf club's black shaft in shadow)
DARK_ALBEDO = 0.6
OWN_COLOUR = 0.05  # a tool colour matching under this fraction of a view's plain background is the tool's own


class ToolEvidence:
    def __init__(self, colours, complete: bool = False):
        """`colours`: the tool's albedos; `complete`: they are all the colours its surface has (see `foreign`)."""
        self.colours = list(colours)
        self.table = tool_table(self.colours)
        # what the tool can look like under any light: a wider chroma and shading than `table`
        self.loose = colour_table(self.colours, chroma_tol=0.08, shade=(0.1, 2.0)) if complete else None
        # the RGB sum (levels) under which no shade of the tool's colours falls (see `foreign`)
        darkest = min(sum(c) for c in self.colours)
        self.darkest = DARKEST_SHADE * 255 * darkest if complete and darkest >= DARK_ALBEDO else None

    def initial(self, image: np.ndarray, hand: np.ndarray, still: np.ndarray) -> np.ndarray:
        """Where the tool is, with no pose to go by: the regions that differ from the hand-free background,
        are not the hand and hold pixels of the tool's colours (specks and small moving things left out).
        Where nothing of the tool's colours changed (a tool at rest all along), its colours alone."""
        core = lookup(self.table, image) & ~hand
        changed = cv2.morphologyEx((moving(image, still, threshold=CHANGED_LEVELS) & ~hand).astype(np.uint8),
                                   cv2.MORPH_OPEN, np.ones((2, 2), np.uint8))
        count, labels, stats, _ = cv2.connectedComponentsWithStats(changed)
        tool_coloured = np.bincount(labels[core], minlength=count)
        tool_coloured[0] = 0
        if tool_coloured.max() < 40:
            return cv2.morphologyEx(core.astype(np.uint8), cv2.MORPH_OPEN, np.ones((2, 2), np.uint8)) > 0
        area = stats[:, cv2.CC_STAT_AREA]
        keep = (tool_coloured >= 0.15 * tool_coloured.max()) & (tool_coloured >= 0.2 * area)
        keep[0] = False
        return keep[labels]

    @staticmethod
    def near(contrast: np.ndarray, hand: np.ndarray) -> np.ndarray:
        """The evidence a fit near a known pose uses (within its region of interest): every pixel that
        differs from the hand-free background and is not the hand. No colour test: video blurs a thin
        handle's chroma into its background's, and its shaded side is no longer its albedo's colour."""
        return (contrast > CHANGED_LEVELS) & ~hand

    def not_the_tool(self, images, near, silhouettes) -> list[np.ndarray]:
        """Per view, the changed regions that cannot be the tool whose silhouettes near its pose are
        `silhouettes`: away from the tool's colours and larger than its whole silhouette there (a bottle
        hanging from a hook, swinging with it). They hide the tool, as the hand does; counted as evidence they
        keep a fit near the hook under the lost IoU while the bottle swings."""
        out = []
        for image, evidence, sil in zip(images, near, silhouettes):
            area = max(np.count_nonzero(sil), 1)
            if np.count_nonzero(evidence) <= area:  # no region of it can be larger than the silhouette
                out.append(np.zeros_like(evidence))
                continue
            coloured = cv2.dilate(lookup(self.table, image).astype(np.uint8), np.ones((7, 7), np.uint8)) > 0
            count, labels, stats, _ = cv2.connectedComponentsWithStats((evidence & ~coloured).astype(np.uint8))
            big = stats[:, cv2.CC_STAT_AREA] > area
            big[0] = False
            out.append(big[labels])
        return out

    def foreign(self, image: np.ndarray, near: np.ndarray) -> np.ndarray:
        """The changed pixels of colours the tool cannot show (none unless its colours are complete): blobs of
        `FOREIGN_MIN_PX` or more, bright enough for their colour to mean something or darker than any shade of
        the tool's colours (`DARKEST_SHADE`), grown by a pixel. A carried thing (a meatball in the bowl, a
        shadow on the stand) hides the tool as the hand does; counted as the tool it pulls the fit towards
        covering it."""
        if self.loose is None:
            return np.zeros_like(near)
        level = channel_sum(np.ascontiguousarray(image))
        odd = near & ~lookup(self.loose, image) & (level >= FOREIGN_BRIGHT)
        if self.darkest is not None:
            odd |= near & (level < self.darkest)
        odd = cv2.morphologyEx(odd.astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
        if cv2.countNonZero(odd) < FOREIGN_MIN_PX:  # no blob of it is large enough
            return np.zeros_like(near)
        count, labels, stats, _ = cv2.connectedComponentsWithStats(odd)
        big = stats[:, cv2.CC_STAT_AREA] >= FOREIGN_MIN_PX
        big[0] = False
        return cv2.dilate(big[labels].astype(np.uint8), np.ones((3, 3), np.uint8)) > 0

    def distinct_table(self, stills: list[np.ndarray], common: float = 0.5):
        """The colour table of the tool's colours that are not the scene's (None if none is left): a colour
        matching `common` or more of a view's hand-free background (a scanned hammer's greys match most of
        table and sky) would keep every frame of the pixels it matches out of their background."""
        keep = [c for c in self.colours if all(lookup(tool_table([c]), s).mean() < common for s in stills)]
        return tool_table(keep) if keep else None

    def own_table(self, plain: list[np.ndarray], own: float = OWN_COLOUR):
        """The colour table of the tool's own colours (matching under `own` of each plain background: a scanned
        hammer's blue handle, not steel that matches a grey sky), or None."""
        return self.distinct_table(plain, common=own)

    def observed(self, images, hands, contrasts, unknown, own=None):
        """Per view: the evidence near a pose (`near`: changed against the background, not the hand), the contrasts
        that place its edges, and what hides the tool but the hand (`others`: the unknown background, foreign
        colours). Where the background is a guess, a pixel of one of the tool's own colours (`own`, own_table) still
        shows the tool: evidence at full contrast, not hidden (a scanned hammer's blue handle held still where
        the background is a guess)."""
        near, placed, others = [], [], []
        for image, hand, contrast, u in zip(images, hands, contrasts, unknown):
            if own is not None:
                shown = u & lookup(own, image) & ~hand
                contrast = np.where(shown, np.maximum(contrast, 255.0), contrast).astype(np.float32)
                u = u & ~shown
            changed = self.near(contrast, hand) & ~u
            hidden = u | self.foreign(image, changed)
            near.append(changed & ~hidden)
            placed.append(contrast)
            others.append(hidden)
        return near, placed, others

    def unknown_background(self, frames, hand_masks, plain, own: float = OWN_COLOUR) -> list[np.ndarray]:
        """Per view, the pixels whose background is a guess: where the hand or a colour that is the tool's own
        (matching under `own` of the plain background: a scanned hammer's blue handle, not steel that matches a
        grey sky) covers nine frames of ten, the tool was held still there and the median took it in; the tool
        is neither seen nor missed there (they hide it, as the hand does, but where its own colours show it:
        observed)."""
        table = self.own_table(plain, own)
        if table is None:
            return [np.zeros(m.shape[1:], bool) for m in hand_masks]
        return [cv2.dilate(seldom_free(m | np.stack([lookup(table, im) for im in f]), 0.1).astype(np.uint8),
                           np.ones((5, 5), np.uint8)) > 0 for f, m in zip(frames, hand_masks)]
