"""torchballet: learn a highly structured motion model and track arms in video.

A PyTorch re-creation and extension of Zhao, Wang and Shum, "Learning A Highly
Structured Motion Model for 3D Human Tracking".

The main entry points::

    model = torchballet.fit_clips(clips)                 # learn from motion capture
    lik = torchballet.ImageLikelihood(body, camera)      # score poses in video frames
    result = torchballet.Tracker(model, lik).track(video, init_angles)
    result.save("out/")                                  # track.npz, track.json
"""

from torchballet.body import ArmBody, Camera, forward_kinematics, keypoints_2d
from torchballet.data import LabeledClip, MotionClip, load_amc
from torchballet.data.synthetic import synthetic_ballet, synthetic_ballet_clip
from torchballet.data.video import iter_frames, read_video
from torchballet.errors import (
    ConfigError,
    InitializationError,
    NotFittedError,
    ParseError,
    ShapeError,
    TorchballetError,
    ValueRangeError,
)
from torchballet.learn import MotionModel, fit, fit_clips
from torchballet.likelihood import AngleLikelihood, ImageLikelihood, ImageLikelihoodConfig
from torchballet.render.io import write_video
from torchballet.track import MixtureConfig, Tracker, TrackResult

__version__ = "0.1.0"

__all__ = [
    "__version__",
    # learn
    "MotionModel",
    "fit",
    "fit_clips",
    # data
    "MotionClip",
    "LabeledClip",
    "load_amc",
    "synthetic_ballet",
    "synthetic_ballet_clip",
    "read_video",
    "iter_frames",
    "write_video",
    # body
    "ArmBody",
    "Camera",
    "forward_kinematics",
    "keypoints_2d",
    # track
    "Tracker",
    "TrackResult",
    "MixtureConfig",
    "ImageLikelihood",
    "ImageLikelihoodConfig",
    "AngleLikelihood",
    # errors
    "TorchballetError",
    "ConfigError",
    "InitializationError",
    "NotFittedError",
    "ParseError",
    "ShapeError",
    "ValueRangeError",
]
