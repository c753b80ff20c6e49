"""Data in: CMU ASF/AMC motion, synthetic ballet, clip containers, video frames."""

from torchballet.body.skeleton import AsfBone, AsfSkeleton, skeleton_fk
from torchballet.data.amc import AmcMotion, MocapSkeleton, load_amc, parse_amc
from torchballet.data.asf import body_from_asf, parse_asf
from torchballet.data.clip import LabeledClip, MotionClip, Segment
from torchballet.data.synthetic import (
    BALLET_GRAMMAR,
    POSE_NAMES,
    STANDARD_POSES,
    SyntheticBalletConfig,
    synthetic_ballet,
    synthetic_ballet_clip,
)
from torchballet.data.video import iter_frames, read_video

__all__ = ["MotionClip", "LabeledClip", "Segment", "read_video", "iter_frames"]
__all__ += [
    "load_amc",
    "parse_asf",
    "parse_amc",
    "skeleton_fk",
    "body_from_asf",
    "AsfBone",
    "AsfSkeleton",
    "AmcMotion",
    "MocapSkeleton",
]
__all__ += [
    "synthetic_ballet",
    "synthetic_ballet_clip",
    "SyntheticBalletConfig",
    "STANDARD_POSES",
    "POSE_NAMES",
    "BALLET_GRAMMAR",
]
