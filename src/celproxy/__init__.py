"""celproxy: 3D proxies for hand-drawn characters (Jain, Sheikh, Mahler and Hodgins, ACM TOG 2012).

The package is layered: interfaces (``cli``) → I/O (``celproxy.io``, the only code that touches files)
→ pipeline steps → the numeric core (``celproxy.core``: arrays in, arrays out).
"""

__version__ = "0.1.0"

from .core.camera import Camera, look_at, orthographic_project, view_rotation
from .core.drawing import DrawnSequence
from .core.markers import CHAINS, LIMBS, MARKERS, detect_profile
from .core.motion import Motion, forward_kinematics
from .core.skeleton import Skeleton
from .errors import CelproxyError, EstimationError, InputError

__all__ = [
    "__version__",
    "Camera", "look_at", "orthographic_project", "view_rotation",
    "DrawnSequence",
    "CHAINS", "LIMBS", "MARKERS", "detect_profile",
    "Motion", "forward_kinematics",
    "Skeleton",
    "CelproxyError", "EstimationError", "InputError",
]
