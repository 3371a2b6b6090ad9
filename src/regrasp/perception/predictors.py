"""The predictors' interfaces and the defaults for the centre of mass: grasps and a COM from clouds.

- A `GraspPredictor` ``(scene_cloud, object_cloud) -> Grasps`` proposes parallel-jaw
  grasps. `Grasps.poses` are poses of the grasp frame **in the object frame**, so they
  stay valid after the object slides. The default is `AntipodalGraspPredictor`
  (`regrasp.perception.antipodal`); `grasps_from_contact_graspnet` adapts a learned one.
- A `ComPredictor` ``(object_cloud, table_plane) -> (3,)`` estimates the centre of mass
  in the **world frame**; `world_to_object` moves it into the object frame.

`TableCompletionComPredictor` (the default) completes the partial view with the table,
as the paper's "imaginary table point cloud" (`complete_on_table`), and returns the
uniform-density centroid of that solid. `OracleComPredictor` and `true_center_of_mass`
know the truth, for benchmarks and checkers only.

The grasp frame is Fetch's ``gripper_link``: origin midway between the finger pads,
x along the fingers (the approach, from the palm toward the fingertips), the fingers
close along y, z = x × y. `GripperGeometry` holds the jaw's dimensions in that frame.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from ..errors import InvalidArgumentError
from ..geometry import Transform, finite_array, invert, readonly_transform
from ..specs import Box, Cylinder, Mesh, ObjectSpec, Sphere, TriangleMesh
from .clouds import Plane, PointCloud
from .completion import complete_on_table

log = logging.getLogger(__name__)

__all__ = [
    "ComPredictor",
    "GraspPredictor",
    "Grasps",
    "GripperGeometry",
    "OracleComPredictor",
    "TableCompletionComPredictor",
    "flipped",
    "grasps_from_contact_graspnet",
    "true_center_of_mass",
    "world_to_object",
]


@dataclass(frozen=True, eq=False)
class Grasps:
    """K parallel-jaw grasps: `poses` (K,4,4) of the grasp frame in the object frame,
    `widths` (K,) distance between the contacts (m), `scores` (K,) in [0, 1] (higher is
    better; the predictor's own confidence, not the torque quality)."""

    poses: np.ndarray
    widths: np.ndarray
    scores: np.ndarray

    def __post_init__(self) -> None:
        poses = np.asarray(self.poses, dtype=float)
        if poses.size == 0:
            poses = poses.reshape(0, 4, 4)
        poses = finite_array(poses, "poses", (None, 4, 4))
        k = len(poses)
        widths = finite_array(np.asarray(self.widths, dtype=float).reshape(-1), "widths", (k,))
        scores = finite_array(np.asarray(self.scores, dtype=float).reshape(-1), "scores", (k,))
        if np.any(widths < 0):
            raise InvalidArgumentError("widths", "must be non-negative")
        if np.any((scores < 0) | (scores > 1)):
            raise InvalidArgumentError("scores", "must lie in [0, 1]")
        if k:
            rot = poses[:, :3, :3]
            err = np.abs(np.einsum("kji,kjl->kil", rot, rot) - np.eye(3)).max()
            if err > 1e-6:
                raise InvalidArgumentError("poses", "rotations must be orthonormal", value=float(err))
        object.__setattr__(self, "poses", poses)
        object.__setattr__(self, "widths", widths)
        object.__setattr__(self, "scores", scores)

    def __len__(self) -> int:
        return int(self.poses.shape[0])

    @classmethod
    def empty(cls) -> Grasps:
        return cls(np.zeros((0, 4, 4)), np.zeros(0), np.zeros(0))

    @classmethod
    def from_world(cls, world_poses: np.ndarray, object_pose: Transform, widths: np.ndarray,
                   scores: np.ndarray) -> Grasps:
        """Grasps from world-frame grasp poses (K,4,4) of an object observed at `object_pose`."""
        t_obj_world = invert(readonly_transform(object_pose, "object_pose"))
        poses = np.einsum("ij,kjl->kil", t_obj_world, np.asarray(world_poses, dtype=float).reshape(-1, 4, 4))
        return cls(poses, widths, scores)

    def in_world(self, object_pose: Transform) -> np.ndarray:
        """World poses (K,4,4) of the grasp frames with the object at `object_pose`."""
        return np.einsum("ij,kjl->kil", readonly_transform(object_pose, "object_pose"), self.poses)

    def take(self, index: np.ndarray) -> Grasps:
        """The grasps at the given indices or boolean mask, in that order."""
        return Grasps(self.poses[index], self.widths[index], self.scores[index])


def flipped(grasps: Grasps) -> Grasps:
    """The same grasps turned 180° about their approach axis (y and z negated): the same
    physical grasp for a symmetric jaw, another wrist configuration for the arm."""
    return Grasps(flipped_poses(grasps.poses), grasps.widths, grasps.scores)


def flipped_poses(poses: np.ndarray) -> np.ndarray:
    """(K,4,4) grasp frames turned 180° about their approach axis (y and z negated)."""
    out = np.array(poses)
    out[:, :3, 1:3] *= -1
    return out


def world_to_object(point_world: np.ndarray, object_pose: Transform) -> np.ndarray:
    """A world point (3,) expressed in the object frame of an object at `object_pose`."""
    p = finite_array(point_world, "point_world", (3,))
    t: np.ndarray = invert(readonly_transform(object_pose, "object_pose"))
    return t[:3, :3] @ p + t[:3, 3]


@dataclass(frozen=True, kw_only=True)
class GripperGeometry:
    """A parallel-jaw gripper as three boxes in the grasp frame (m); defaults: Fetch.

    The pads are the inner faces of the fingers, at y = ±opening/2; each finger spans
    x in [finger_tip_x_m - finger_length_m, finger_tip_x_m], y outward by
    finger_thickness_m, z within ±finger_height_m/2. The palm (``gripper_link``'s body)
    spans x in [palm_front_x_m - palm_depth_m, palm_front_x_m]. Fetch numbers come from
    the collision meshes of rtb-data 1.1.0 (fingers 60 x 14.4 x 26.4 mm, tips at +31 mm;
    body front at -32 mm, 122 x 126 x 80 mm).
    """

    max_opening_m: float = 0.10
    width_margin_m: float = 0.005
    finger_tip_x_m: float = 0.031
    finger_length_m: float = 0.060
    finger_thickness_m: float = 0.0144
    finger_height_m: float = 0.0264
    palm_front_x_m: float = -0.032
    palm_depth_m: float = 0.122
    palm_width_m: float = 0.126
    palm_height_m: float = 0.080

    def __post_init__(self) -> None:
        for name in ("max_opening_m", "finger_length_m", "finger_thickness_m", "finger_height_m",
                     "palm_depth_m", "palm_width_m", "palm_height_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InvalidArgumentError(name, "must be a positive finite length (m)", value=value)
        if not (0 <= self.width_margin_m < self.max_opening_m):
            raise InvalidArgumentError("width_margin_m", "must lie in [0, max_opening_m)",
                                       value=self.width_margin_m)
        if self.palm_front_x_m >= self.finger_tip_x_m:
            raise InvalidArgumentError("palm_front_x_m", "must lie behind the fingertips",
                                       value=self.palm_front_x_m)

    @property
    def max_grasp_width_m(self) -> float:
        """Widest object span (m) the jaw closes on: the opening less the margin."""
        return self.max_opening_m - self.width_margin_m

    def boxes(self, opening_m: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Centres (3,3) and half-extents (3,3) of the two fingers and the palm, in the
        grasp frame, with the fingers `opening_m` apart (default: fully open)."""
        opening = self.max_opening_m if opening_m is None else float(opening_m)
        if not (0 <= opening <= self.max_opening_m):
            raise InvalidArgumentError("opening_m", f"must lie in [0, {self.max_opening_m}]", value=opening)
        fx = self.finger_tip_x_m - 0.5 * self.finger_length_m
        fy = 0.5 * opening + 0.5 * self.finger_thickness_m
        centres = np.array([[fx, fy, 0.0], [fx, -fy, 0.0],
                            [self.palm_front_x_m - 0.5 * self.palm_depth_m, 0.0, 0.0]])
        half = 0.5 * np.array([[self.finger_length_m, self.finger_thickness_m, self.finger_height_m]] * 2
                              + [[self.palm_depth_m, self.palm_width_m, self.palm_height_m]])
        return centres, half


# ----------------------------------------------------------------------------- protocols


@runtime_checkable
class GraspPredictor(Protocol):
    """Proposes grasps from a scene cloud and the segmented object cloud.

    ``scene_cloud`` is everything the camera saw (object included), ``object_cloud``
    the object's segment; both in the world frame (m), carrying `camera_pose`, and the
    object cloud carries `object_pose`. Returns `Grasps` in the object frame (Fetch
    ``gripper_link`` convention, see the module docstring); an empty `Grasps` when there
    is none, never None.

    Wrapping Contact-GraspNet: it takes the scene cloud in the *camera* frame
    (``inverse(camera_pose) @ points``, metres, optical z forward; its default depth
    filter keeps z in [0.2, 1.8] m) and optionally the object's segment
    (``local_regions``/``filter_grasps``), and returns per segment grasps (K,4,4) in the
    camera frame for the Panda hand: z = approach, x = closing (baseline) direction,
    origin at the hand base ``gripper_depth`` (0.1034 m) behind the point between the
    fingertips; plus scores in [0, 1] and opening widths (m). Convert each with
    ``T_world_grasp = camera_pose @ T_cam_cgn @ T_cgn_fetch``, where ``T_cgn_fetch`` has
    rotation columns ``[e_z, e_x, e_y]`` (Fetch x = approach, y = closing) and
    translation ``(0, 0, gripper_depth)``, clip widths to
    ``GripperGeometry.max_grasp_width_m`` (drop wider ones), then
    ``Grasps.from_world(T_world_grasp, object_cloud.object_pose, widths, scores)``;
    `grasps_from_contact_graspnet` does exactly this.
    """

    def __call__(self, scene_cloud: PointCloud, object_cloud: PointCloud) -> Grasps: ...


@runtime_checkable
class ComPredictor(Protocol):
    """Estimates the object's centre of mass (3,) in the world frame (m).

    ``object_cloud`` is the segmented object in the world frame; ``table_plane`` the
    support plane it rests on (`table_plane_from_spec`). The planner converts the answer
    to the object frame with `world_to_object` and the cloud's `object_pose`.

    Wrapping a learned COM network: express the cloud in a gravity-aligned frame centred
    on its centroid (subtract the centroid; z = table normal, heights above the table),
    resample to the network's point count with a seeded generator, run it, and map its
    output (metres, same frame) back by adding the centroid. Networks trained on
    complete shapes should see the table-completed cloud (`complete_on_table`).
    """

    def __call__(self, object_cloud: PointCloud, table_plane: Plane) -> np.ndarray: ...


def grasps_from_contact_graspnet(cgn_poses_cam: np.ndarray, scores: np.ndarray, widths: np.ndarray,
                                 camera_pose: Transform, object_pose: Transform, *,
                                 gripper_depth_m: float = 0.1034,
                                 gripper: GripperGeometry | None = None) -> Grasps:
    """Contact-GraspNet's grasps (K,4,4, camera frame, Panda hand: z approach, x closing,
    origin `gripper_depth_m` behind the fingertips' midpoint) as Fetch `Grasps` in the
    object frame. Grasps wider than the gripper's `max_grasp_width_m` are dropped;
    scores are clipped to [0, 1]."""
    gripper = gripper or GripperGeometry()
    cgn = finite_array(np.asarray(cgn_poses_cam, dtype=float).reshape(-1, 4, 4), "cgn_poses_cam", (None, 4, 4))
    k = len(cgn)
    widths_v = finite_array(np.asarray(widths, dtype=float).reshape(-1), "widths", (k,))
    scores_v = np.clip(finite_array(np.asarray(scores, dtype=float).reshape(-1), "scores", (k,)), 0.0, 1.0)
    cgn_to_fetch = np.eye(4)
    cgn_to_fetch[:3, :3] = [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]  # columns: e_z, e_x, e_y
    cgn_to_fetch[2, 3] = gripper_depth_m
    world = np.einsum("ij,kjl->kil", readonly_transform(camera_pose, "camera_pose"), cgn @ cgn_to_fetch)
    keep = widths_v <= gripper.max_grasp_width_m
    return Grasps.from_world(world[keep], object_pose, widths_v[keep], scores_v[keep])


# ----------------------------------------------------------------------------- true COM


def _part_centroid_local(shape: object) -> np.ndarray:
    """Volume centroid (3,) of a shape in its own pose frame."""
    if isinstance(shape, (Box, Cylinder, Sphere)):
        return np.zeros(3)
    if isinstance(shape, Mesh):
        import trimesh

        try:
            mesh = trimesh.load(str(shape.file), force="mesh")
        except Exception as exc:  # trimesh raises many types for unreadable files
            raise InvalidArgumentError("part.shape.file", f"cannot be loaded as a mesh ({exc})",
                                       value=str(shape.file)) from None
        mesh.apply_transform(np.diag([*np.broadcast_to(shape.scale, 3), 1.0]))
        return np.asarray(mesh.center_mass, dtype=float)
    if isinstance(shape, TriangleMesh):
        import trimesh

        return np.asarray(trimesh.Trimesh(vertices=shape.vertices, faces=shape.faces, process=False).center_mass,
                          dtype=float)
    raise InvalidArgumentError("part.shape", "unknown shape type", value=type(shape).__name__)


def true_center_of_mass(obj: ObjectSpec) -> np.ndarray:
    """The true centre of mass (3,) in the object frame (m), from the parts' masses.

    Each part's mass sits at its volume centroid (a mesh part's via trimesh). Only
    checkers, simulators and oracles may call this: planners see the object through clouds.
    """
    if not obj.parts:
        raise InvalidArgumentError("obj.parts", "must contain at least one part")
    masses = np.array([p.mass for p in obj.parts], dtype=float)
    if np.any(masses < 0) or masses.sum() <= 0:
        raise InvalidArgumentError("obj.parts[*].mass", "must be non-negative with a positive total",
                                   value=masses.tolist())
    centres = np.array([p.pose[:3, :3] @ _part_centroid_local(p.shape) + p.pose[:3, 3] for p in obj.parts])
    return masses @ centres / masses.sum()


# ----------------------------------------------------------------------------- COM predictors


@dataclass(frozen=True, kw_only=True)
class TableCompletionComPredictor:
    """Default `ComPredictor`: the uniform-density centroid of the table-completed cloud.

    `cell_m` is the footprint grid's cell size (m). Right for uniform objects; an object
    of uneven density (a hammer's steel head) is off by its density moment.
    """

    cell_m: float = 0.004
    min_height_m: float = 0.002

    def __post_init__(self) -> None:
        if not (math.isfinite(self.cell_m) and self.cell_m > 0):
            raise InvalidArgumentError("cell_m", "must be a positive length (m)", value=self.cell_m)

    def __call__(self, object_cloud: PointCloud, table_plane: Plane) -> np.ndarray:
        shape = complete_on_table(object_cloud, table_plane, cell_m=self.cell_m, min_height_m=self.min_height_m)
        com = shape.centroid_world()
        log.debug("completed %d cells, volume %.3g m^3, COM %s", int(shape.mask.sum()), shape.volume_m3, com)
        return com


class OracleComPredictor:
    """A `ComPredictor` that knows the answer: the true COM (world, m) plus seeded isotropic
    Gaussian noise of `sigma_m` per axis, drawn anew on each call from the injected `rng`.

    For benchmarks that separate planning from perception; the clouds are ignored. Each
    call's error is a fresh draw (`independent_errors`): the closed loop averages the
    calls of its looks (`regrasp.com_belief`).
    """

    independent_errors = True

    def __init__(self, true_com_world: np.ndarray, sigma_m: float = 0.005, *,
                 rng: np.random.Generator) -> None:
        self.true_com_world = finite_array(true_com_world, "true_com_world", (3,))
        if not (math.isfinite(sigma_m) and sigma_m >= 0):
            raise InvalidArgumentError("sigma_m", "must be a non-negative length (m)", value=sigma_m)
        if not isinstance(rng, np.random.Generator):
            raise InvalidArgumentError("rng", "must be a numpy.random.Generator", value=type(rng).__name__)
        self.sigma_m = float(sigma_m)
        self._rng = rng

    def __call__(self, object_cloud: PointCloud, table_plane: Plane) -> np.ndarray:
        return self.true_com_world + self._rng.normal(0.0, self.sigma_m, 3)
