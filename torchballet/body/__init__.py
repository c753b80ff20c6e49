"""Body model: arm kinematics, ASF skeletons, scaled orthographic camera, cylinder projection."""

from torchballet.body.camera import Camera, keypoints_2d, project_points
from torchballet.body.kinematics import ArmBody, euler_xyz, forward_kinematics
from torchballet.body.projection import (
    LIMB_NAMES,
    LimbProjection,
    limb_radii,
    project_limbs,
    torso_lines,
)
from torchballet.body.skeleton import AsfBone, AsfSkeleton, body_from_skeleton, skeleton_fk

__all__ = ["ArmBody", "Camera", "keypoints_2d", "project_points", "forward_kinematics", "euler_xyz"]
__all__ += ["LIMB_NAMES", "LimbProjection", "limb_radii", "project_limbs", "torso_lines"]
__all__ += ["AsfBone", "AsfSkeleton", "body_from_skeleton", "skeleton_fk"]
