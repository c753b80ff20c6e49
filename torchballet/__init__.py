"""torchballet: learn a highly structured motion model and track arms in video.

A PyTorch re-creation and extension of Zhao, Wang and Shum, "Learning A Highly
Structured Motion Model for 3D Human Tracking".
"""

from torchballet.body import ArmBody, Camera, forward_kinematics, keypoints_2d
from torchballet.data import LabeledClip, MotionClip, load_amc
from torchballet.data.synthetic import synthetic_ballet, synthetic_ballet_clip
from torchballet.errors import TorchballetError

__version__ = "0.1.0"

__all__ = [
    "__version__",
    "ArmBody",
    "Camera",
    "forward_kinematics",
    "keypoints_2d",
    "MotionClip",
    "LabeledClip",
    "TorchballetError",
    "load_amc",
]
__all__ += ["synthetic_ballet", "synthetic_ballet_clip"]

from torchballet.learn import MotionModel, fit  # noqa: E402

__all__ += ["fit", "MotionModel"]
