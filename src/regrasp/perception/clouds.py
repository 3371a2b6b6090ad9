"""Point clouds: the types the camera hands the planner, their files, and the table under them.

A cloud is points (N, 3) in the world frame (m). `PointCloud` carries them with optional
normals, the `camera_pose` it was taken from (optical frame: z forward, x right, y down)
and, for a segmented object, the `object_pose` at which it was observed: the robot knows
where it segmented the object (for a sample scene, ``object.start``). `Plane` is the
table top a cloud rests on (`table_plane_from_spec`, or `estimate_table_plane` from the
scene cloud); `estimate_normals` gives a cloud without normals some.

Files are PLY (ASCII or binary, read with trimesh; only the vertex positions are used)
or NumPy `.npy` (an (N, 3) real array, read without pickle): `read_cloud`, `write_ply`
(what `regrasp observe` writes). Every check here raises `InvalidArgumentError` naming
the cloud, so `regrasp.io` can turn it into a `SceneError` at the field's JSON pointer.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from ..errors import InvalidArgumentError
from ..geometry import Transform, finite_array, readonly_transform, real_array
from ..specs import TableSpec

log = logging.getLogger(__name__)

__all__ = ["CLOUD_SUFFIXES", "MAX_CLOUD_POINTS", "MIN_CLOUD_POINTS", "Plane", "PointCloud", "as_cloud",
           "estimate_normals", "estimate_table_plane", "read_cloud", "table_plane_from_spec", "write_ply"]

CLOUD_SUFFIXES: tuple[str, ...] = (".ply", ".npy")
MIN_CLOUD_POINTS = 50
"""Fewest points of a segmented object cloud: table completion and grasp prediction
need the object's outline; fewer points mean the segment is a fragment or noise."""
MAX_CLOUD_POINTS = 2_000_000
"""Most points accepted (a 640x480 view has 307,200 pixels; more is not one view)."""


def as_cloud(value: object, name: str = "cloud") -> np.ndarray:
    """`value` as a read-only (N, 3) float64 array of finite points, MIN..MAX points."""
    raw = real_array(value, name)  # the library's one real-dtype check (no complex, strings, booleans)
    if raw.ndim != 2 or raw.shape[1] != 3:
        raise InvalidArgumentError(name, "must be a list of [x, y, z] points (shape (N, 3))", value=raw.shape)
    n = raw.shape[0]
    if not MIN_CLOUD_POINTS <= n <= MAX_CLOUD_POINTS:
        raise InvalidArgumentError(name, f"must have {MIN_CLOUD_POINTS} to {MAX_CLOUD_POINTS} points", value=n)
    points = np.array(raw, dtype=np.float64)
    bad = ~np.isfinite(points).all(axis=1)
    if bad.any():
        raise InvalidArgumentError(name, f"point {int(np.argmax(bad))} is not finite",
                                   value=points[int(np.argmax(bad))].tolist())
    points.setflags(write=False)
    return points


def read_cloud(path: str | Path, name: str = "cloud") -> np.ndarray:
    """The points of a PLY or `.npy` file, checked as `as_cloud` checks them."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in CLOUD_SUFFIXES:
        kinds = ", ".join(s[1:].upper() for s in CLOUD_SUFFIXES)
        raise InvalidArgumentError(name, f"unsupported cloud file type (allowed: {kinds})", value=path.suffix)
    if suffix == ".npy":
        try:
            data = np.load(path, allow_pickle=False)
        except (OSError, ValueError, EOFError) as exc:
            raise InvalidArgumentError(name, f"cannot read {path} as a .npy array ({exc})") from None
        return as_cloud(data, name)
    import trimesh  # noqa: PLC0415 - only for PLY clouds

    try:
        loaded = trimesh.load(str(path), file_type="ply", process=False)
    except Exception as exc:  # trimesh raises many types for bad files  # noqa: BLE001
        raise InvalidArgumentError(name, f"cannot read {path} as PLY ({type(exc).__name__}: {exc})") from None
    vertices = getattr(loaded, "vertices", None)
    if vertices is None:
        raise InvalidArgumentError(name, f"{path} holds no vertices", value=type(loaded).__name__)
    return as_cloud(vertices, name)


def write_ply(points: np.ndarray, path: str | Path) -> Path:
    """Write points as an ASCII PLY (one `x y z` vertex a line, shortest round-trip floats)."""
    pts = as_cloud(points, "points")
    path = Path(path)
    header = ("ply\nformat ascii 1.0\ncomment written by regrasp\n"
              f"element vertex {len(pts)}\nproperty double x\nproperty double y\nproperty double z\nend_header\n")
    body = "".join(f"{x!r} {y!r} {z!r}\n" for x, y, z in pts.tolist())
    path.write_text(header + body, encoding="ascii")
    return path


@dataclass(frozen=True, eq=False)
class Plane:
    """A plane through `point` (m, world) with unit `normal` (pointing away from the support)."""

    point: np.ndarray
    normal: np.ndarray

    def __post_init__(self) -> None:
        point = finite_array(self.point, "point", (3,))
        normal = np.array(finite_array(self.normal, "normal", (3,)))
        norm = float(np.linalg.norm(normal))
        if norm < 1e-9:
            raise InvalidArgumentError("normal", "must be non-zero", value=normal.tolist())
        normal /= norm
        normal.setflags(write=False)
        object.__setattr__(self, "point", point)
        object.__setattr__(self, "normal", normal)

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Height (m) of each point (N,3) above the plane, along its normal."""
        return (np.asarray(points, dtype=float) - self.point) @ self.normal


