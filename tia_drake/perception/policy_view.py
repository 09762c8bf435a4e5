"""The policy camera's view cut out of a demonstration camera's frame: a virtual camera at the same place.

By default the dataset holds each frame's centred square crop (51 degrees across for the 640x480
tripod), so the robot's 128x128 policy camera stands where the tripod stood and looks where it
looked. A task whose work is small in that view (a nail is a 1-2 px sliver of it) can instead name
a `PolicyView`: a target point in the task frame and a field of view. The policy camera is then the
camera at the tripod's position (estimated from the marker, like everything perception knows)
looking at that target with that field of view. A camera that only turns about its centre sees
the same rays, so its image is exactly a homography of the real frame,
``u_real ~ K_real · R_RealVirtual · K_virtual⁻¹ · u_virtual``, and the deployment camera with that
eye, target and field of view sees what the dataset holds. Frames are warped at twice the side and
area-averaged, as the centre crop is.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from tia_drake.frames import camera_look_at


@dataclass(frozen=True)
class PolicyView:
    target: tuple[float, float, float]  # where the policy camera looks, task frame (m)
    fov_deg: float  # its field of view across (square image)

    def __post_init__(self):
        if len(self.target) != 3 or not all(np.isfinite(self.target)):
            raise ValueError(f"policy view target {self.target!r}: expected three numbers (task frame, m)")
        if not 5.0 <= self.fov_deg <= 120.0:
            raise ValueError(f"policy view field of view {self.fov_deg!r} deg: expected 5 to 120 degrees")

    def intrinsics(self, side: int) -> np.ndarray:
        """K of a side x side image with this field of view, as the robot's camera (Drake's CameraInfo(side,
        side, fov)) has it: focal length side / 2 / tan(fov / 2), principal point at the centre of the
        pixel grid. Computed here: perception reads files and never loads the simulator's systems."""
        f = side / 2.0 / np.tan(np.radians(self.fov_deg) / 2.0)
        c = side / 2.0 - 0.5
        return np.array([[f, 0.0, c], [0.0, f, c], [0.0, 0.0, 1.0]])

    def camera_at(self, X_TaskCamera: np.ndarray) -> np.ndarray:
        """X_TaskVirtual [4, 4]: the policy camera at the position of the camera X_TaskCamera."""
        return camera_look_at(np.asarray(X_TaskCamera)[:3, 3], self.target).GetAsMatrix4()

    def label(self) -> str:
        return f"policy view looking at {list(self.target)} (task frame), {self.fov_deg:g} deg across"


def policy_view_image(image: np.ndarray, K: np.ndarray, X_TaskCamera: np.ndarray, view: PolicyView,
                      side: int = 128) -> np.ndarray:
    """[side, side, ...] the policy camera's image cut out of `image` (intrinsics K, pose X_TaskCamera)."""
    fine = 2 * side
    X_TaskVirtual = view.camera_at(X_TaskCamera)
    R_RealVirtual = np.asarray(X_TaskCamera)[:3, :3].T @ X_TaskVirtual[:3, :3]
    H = np.asarray(K, float) @ R_RealVirtual @ np.linalg.inv(view.intrinsics(fine))  # virtual pixel -> real pixel
    warped = cv2.warpPerspective(image, H, (fine, fine), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                                 borderMode=cv2.BORDER_REPLICATE)
    return cv2.resize(warped, (side, side), interpolation=cv2.INTER_AREA)
