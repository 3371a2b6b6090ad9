"""regrasp: multi-modal planning on regrasping for stable manipulation.

A robot that cannot lift an object stably where it lies slides it along the table with
a grasp it can reach, lets go, re-grasps it near its centre of mass, then lifts it.

Data flow: scene and perception → grasp analysis → foliation → MDP → task planner ⇄
motion planner → plan. Start with `Scene.load(path)` and `Scene.make_checker()`.
"""

from __future__ import annotations

import coal as _coal  # noqa: F401  - loads libcoal.so before the compiled core

from .collision import CollisionChecker, Contact, ReferenceChecker, Situation
from .errors import InvalidArgumentError, KinematicsError, RegraspError, RobotModelError, SceneError
from .kinematics import IkSettings, cartesian_path, frame_jacobian, frame_pose, grasp_pose, solve_ik
from .robots import RobotModel, build_fetch, build_panda, load_robot
from .scene import Scene

__version__ = "0.1.0"

__all__ = [
    "CollisionChecker", "Contact", "IkSettings", "InvalidArgumentError", "KinematicsError", "ReferenceChecker",
    "RegraspError", "RobotModel", "RobotModelError", "Scene", "SceneError", "Situation", "__version__",
    "build_fetch", "build_panda", "cartesian_path", "frame_jacobian", "frame_pose", "grasp_pose", "load_robot",
    "solve_ik",
]
