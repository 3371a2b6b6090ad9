"""A simulated depth camera: ray casting against the scene's table, obstacles and object.

Camera convention (ROS optical frame): the camera pose is a world 4x4 whose z axis
points forward along the optical axis, x to the right of the image and y down. Pixel
(u, v) (column, row) looks along ``((u + 0.5 - cx) / f, (v + 0.5 - cy) / f, 1)`` in
the camera frame, with square pixels, ``f = (width/2) / tan(hfov/2)`` and the principal
point at the image centre. Depth is the z coordinate in the camera frame (m), as a
depth sensor reports it; the depth noise is Gaussian, along the ray.

The Fetch head camera is a PrimeSense Carmine (640 x 480, 57.5° x 45°), whose optical
frame is ``head_camera_rgb_optical_frame``; `default_camera_pose` takes that pose from
the robot's head FK once the integration provides it, and until then looks from
(0.1, 0, 1.4), above the robot base, at the object.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import trimesh

from ..errors import InvalidArgumentError
from ..geometry import Transform, finite_array, readonly_transform
from ..meshes import shape_mesh
from .clouds import PointCloud
from ..specs import Box, SceneSpec

log = logging.getLogger(__name__)

__all__ = [
    "DEFAULT_HEAD_EYE",
    "DepthCamera",
    "Observation",
    "SceneMesh",
    "default_camera_pose",
    "link_to_optical",
    "look_at",
    "render",
    "scene_mesh",
    "simulate_depth_camera",
]

DEFAULT_HEAD_EYE = (0.1, 0.0, 1.4)
"""World position (m) of the stand-in head camera: above the Fetch base, at head height."""

OBJECT_LABEL = -1
TABLE_LABEL = -2
NO_HIT_LABEL = -3


@dataclass(frozen=True, kw_only=True)
class DepthCamera:
    """Intrinsics and noise of a pinhole depth camera; defaults: Fetch's head camera.

    `hfov_rad` is the horizontal field of view; depths outside
    [min_range_m, max_range_m] read as no return; `depth_noise_m` is the standard
    deviation (m) of the Gaussian depth error.
    """

    width_px: int = 640
    height_px: int = 480
    hfov_rad: float = math.radians(57.5)
    min_range_m: float = 0.35
    max_range_m: float = 3.5
    depth_noise_m: float = 0.001

    def __post_init__(self) -> None:
        for name in ("width_px", "height_px"):
            value = getattr(self, name)
            if not (isinstance(value, (int, np.integer)) and 1 <= value <= 8192):
                raise InvalidArgumentError(name, "must be an integer in [1, 8192]", value=value)
        if not (0 < self.hfov_rad < math.pi):
            raise InvalidArgumentError("hfov_rad", "must lie in (0, π)", value=self.hfov_rad)
        if not (0 <= self.min_range_m < self.max_range_m) or not math.isfinite(self.max_range_m):
            raise InvalidArgumentError("max_range_m", "must be finite and exceed min_range_m >= 0",
                                       value=(self.min_range_m, self.max_range_m))
        if not (math.isfinite(self.depth_noise_m) and self.depth_noise_m >= 0):
            raise InvalidArgumentError("depth_noise_m", "must be a non-negative length (m)",
                                       value=self.depth_noise_m)

    @property
    def focal_px(self) -> float:
        return 0.5 * self.width_px / math.tan(0.5 * self.hfov_rad)

    def ray_directions(self) -> np.ndarray:
        """Un-normalised ray directions (H*W, 3) in the camera frame, z component 1, row-major."""
        f = self.focal_px
        u = (np.arange(self.width_px) + 0.5 - 0.5 * self.width_px) / f
        v = (np.arange(self.height_px) + 0.5 - 0.5 * self.height_px) / f
        uu, vv = np.meshgrid(u, v)
        return np.column_stack([uu.ravel(), vv.ravel(), np.ones(uu.size)])


def look_at(eye: Sequence[float], target: Sequence[float], up: Sequence[float] = (0.0, 0.0, 1.0)) -> Transform:
    """Optical-frame camera pose at `eye` looking at `target` (world, m), image up ≈ `up`."""
    eye_v = finite_array(eye, "eye", (3,))
    target_v = finite_array(target, "target", (3,))
    up_v = finite_array(up, "up", (3,))
    z = target_v - eye_v
    if np.linalg.norm(z) < 1e-9:
        raise InvalidArgumentError("target", "must differ from eye", value=target_v.tolist())
    z = z / np.linalg.norm(z)
    x = np.cross(z, up_v)
    if np.linalg.norm(x) < 1e-9:
        raise InvalidArgumentError("up", "must not be parallel to the viewing direction", value=up_v.tolist())
    x /= np.linalg.norm(x)
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = x, np.cross(z, x), z, eye_v
    return pose


def link_to_optical(link_pose: Transform) -> Transform:
    """Optical-frame pose (z forward, x right, y down) of a ROS camera link pose
    (x forward, y left, z up), e.g. ``head_camera_link`` → its optical frame."""
    link = readonly_transform(link_pose, "link_pose")
    rot = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    out = np.array(link)
    out[:3, :3] = link[:3, :3] @ rot
    return out


def default_camera_pose(target: Sequence[float], head_camera_pose: Transform | None = None, *,
                        frame: Literal["optical", "link"] = "optical",
                        eye: Sequence[float] = DEFAULT_HEAD_EYE) -> Transform:
    """The camera pose (optical convention) to observe a scene from.

    With `head_camera_pose` (the robot's head-camera pose from FK, already pointed at
    the object by the head controller) that pose is used, converted from a ROS link
    frame if `frame` is ``"link"``. Without it, a stand-in head at `eye` (default
    (0.1, 0, 1.4) m: above the Fetch base at head height) looks at `target` (world, m;
    e.g. the object's start position).
    """
    if head_camera_pose is not None:
        if frame == "link":
            return link_to_optical(head_camera_pose)
        if frame != "optical":
            raise InvalidArgumentError("frame", "must be 'optical' or 'link'", value=frame)
        return np.array(readonly_transform(head_camera_pose, "head_camera_pose"))
    return look_at(eye, target)


# ----------------------------------------------------------------------------- scene mesh


@dataclass(frozen=True, eq=False)
class SceneMesh:
    """All of a scene as one triangle mesh; `face_labels` names each face's owner:
    `OBJECT_LABEL` (-1), `TABLE_LABEL` (-2) or the obstacle's index in `scene.obstacles`."""

    mesh: trimesh.Trimesh
    face_labels: np.ndarray
    object_pose: Transform


def scene_mesh(scene: SceneSpec, object_pose: Transform | None = None) -> SceneMesh:
    """The scene's table, obstacles and object (at `object_pose`, default its start) as meshes."""
    pose = scene.object.start if object_pose is None else object_pose
    if pose is None:
        raise InvalidArgumentError("object_pose", "is required when the scene's object has no start pose")
    pose = readonly_transform(pose, "object_pose")
    parts: list[trimesh.Trimesh] = [shape_mesh(Box(size=scene.table.size), scene.table.pose, "scene.table")]
    labels = [TABLE_LABEL]
    for i, obstacle in enumerate(scene.obstacles):
        parts.append(shape_mesh(obstacle.shape, obstacle.pose, f"scene.obstacles[{i}].shape"))
        labels.append(i)
    for i, part in enumerate(scene.object.parts):
        parts.append(shape_mesh(part.shape, pose @ part.pose, f"scene.object.parts[{i}].shape"))
        labels.append(OBJECT_LABEL)
    face_labels = np.repeat(np.array(labels, dtype=np.int64), [len(m.faces) for m in parts])
    return SceneMesh(trimesh.util.concatenate(parts), face_labels, pose)


def cast_first(mesh: trimesh.Trimesh, origin: np.ndarray, unit: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First hit of each ray from `origin` along `unit` (N,3): triangle index (-1: miss)
    and distance (m). Uses Embree when embreex is installed, else trimesh's caster."""
    try:
        from embreex import rtcore_scene
        from embreex.mesh_construction import TriangleMesh
    except ImportError:
        log.info("embreex unavailable, using trimesh's pure-numpy ray caster")
        from trimesh.ray import ray_triangle

        tri_hit, ray_hit, loc = ray_triangle.RayMeshIntersector(mesh).intersects_id(
            np.broadcast_to(origin, unit.shape), unit, multiple_hits=False, return_locations=True)
        tri = np.full(len(unit), -1, dtype=np.int64)
        dist = np.full(len(unit), np.inf)
        tri[ray_hit] = tri_hit
        dist[ray_hit] = np.einsum("ij,ij->i", loc - origin, unit[ray_hit])
        return tri, dist
    # Embree works in float32: put the camera at the origin so precision is best near it.
    scene = rtcore_scene.EmbreeScene()
    TriangleMesh(scene=scene, vertices=(mesh.vertices - origin).astype(np.float32),
                 indices=np.asarray(mesh.faces, dtype=np.int32))
    out = scene.run(np.zeros(unit.shape, dtype=np.float32), unit.astype(np.float32), output=1)
    tri = np.asarray(out["primID"], dtype=np.int64)
    dist = np.where(tri >= 0, np.asarray(out["tfar"], dtype=float), np.inf)
    return tri, dist


@dataclass(frozen=True, eq=False)
class Observation:
    """What one depth image gives: the scene cloud (every return, the object included),
    the object's segment, the depth image (H, W) in m (NaN: no return) and the per-pixel
    owner label (see `SceneMesh`; `NO_HIT_LABEL` for none)."""

    scene_cloud: PointCloud
    object_cloud: PointCloud
    depth_m: np.ndarray
    labels: np.ndarray


_ROW_BLOCK = 8192
"""Rows per matrix product in `render` (see there)."""


def render(mesh: SceneMesh, camera_pose: Transform, rng: np.random.Generator, *,
           camera: DepthCamera = DepthCamera()) -> Observation:
    """Ray-cast one depth image of `mesh` from `camera_pose` (optical frame, world).

    Normals are the hit triangles' normals, turned to face the camera. Noise is drawn
    from `rng` only, so the same generator state gives the same clouds.
    """
    cam = readonly_transform(camera_pose, "camera_pose")
    if not isinstance(rng, np.random.Generator):
        raise InvalidArgumentError("rng", "must be a numpy.random.Generator", value=type(rng).__name__)
    dirs_cam = camera.ray_directions()
    # (H*W, 3) by (3, 3) in blocks of rows: in one call OpenBLAS splits the product over
    # threads, whose hand-offs on a busy 2-core machine cost 15x the arithmetic (0.15 s per
    # image); a block this small runs on the calling thread, with the very same bits.
    rot_t = cam[:3, :3].T
    dirs = np.concatenate([dirs_cam[i:i + _ROW_BLOCK] @ rot_t for i in range(0, len(dirs_cam), _ROW_BLOCK)])
    unit = dirs / np.linalg.norm(dirs, axis=1, keepdims=True)
    tri_all, dist_all = cast_first(mesh.mesh, cam[:3, 3], unit)
    n_px = camera.width_px * camera.height_px
    depth = np.full(n_px, np.nan)
    labels = np.full(n_px, NO_HIT_LABEL, dtype=np.int64)
    ray = np.nonzero(tri_all >= 0)[0]
    tri = tri_all[ray]
    z = dist_all[ray] / np.linalg.norm(dirs[ray], axis=1)  # dirs have unit z in the camera frame
    noisy = z + rng.normal(0.0, camera.depth_noise_m, len(z)) if camera.depth_noise_m > 0 else z
    ok = (noisy >= camera.min_range_m) & (noisy <= camera.max_range_m)
    ray, tri, noisy = ray[ok], tri[ok], noisy[ok]
    depth[ray] = noisy
    labels[ray] = mesh.face_labels[tri]
    points = cam[:3, 3] + dirs[ray] * noisy[:, None]
    normals = np.asarray(mesh.mesh.face_normals[tri], dtype=float)
    flip = np.einsum("ij,ij->i", normals, unit[ray]) > 0
    normals[flip] *= -1
    is_obj = mesh.face_labels[tri] == OBJECT_LABEL
    scene_cloud = PointCloud(points, normals, cam, None)
    object_cloud = PointCloud(points[is_obj], normals[is_obj], cam, mesh.object_pose)
    shape = (camera.height_px, camera.width_px)
    log.debug("rendered %d returns, %d on the object", len(points), int(is_obj.sum()))
    return Observation(scene_cloud, object_cloud, depth.reshape(shape), labels.reshape(shape))


def simulate_depth_camera(scene: SceneSpec, camera_pose: Transform, rng: np.random.Generator, *,
                          camera: DepthCamera = DepthCamera(),
                          object_pose: Transform | None = None) -> Observation:
    """One simulated depth image of `scene` with its object at `object_pose` (default: start).

    The object cloud is the returns whose ray hit the object first (a perfect
    segmentation) and carries `object_pose`; both clouds carry `camera_pose`.
    """
    return render(scene_mesh(scene, object_pose), camera_pose, rng, camera=camera)
