"""Hides the robot's own pixels, as the paper blacks out the embodiment before the policy sees it."""

from collections.abc import Iterable

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem


def embodiment_mask(label: np.ndarray, embodiment_labels: np.ndarray) -> np.ndarray:
    """(H, W) bool: True where the label image shows one of the embodiment's render labels."""
    return np.isin(label, embodiment_labels)


def apply_mask(rgb: np.ndarray, mask: np.ndarray, fill: np.ndarray) -> np.ndarray:
    if rgb.shape[:2] != mask.shape:
        raise ValueError(f"image {rgb.shape[:2]} and mask {mask.shape} differ in size")
    out = rgb.copy()
    out[mask] = fill
    return out


class EmbodimentMasker(LeafSystem):
    """Fills the robot's pixels (from the label image) with a constant colour.

    .. pydrake_system::
        name: EmbodimentMasker
        input_ports:
        - rgb
        - label
        output_ports:
        - mask
        - masked_rgb

    ``rgb`` (H, W, 3) uint8 and ``label`` (H, W) int16 come from ``CameraImage``; ``mask`` is
    (H, W) bool, True on the embodiment. The tool is not part of the embodiment: it stays visible.
    """

    def __init__(self, embodiment_labels: Iterable[int], fill_rgb=(0, 0, 0), width: int = 128, height: int = 128):
        super().__init__()
        self._labels = np.array(sorted(int(v) for v in embodiment_labels), dtype=np.int16)
        self._fill = np.asarray(fill_rgb, dtype=np.uint8)
        if self._fill.shape != (3,):
            raise ValueError(f"fill_rgb must be 3 values in 0..255; got {fill_rgb!r}")
        rgb0 = np.zeros((height, width, 3), np.uint8)
        self._rgb_port = self.DeclareAbstractInputPort("rgb", AbstractValue.Make(rgb0))
        self._label_port = self.DeclareAbstractInputPort("label",
                                                         AbstractValue.Make(np.zeros((height, width), np.int16)))
        self._mask_port = self.DeclareAbstractOutputPort(
            "mask", lambda: AbstractValue.Make(np.zeros((height, width), bool)), self._CalcMask)
        self.DeclareAbstractOutputPort("masked_rgb", lambda: AbstractValue.Make(rgb0), self._CalcMaskedRgb)

    def _CalcMask(self, context, output) -> None:
        output.set_value(embodiment_mask(self._label_port.Eval(context), self._labels))

    def _CalcMaskedRgb(self, context, output) -> None:
        # The mask output is cached: computing the masked image reuses it.
        output.set_value(apply_mask(self._rgb_port.Eval(context), self._mask_port.Eval(context), self._fill))
