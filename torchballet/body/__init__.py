"""Body model: kinematics, scaled orthographic camera, cylinder projection."""

from torchballet.body.camera import Camera, keypoints_2d, project_points
from torchballet.body.kinematics import ArmBody, euler_xyz, forward_kinematics

__all__ = ["ArmBody", "Camera", "keypoints_2d", "project_points", "forward_kinematics", "euler_xyz"]
