"""Samples a camera at its frame rate and hands on an HxWx3 uint8 image (and its label image)."""

import cv2
import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import ImageLabel16I, ImageRgba8U


def rgba_to_rgb(rgba: np.ndarray, width: int, height: int) -> np.ndarray:
    """Drops alpha and area-resizes to (height, width, 3) uint8."""
    rgb = np.ascontiguousarray(np.asarray(rgba)[:, :, :3], dtype=np.uint8)
    if rgb.shape[:2] != (height, width):
        rgb = cv2.resize(rgb, (width, height), interpolation=cv2.INTER_AREA)
    return rgb


def label_to_array(label: np.ndarray, width: int, height: int) -> np.ndarray:
    """(H, W) int16 label image, nearest-neighbour resized (labels must not be blended)."""
    out = np.ascontiguousarray(np.asarray(label).reshape(label.shape[0], label.shape[1]), dtype=np.int16)
    if out.shape != (height, width):
        out = cv2.resize(out, (width, height), interpolation=cv2.INTER_NEAREST)
    return out


class CameraImage(LeafSystem):
    """Renders at ``period`` only: a periodic update samples the sensor's ports into state.

    .. pydrake_system::
        name: CameraImage
        input_ports:
        - color_image
        - label_image (optional)
        - X_TaskCamera (optional)
        output_ports:
        - rgb
        - label
        - X_TaskCamera

    ``rgb`` is an (height, width, 3) uint8 array; ``label`` an (height, width) int16 array of
    render labels (all background when no label image is connected). Both hold the last
    sample, so downstream evaluations never trigger a render.

    It samples at t = 0 and then ``lead`` seconds before every multiple of ``period``: a periodic update
    due at the same instant as another system's (the policy's replan at k·period) would be computed from
    the state before either, so a sample taken exactly at k·period reaches that replan one period late
    (the image of (k-1)·period beside the proprio of k·period; the human video pairs a frame with its own
    pose). ``lead`` 0 (the default) samples at the multiples themselves: a reader that reads after
    ``AdvanceTo(k·period)`` gets frame k - 1 (the human recorder's bookkeeping).
    """

    def __init__(self, width: int, height: int, period: float, sample_label: bool = True, lead: float = 0.0):
        super().__init__()
        self._size = (int(width), int(height))
        self._sample_label = sample_label
        self._color_port = self.DeclareAbstractInputPort("color_image", AbstractValue.Make(ImageRgba8U()))
        self._label_port = self.DeclareAbstractInputPort("label_image", AbstractValue.Make(ImageLabel16I()))
        self._pose_port = self.DeclareAbstractInputPort("X_TaskCamera", AbstractValue.Make(RigidTransform()))
        blank = (np.zeros((height, width, 3), np.uint8), np.full((height, width), 32766, np.int16), RigidTransform())
        self._state_index = self.DeclareAbstractState(AbstractValue.Make(blank))
        self.DeclareInitializationUnrestrictedUpdateEvent(self._Sample)
        if not 0.0 <= lead < period:
            raise ValueError(f"CameraImage lead {lead} s: expected 0 <= lead < the period {period} s")
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, period - lead if lead > 0 else 0.0, self._Sample)
        ticket = {self.abstract_state_ticket(self._state_index)}
        self.DeclareAbstractOutputPort("rgb", lambda: AbstractValue.Make(blank[0]),
                                       self._CalcRgb, prerequisites_of_calc=ticket)
        self.DeclareAbstractOutputPort("label", lambda: AbstractValue.Make(blank[1]),
                                       self._CalcLabel, prerequisites_of_calc=ticket)
        self.DeclareAbstractOutputPort("X_TaskCamera", lambda: AbstractValue.Make(blank[2]),
                                       self._CalcPose, prerequisites_of_calc=ticket)

    def _Sample(self, context, state) -> None:
        width, height = self._size
        rgb = rgba_to_rgb(self._color_port.Eval(context).data, width, height)
        if self._sample_label and self._label_port.HasValue(context):
            label = label_to_array(self._label_port.Eval(context).data, width, height)
        else:
            label = np.full((height, width), 32766, np.int16)
        pose = RigidTransform(self._pose_port.Eval(context)) if self._pose_port.HasValue(context) else RigidTransform()
        state.get_mutable_abstract_state(self._state_index).set_value((rgb, label, pose))

    def _CalcRgb(self, context, output) -> None:
        output.set_value(context.get_abstract_state(self._state_index).get_value()[0])

    def _CalcLabel(self, context, output) -> None:
        output.set_value(context.get_abstract_state(self._state_index).get_value()[1])

    def _CalcPose(self, context, output) -> None:
        output.set_value(context.get_abstract_state(self._state_index).get_value()[2])
