"""Body model: kinematics, scaled orthographic camera, cylinder projection."""

from torchballet.body.camera import Camera, keypoints_2d, project_points
from torchballet.body.kinematics import ArmBody, euler_xyz, forward_kinematics
from torchballet.body.projection import (
    LIMB_NAMES,
    LimbProjection,
    limb_radii,
    project_limbs,
    torso_lines,
)

__all__ = ["ArmBody", "Camera", "keypoints_2d", "project_points", "forward_kinematics", "euler_xyz"]
__all__ += ["LIMB_NAMES", "LimbProjection", "limb_radii", "project_limbs", "torso_lines"]
