"""Straight lifts for grasps the intersection sampler did not lift (the low-quality ones),
which the direct baseline lifts anyway."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..collision import Situation
from ..errors import KinematicsError
from ..foliation.constraints import object_width_along
from ..geometry import Transform
from ..kinematics import cartesian_path, translation
from ..motion import MotionPlanner
from ..scene import Scene

__all__ = ["straight_lift"]


def straight_lift(scene: Scene, data: pin.Data, motion: MotionPlanner, q_grasp: np.ndarray, grasp: Transform,
                  height_m: float) -> np.ndarray | None:
    """A straight-up Cartesian lift for a grasp the intersections did not lift (low-quality)."""
    try:
        path = cartesian_path(scene.robot, data, q_grasp, translation(dz=height_m))
    except KinematicsError:
        return None
    checker = motion.fresh_checker()
    checker.set_object(scene.object.parts, scene.object.name)
    checker.attach_object(grasp)
    checker.set_gripper_opening(min(object_width_along(scene.object.parts, grasp),
                                    scene.robot.gripper.max_opening_m if scene.robot.gripper else 1.0))
    checker.set_situation(Situation.HOLDING_LIFTED)
    return path if checker.is_path_valid(path[1:]) else None
