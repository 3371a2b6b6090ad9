"""Perception: what the robot knows of the object, from the camera to a grasp set and a COM.

The planner never reads the object's true geometry or mass distribution: it sees the
object as point clouds and asks two predictors about them. Read in data-flow order:

- `camera`: the simulated head depth camera (`DepthCamera`, `simulate_depth_camera`,
  `default_camera_pose`): a scene in, a scene cloud and the object's segment out.
- `clouds`: the cloud types (`PointCloud`, `Plane`), cloud files, normals and the table
  plane under the object.
- `completion`: table completion (`complete_on_table` → `CompletedShape`), the
  paper's "imaginary table point cloud" that fills the occluded back of the object.
- `predictors`: the `GraspPredictor` and `ComPredictor` interfaces, `Grasps`,
  `GripperGeometry`, the default COM predictor (`TableCompletionComPredictor`) and the
  oracle ones; `antipodal`: the default grasp predictor (`AntipodalGraspPredictor`).
- `object_model`: the completed cloud as a collision shape (`build_object_model`).
- `visibility` and `registration`: whether an obstacle hid part of the object, and the
  planar ICP that finds the object again after a slide.

Frames: all clouds are in the world frame (m); predictors work in the world frame and
convert their grasp poses once, ``T_object_grasp = inverse(object_pose) @ T_world_grasp``
(`Grasps.from_world`); `Grasps.in_world` goes back. Grasp quality (the torque a grasp
carries) is `regrasp.grasps`.
"""

from __future__ import annotations

from .antipodal import AntipodalGraspPredictor, AntipodalSettings, pads_seat
from .camera import DepthCamera, default_camera_pose, simulate_depth_camera
from .clouds import Plane, PointCloud, estimate_normals, estimate_table_plane, table_plane_from_spec
from .completion import CompletedShape, complete_on_table
from .predictors import (ComPredictor, GraspPredictor, Grasps, GripperGeometry, OracleComPredictor,
                         TableCompletionComPredictor, flipped, grasps_from_contact_graspnet, true_center_of_mass,
                         world_to_object)

__all__ = [
    "AntipodalGraspPredictor", "AntipodalSettings", "ComPredictor", "CompletedShape", "DepthCamera", "GraspPredictor",
    "Grasps", "GripperGeometry", "OracleComPredictor", "Plane", "PointCloud", "TableCompletionComPredictor",
    "complete_on_table", "default_camera_pose", "estimate_normals", "estimate_table_plane", "flipped",
    "grasps_from_contact_graspnet", "simulate_depth_camera", "table_plane_from_spec", "true_center_of_mass",
    "world_to_object", "pads_seat",
]
