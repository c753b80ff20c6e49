"""Motion data: CMU ASF/AMC reader, synthetic ballet, clip containers."""

from torchballet.data.clip import LabeledClip, MotionClip, Segment

__all__ = ["MotionClip", "LabeledClip", "Segment"]
