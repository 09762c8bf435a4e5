"""Holds a turning camera's image still in the task frame: the view it was set up with, whatever it turns.

The task frame is measured in every frame (the marker); with it the camera's orientation is known, and a
camera that turns about its centre sees the same rays, so its nominal view is a homography of the turned
image, ``u_image ~ K_image · R_CameraView · K_view⁻¹ · u_view`` (as the dataset's policy view is cut out
of the tripod's frame, perception/policy_view.py). The camera renders `pad` pixels wider on each side, at
the view's focal length, so every ray of the view stays in its image while it turns by up to its shake's
bound. A camera that also translates keeps its parallax: only the rotation is undone.
"""

from __future__ import annotations

import itertools
import math

import cv2
import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import CameraInfo

_ROTATIONS = {"roll": RotationMatrix.MakeXRotation, "pitch": RotationMatrix.MakeYRotation,
              "yaw": RotationMatrix.MakeZRotation}


def intrinsics(width: int, height: int, fov_y_deg: float) -> np.ndarray:
    """K of the render camera the station builds for that image (Drake's CameraInfo)."""
    return CameraInfo(width=width, height=height, fov_y=math.radians(fov_y_deg)).intrinsic_matrix()


def padded_fov_y(height: int, fov_y_deg: float, pad: int) -> float:
    """The vertical field of view of the image `pad` pixels taller on each side at the same focal length."""
    f = height / 2.0 / math.tan(math.radians(fov_y_deg) / 2.0)
    return math.degrees(2.0 * math.atan((height / 2.0 + pad) / f))


def stabilising_pad(width: int, height: int, fov_y_deg: float, R_TaskView: RotationMatrix,
                    bounds: dict[str, float]) -> int:
    """Pixels to add on each side so that the view's border stays inside the camera's image while its mount
    turns about the task-frame axes (roll, pitch, yaw, applied in that order, as the mount's chain of joints
    is) by up to `bounds` (radians, per axis). Checked at every combination of -bound, 0 and +bound, with 10 %
    and 2 px to spare."""
    axes = [a for a in ("roll", "pitch", "yaw") if bounds.get(a, 0.0) > 0.0]
    if not axes:
        return 0
    K = intrinsics(width, height, fov_y_deg)
    s = np.linspace(0.0, 1.0, 17)
    along_x, along_y = s * (width - 1), s * (height - 1)
    u = np.concatenate([np.stack([along_x, 0 * s]), np.stack([along_x, 0 * s + height - 1]),
                        np.stack([0 * s, along_y]), np.stack([0 * s + width - 1, along_y])], axis=1)  # the border
    rays = np.linalg.inv(K) @ np.vstack([u, np.ones(u.shape[1])])
    overshoot = 0.0
    for signs in itertools.product((-1.0, 0.0, 1.0), repeat=len(axes)):
        R_chain = RotationMatrix()
        for axis, sign in zip(axes, signs):
            R_chain = R_chain @ _ROTATIONS[axis](1.1 * sign * bounds[axis])
        # the camera turned by R_chain about task axes: R_TaskCamera = R_chain · R_TaskView
        R_CameraView = (R_TaskView.inverse() @ R_chain.inverse() @ R_TaskView).matrix()
        x = K @ (R_CameraView @ rays)
        x = x[:2] / x[2]
        overshoot = max(overshoot, float(np.max(-x[0])), float(np.max(x[0] - (width - 1))),
                        float(np.max(-x[1])), float(np.max(x[1] - (height - 1))))
    return int(math.ceil(overshoot)) + 2


class ViewStabiliser(LeafSystem):
    """Warps the camera's (padded) image and label image back into the camera's nominal view.

    .. pydrake_system::
        name: ViewStabiliser
        input_ports:
        - rgb
        - label
        - X_TaskCamera
        output_ports:
        - homography
        - rgb
        - label

    Inputs are a ``CameraImage``'s held sample: the (height + 2 pad, width + 2 pad) image and labels and the
    camera's pose in the task frame at the same instant. Outputs are (height, width): the view of a camera
    standing still at ``R_TaskView``; labels are warped nearest-neighbour, the image bilinearly, rays outside
    the image filled with `fill`. ``homography`` (3x3) maps a view pixel to the image pixel it is read from.
    """

    def __init__(self, width: int, height: int, fov_y_deg: float, pad: int, R_TaskView: RotationMatrix,
                 fill_rgb=(0, 0, 0)):
        super().__init__()
        self._size = (int(width), int(height))
        self._K_view_inv = np.linalg.inv(intrinsics(width, height, fov_y_deg))
        self._K_image = intrinsics(width + 2 * pad, height + 2 * pad, padded_fov_y(height, fov_y_deg, pad))
        self._R_TaskView = RotationMatrix(R_TaskView)
        self._fill = tuple(int(c) for c in fill_rgb)
        big = (height + 2 * pad, width + 2 * pad)
        self._rgb_port = self.DeclareAbstractInputPort("rgb", AbstractValue.Make(np.zeros((*big, 3), np.uint8)))
        self._label_port = self.DeclareAbstractInputPort("label", AbstractValue.Make(np.zeros(big, np.int16)))
        self._pose_port = self.DeclareAbstractInputPort("X_TaskCamera", AbstractValue.Make(RigidTransform()))
        self._homography_port = self.DeclareAbstractOutputPort(
            "homography", lambda: AbstractValue.Make(np.eye(3)), self._CalcHomography)
        self.DeclareAbstractOutputPort("rgb", lambda: AbstractValue.Make(np.zeros((height, width, 3), np.uint8)),
                                       self._CalcRgb)
        self.DeclareAbstractOutputPort("label", lambda: AbstractValue.Make(np.zeros((height, width), np.int16)),
                                       self._CalcLabel)

    def _CalcHomography(self, context, output) -> None:
        """H [3, 3]: view pixel -> image pixel."""
        R_CameraView = self._pose_port.Eval(context).rotation().inverse() @ self._R_TaskView
        output.set_value(self._K_image @ R_CameraView.matrix() @ self._K_view_inv)

    def _warp(self, context, image, interpolation, fill):
        return cv2.warpPerspective(image, self._homography_port.Eval(context), self._size,
                                   flags=interpolation | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_CONSTANT,
                                   borderValue=fill)

    def _CalcRgb(self, context, output) -> None:
        output.set_value(self._warp(context, self._rgb_port.Eval(context), cv2.INTER_LINEAR, self._fill))

    def _CalcLabel(self, context, output) -> None:
        # outside the image: the "don't care" label, which no mask counts as the robot
        output.set_value(self._warp(context, self._label_port.Eval(context), cv2.INTER_NEAREST, 32766))
