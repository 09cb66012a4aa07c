"""The one home of celproxy's tolerances and default weights.

Every threshold that decides whether input is accepted, and (as later steps join) every weight of the
paper's energy terms, lives here with its unit and its reason. Nothing else hard-codes them.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Tolerances", "TOL"]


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