def table_plane_from_spec(table: TableSpec) -> Plane:
    """The table-top plane of a level table: through the top face, normal world +z."""
    centre = np.asarray(table.pose[:3, 3], dtype=float)
    return Plane(np.array([centre[0], centre[1], table.top_height]), np.array([0.0, 0.0, 1.0]))


@dataclass(frozen=True, eq=False)
class PointCloud:
    """Points (N,3) in the world frame (m), optional unit normals (N,3) facing the camera.

    `camera_pose` is the world pose of the camera that took the cloud (optical frame:
    z forward, x right, y down); `object_pose` the world pose of the object frame when
    the cloud was taken, for a segmented object cloud (None for a scene cloud).
    """

    points: np.ndarray
    normals: np.ndarray | None = None
    camera_pose: Transform | None = None
    object_pose: Transform | None = None

    def __post_init__(self) -> None:
        points = finite_array(self.points, "points", (None, 3))
        object.__setattr__(self, "points", points)
        if self.normals is not None:
            normals = finite_array(self.normals, "normals", (len(points), 3))
            object.__setattr__(self, "normals", normals)
        if self.camera_pose is not None:
            object.__setattr__(self, "camera_pose", readonly_transform(self.camera_pose, "camera_pose"))
        if self.object_pose is not None:
            object.__setattr__(self, "object_pose", readonly_transform(self.object_pose, "object_pose"))

    def __len__(self) -> int:
        return int(self.points.shape[0])

    def select(self, mask_or_index: np.ndarray) -> PointCloud:
        """The sub-cloud of the given boolean mask or indices (same poses)."""
        normals = None if self.normals is None else self.normals[mask_or_index]
        return PointCloud(self.points[mask_or_index], normals, self.camera_pose, self.object_pose)


def estimate_normals(cloud: PointCloud, k: int = 12) -> np.ndarray:
    """Unit normals (N,3) by PCA over the `k` nearest neighbours, turned toward the camera
    (or away from the cloud's centroid when the cloud has no camera pose)."""
    pts = cloud.points
    if len(pts) < 3:
        raise InvalidArgumentError("cloud", "needs at least 3 points to estimate normals", value=len(pts))
    k = min(k, len(pts))
    _, idx = cKDTree(pts).query(pts, k=k)
    nb = pts[idx] - pts[idx].mean(axis=1, keepdims=True)
    _, vecs = np.linalg.eigh(np.einsum("nki,nkj->nij", nb, nb))
    normals = vecs[:, :, 0]
    view = (cloud.camera_pose[:3, 3] - pts) if cloud.camera_pose is not None else (pts - pts.mean(axis=0))
    normals[np.einsum("ij,ij->i", normals, view) < 0] *= -1
    return normals


def estimate_table_plane(scene_cloud: PointCloud, object_cloud: PointCloud, *, radius_m: float = 0.3,
                         bin_m: float = 0.002) -> Plane:
    """The support plane under the object, from the scene cloud: the densest height bin
    of up-facing non-object points within `radius_m` (horizontally) of the object and no
    higher than its lowest point (+1 cm). The normal is world up (gravity is known)."""
    obj = object_cloud.points
    if len(obj) == 0:
        raise InvalidArgumentError("object_cloud", "is empty")
    centre = obj.mean(axis=0)
    pts = scene_cloud.points
    near = np.linalg.norm(pts[:, :2] - centre[:2], axis=1) <= radius_m
    near &= pts[:, 2] <= obj[:, 2].min() + 0.01
    if scene_cloud.normals is not None:
        near &= scene_cloud.normals[:, 2] > 0.9
    idx = np.nonzero(near)[0]
    if len(idx) > 4000:  # a few thousand table points pin the height down; more only cost time
        idx = idx[:: int(math.ceil(len(idx) / 4000))]
    if len(idx):
        d, _ = cKDTree(obj).query(pts[idx], k=1)
        idx = idx[d > 0.002]
    if len(idx) < 20:
        log.warning("no table found under the object; using its lowest point as the support height")
        height = float(obj[:, 2].min())
    else:
        z = pts[idx, 2]
        bins = np.floor((z - z.min()) / bin_m).astype(np.int64)
        counts = np.bincount(bins)
        best = int(np.argmax(counts))
        height = float(np.median(z[np.abs(bins - best) <= 1]))
    return Plane(np.array([centre[0], centre[1], height]), np.array([0.0, 0.0, 1.0]))
