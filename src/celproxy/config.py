"""The one home of celproxy's tolerances and default weights.

Every threshold that decides whether input is accepted, and (as later steps join) every weight of the
paper's energy terms, lives here with its unit and its reason. Nothing else hard-codes them.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Tolerances", "TOL", "CameraWeights", "RegistrationWeights", "CAMERA_WEIGHTS", "REGISTRATION_WEIGHTS",
           "DEFAULT_FOCAL_FACTOR"]

#: Default focal length as a multiple of the image width: a 50 mm lens on a 36 mm-wide frame.
DEFAULT_FOCAL_FACTOR: float = 1.4


@dataclass(frozen=True)
class Tolerances:
    #: A drawn marker may lie outside the image by at most this fraction of the image's larger side
    #: (limbs leave the frame; a point further out is a unit or axis mistake).
    image_margin: float = 0.5
    #: A rotation matrix read from a file is accepted when ‖RᵀR − I‖∞ and |det R − 1| are below this.
    rotation_orthonormality: float = 1e-4
    #: OpenPose/COCO keypoints below this confidence are marked not visible (user-settable).
    keypoint_confidence: float = 0.1
    #: A second OpenPose detection is merged into the followed person when its keypoints lie within
    #: this fraction of the person's size from the previous frame's pose.
    person_merge_distance: float = 0.5


TOL = Tolerances()


@dataclass(frozen=True)
class CameraWeights:
    """Weights of the camera estimation (paper §3.3; METHOD.md step 3), the paper's values by default.

    Each term enters the least squares as weight × residual: reprojection in pixels, the ground term
    in metres (the camera centre's height below ``mu``; zero above it), roll in degrees, and the frame
    to frame change of (yaw, pitch, roll) in degrees and of the centre in metres.
    """

    reprojection: float = 1.0  # ω₁
    ground: float = 0.0005  # ω₂
    roll: float = 0.0005  # ω₃
    smoothness: float = 0.0005  # ω₄
    mu: float = 1.0  # µ, metres: the height the camera should keep above the ground
    window: int = 1  # K/2: frames on each side of frame i in its reprojection window
    #: Weight of the window's other frames relative to frame i (a camera that tracks the character
    #: moves within the window, so its neighbours' reprojection is only approximately its own).
    window_weight: float = 0.3


@dataclass(frozen=True)
class RegistrationWeights:
    """Registering the prior under a known camera (METHOD.md step 3, "When the camera is known").

    The slide δ_i (metres along the prior's own root path) enters as ``slide_smoothness`` × its second
    difference and ``slide_size`` × its value, both in pixels per metre, beside reprojection in pixels.
    """

    slide_smoothness: float = 100.0
    slide_size: float = 2.0
    yaw_starts: int = 8  # initial yaw angles tried, evenly spaced
    loss: str = "soft_l1"  # robust loss of the full solve: a few badly matched poses do not drag the rest
    loss_scale: float = 10.0  # pixels: residuals beyond this count less than quadratically


CAMERA_WEIGHTS = CameraWeights()
REGISTRATION_WEIGHTS = RegistrationWeights()
