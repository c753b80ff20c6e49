"""Motion data: CMU ASF/AMC reader, synthetic ballet, clip containers."""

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

__all__ = ["MotionClip", "LabeledClip", "Segment"]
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
