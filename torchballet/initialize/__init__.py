"""First-frame initialisation: the dancer's camera and first pose, before tracking.

:func:`initialize` finds them in one frame without user input (the segmentation
score, see :mod:`~torchballet.initialize.automatic`): the camera by a template search
(:mod:`~torchballet.initialize.camera_search`), the arms among the learned poses
(:mod:`~torchballet.initialize.pose_search`), then gradient refinement
(:mod:`~torchballet.initialize.refine`). :func:`initialize_from_keypoints` fits clicked
or detected 2-D keypoints instead (:mod:`~torchballet.initialize.keypoints`). Both
return an :class:`Initialization`.

The tracker does not need this package (it takes initial angles); the names are also
reachable as ``torchballet.track.initialize`` and so on, imported on first use.
"""

from torchballet.initialize._silhouette import foreground_logit
from torchballet.initialize.automatic import initialize
from torchballet.initialize.config import InitConfig
from torchballet.initialize.keypoints import initialize_from_keypoints
from torchballet.initialize.pose_search import candidate_poses
from torchballet.initialize.result import Initialization

__all__ = [
    "InitConfig",
    "Initialization",
    "initialize",
    "initialize_from_keypoints",
    "candidate_poses",
    "foreground_logit",
]
