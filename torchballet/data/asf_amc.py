"""Transition alias of the ASF/AMC reader (now in ``data.asf``, ``data.amc``, ``body.skeleton``).

Kept only while ``commands/learn.py`` and ``scripts/eval_track.py`` import from
here; import from :mod:`torchballet.data` instead.
"""

from torchballet.body.skeleton import ARM_JOINTS, AsfBone, AsfSkeleton, skeleton_fk
from torchballet.data.amc import AmcMotion, MocapSkeleton, load_amc, parse_amc
from torchballet.data.asf import body_from_asf, parse_asf

__all__ = [
    "AsfBone",
    "AsfSkeleton",
    "AmcMotion",
    "MocapSkeleton",
    "parse_asf",
    "parse_amc",
    "skeleton_fk",
    "load_amc",
    "body_from_asf",
    "ARM_JOINTS",
]
