"""Perception interfaces and their geometric defaults: point clouds in, grasps and a COM out.

The planner never reads the object's true geometry or mass distribution: it sees the
object as point clouds (`PointCloud`) and asks two callables about them.

- A `GraspPredictor` ``(scene_cloud, object_cloud) -> Grasps`` proposes parallel-jaw
  grasps. `Grasps.poses` are poses of the grasp frame **in the object frame**, so they
  stay valid after the object slides.
- A `ComPredictor` ``(object_cloud, table_plane) -> (3,)`` estimates the centre of mass
  in the **world frame**; `world_to_object` moves it into the object frame.

Frames and conventions
----------------------
All clouds are in the world frame (m). A cloud carries the `camera_pose` it was taken
from (optical convention, see `regrasp.sensing`) and, for a segmented object, the
`object_pose` at which it was observed: the robot knows where it segmented the object
(for a sample scene, ``object.start``). Predictors work in the world frame and convert
their world grasp poses once, ``T_object_grasp = inverse(object_pose) @ T_world_grasp``
(`Grasps.from_world`); `Grasps.in_world` goes back.

The grasp frame is Fetch's ``gripper_link``: origin midway between the finger pads,
x along the fingers (the approach, from the palm toward the fingertips), the fingers
close along y, z = x × y. `GripperGeometry` holds the jaw's dimensions in that frame.

Default COM predictor
---------------------
`TableCompletionComPredictor` completes the partial view with the table, as the paper's
"imaginary table point cloud": every visible point is extruded straight down to the
table plane, which fills the occluded back of a box or can from its visible top face
(see `complete_on_table`). The uniform-density centroid of that solid is the estimate.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from scipy import ndimage
from scipy.spatial import ConvexHull, QhullError

from .errors import InvalidArgumentError
from .geometry import Transform, finite_array, invert, readonly_transform
from .specs import Box, Cylinder, Mesh, ObjectSpec, Sphere, TableSpec, TriangleMesh

log = logging.getLogger(__name__)

GRAVITY_M_S2 = 9.81

__all__ = [
    "ComPredictor",
    "CompletedShape",
    "GraspPredictor",
    "Grasps",
    "GripperGeometry",
    "OracleComPredictor",
    "Plane",
    "PointCloud",
    "TableCompletionComPredictor",
    "complete_on_table",
    "grasps_from_contact_graspnet",
    "table_plane_from_spec",
    "true_center_of_mass",
    "world_to_object",
]


# ----------------------------------------------------------------------------- data types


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


# ----------------------------------------------------------------------------- completion


def _plane_basis(normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors spanning the plane of `normal`, the first near world x."""
    ref = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = ref - (ref @ normal) * normal
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(normal, e1)


def _min_area_rectangle_angle(uv: np.ndarray) -> float:
    """Angle (rad) of the minimum-area bounding rectangle of 2D points (rotating calipers)."""
    try:
        hull = uv[ConvexHull(uv).vertices]
    except (QhullError, ValueError):
        centred = uv - uv.mean(axis=0)
        _, vecs = np.linalg.eigh(centred.T @ centred)
        return float(math.atan2(vecs[1, -1], vecs[0, -1]))
    edges = np.roll(hull, -1, axis=0) - hull
    angles = np.mod(np.arctan2(edges[:, 1], edges[:, 0]), math.pi / 2)
    c, s = np.cos(angles), np.sin(angles)
    rx = hull @ np.stack([c, s])          # (V, E)
    ry = hull @ np.stack([-s, c])
    areas = np.ptp(rx, axis=0) * np.ptp(ry, axis=0)
    return float(angles[int(np.argmin(areas))])


@dataclass(frozen=True, eq=False)
class CompletedShape:
    """An object completed by extrusion to the table: a height map over a footprint grid.

    `frame` is the world pose of the grid: origin on the table plane at the grid's
    corner, z along the table normal, x and y along the grid (aligned with the
    footprint's minimum-area rectangle). Cell (i, j) spans x in [i, i+1]·cell_m[0] and
    y in [j, j+1]·cell_m[1]; `heights_m` (nx, ny) is the solid's height there (0: empty).
    """

    frame: Transform
    cell_m: tuple[float, float]
    heights_m: np.ndarray

    @property
    def mask(self) -> np.ndarray:
        return self.heights_m > 0

    @property
    def volume_m3(self) -> float:
        return float(self.heights_m.sum() * self.cell_m[0] * self.cell_m[1])

    def _cell_centres(self) -> tuple[np.ndarray, np.ndarray]:
        nx, ny = self.heights_m.shape
        return (np.arange(nx) + 0.5) * self.cell_m[0], (np.arange(ny) + 0.5) * self.cell_m[1]

    def to_world(self, local: np.ndarray) -> np.ndarray:
        return local @ self.frame[:3, :3].T + self.frame[:3, 3]

    def centroid_world(self) -> np.ndarray:
        """Uniform-density centroid (3,) of the solid, in the world frame (m)."""
        h = self.heights_m
        total = h.sum()
        if total <= 0:
            raise InvalidArgumentError("object_cloud", "completes to an empty shape")
        xs, ys = self._cell_centres()
        local = np.array([(h.sum(axis=1) @ xs) / total, (h.sum(axis=0) @ ys) / total,
                          0.5 * (h * h).sum() / total])
        return self.to_world(local)

    def contains(self, points_world: np.ndarray) -> np.ndarray:
        """Whether each world point (N,3) lies inside the solid."""
        local = (np.asarray(points_world, dtype=float) - self.frame[:3, 3]) @ self.frame[:3, :3]
        nx, ny = self.heights_m.shape
        fi = np.floor(local[:, 0] / self.cell_m[0])
        fj = np.floor(local[:, 1] / self.cell_m[1])
        ok = (fi >= 0) & (fi < nx) & (fj >= 0) & (fj < ny) & (local[:, 2] >= 0)
        flat = np.clip(fi, 0, nx - 1).astype(np.int64) * ny + np.clip(fj, 0, ny - 1).astype(np.int64)
        return ok & (local[:, 2] < self.heights_m.ravel()[flat])

    def surface(self) -> tuple[np.ndarray, np.ndarray]:
        """Points (M,3) and outward unit normals (M,3), world frame, sampling the solid's
        top, outer walls and inner steps about one cell apart (no bottom: it is the table).

        Wall normals come from the gradient of the footprint's smoothed signed distance,
        so slanted and curved walls get their true direction rather than the grid's.
        """
        h = self.heights_m
        cx, cy = self.cell_m
        step = min(cx, cy)
        inside = np.pad(h > 0, 3)
        sdf = ndimage.distance_transform_edt(~inside, sampling=(cx, cy)) - ndimage.distance_transform_edt(
            inside, sampling=(cx, cy))
        sdf = ndimage.gaussian_filter(sdf, sigma=1.0)
        gx, gy = np.gradient(sdf, cx, cy)
        gx, gy = gx[3:-3, 3:-3], gy[3:-3, 3:-3]
        xs, ys = self._cell_centres()
        pts: list[np.ndarray] = []
        nrm: list[np.ndarray] = []

        # top
        ii, jj = np.nonzero(h > 0)
        pts.append(np.column_stack([xs[ii], ys[jj], h[ii, jj]]))
        nrm.append(np.tile([0.0, 0.0, 1.0], (len(ii), 1)))

        # outer walls: inside cells with a 4-neighbour outside
        pad = np.pad(h > 0, 1)
        boundary = (h > 0) & ~(pad[:-2, 1:-1] & pad[2:, 1:-1] & pad[1:-1, :-2] & pad[1:-1, 2:])
        bi, bj = np.nonzero(boundary)
        if len(bi):
            g = np.column_stack([gx[bi, bj], gy[bi, bj]])
            norm = np.linalg.norm(g, axis=1, keepdims=True)
            g = np.where(norm > 1e-12, g / np.maximum(norm, 1e-12), np.array([[1.0, 0.0]]))
            base = np.column_stack([xs[bi], ys[bj]]) + 0.5 * np.column_stack([g[:, 0] * cx, g[:, 1] * cy])
            p, n = self._columns(base, np.zeros(len(bi)), h[bi, bj], g, step)
            pts.append(p)
            nrm.append(n)

        # inner steps: a cell higher than its neighbour by more than a cell
        for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            hp = np.pad(h, 1)
            nb = hp[1 + di:1 + di + h.shape[0], 1 + dj:1 + dj + h.shape[1]]
            step_mask = (h > 0) & (nb > 0) & (h - nb > step)
            si, sj = np.nonzero(step_mask)
            if len(si):
                d = np.tile([float(di), float(dj)], (len(si), 1))
                base = np.column_stack([xs[si], ys[sj]]) + 0.5 * d * np.array([cx, cy])
                p, n = self._columns(base, nb[si, sj], h[si, sj], d, step)
                pts.append(p)
                nrm.append(n)

        local_p = np.concatenate(pts)
        local_n = np.concatenate(nrm)
        return self.to_world(local_p), local_n @ self.frame[:3, :3].T

    @staticmethod
    def _columns(base_xy: np.ndarray, z0: np.ndarray, z1: np.ndarray, normal_xy: np.ndarray,
                 step: float) -> tuple[np.ndarray, np.ndarray]:
        """Wall points from z0 to z1 above each base point, about `step` apart."""
        counts = np.maximum(1, np.round((z1 - z0) / step)).astype(np.int64)
        idx = np.repeat(np.arange(len(base_xy)), counts)
        k = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
        z = z0[idx] + (k + 0.5) * (z1[idx] - z0[idx]) / counts[idx]
        p = np.column_stack([base_xy[idx], z])
        n = np.column_stack([normal_xy[idx], np.zeros(len(idx))])
        return p, n


def complete_on_table(object_cloud: PointCloud, table_plane: Plane, *, cell_m: float = 0.004,
                      min_height_m: float = 0.002, fill_holes: bool = True) -> CompletedShape:
    """Complete a partial object cloud by extruding every point straight down to the table.

    Points are projected on the table plane; the footprint grid is aligned with the
    minimum-area rectangle of the projections and its cells are sized so that the
    rectangle is tiled exactly (a box's footprint is then recovered without a
    half-cell bias). A cell's height is the highest point above it; cells left empty
    between visible points (sparse sampling) are closed and filled from their neighbours.
    Points within `min_height_m` of the table (table pixels in the segment) are ignored.
    `fill_holes` fills footprint regions enclosed by the footprint (right for one
    object; turn it off for a cloud of several obstacles, whose gaps are free space).

    A single view from above sees the top faces whole, so the extrusion recovers the
    occluded back walls of boxes and cylinders; what it cannot recover is an
    overhang or a part hidden under another.
    """
    if not (math.isfinite(cell_m) and cell_m > 0):
        raise InvalidArgumentError("cell_m", "must be a positive length (m)", value=cell_m)
    heights = table_plane.signed_distance(object_cloud.points)
    keep = heights > min_height_m
    if int(keep.sum()) < 10:
        raise InvalidArgumentError("object_cloud", "has fewer than 10 points above the table plane",
                                   value=int(keep.sum()))
    pts, h = object_cloud.points[keep], heights[keep]
    e1, e2 = _plane_basis(table_plane.normal)
    rel = pts - table_plane.point
    uv = np.column_stack([rel @ e1, rel @ e2])
    phi = _min_area_rectangle_angle(uv)
    d1 = math.cos(phi) * e1 + math.sin(phi) * e2
    d2 = -math.sin(phi) * e1 + math.cos(phi) * e2
    r = np.column_stack([rel @ d1, rel @ d2])
    lo, hi = r.min(axis=0), r.max(axis=0)
    span = np.maximum(hi - lo, 1e-9)
    n_cells = np.maximum(1, np.ceil(span / cell_m - 1e-6)).astype(np.int64)
    cell = span / n_cells
    idx = np.minimum(((r - lo) / cell).astype(np.int64), n_cells - 1)
    grid = np.zeros(tuple(n_cells))
    np.maximum.at(grid, (idx[:, 0], idx[:, 1]), h)

    occupied = grid > 0
    padded = np.pad(occupied, 2)
    closed = ndimage.binary_closing(padded, structure=np.ones((3, 3), bool))[2:-2, 2:-2]
    filled = ndimage.binary_fill_holes(closed | occupied) if fill_holes else (closed | occupied)
    todo = filled & ~occupied
    kernel = np.ones((3, 3))
    for _ in range(max(grid.shape)):
        if not todo.any():
            break
        known = grid > 0
        sums = ndimage.convolve(grid, kernel, mode="constant")
        cnts = ndimage.convolve(known.astype(float), kernel, mode="constant")
        ready = todo & (cnts > 0)
        grid[ready] = sums[ready] / cnts[ready]
        todo &= ~ready

    frame = np.eye(4)
    frame[:3, 0], frame[:3, 1], frame[:3, 2] = d1, d2, table_plane.normal
    frame[:3, 3] = table_plane.point + lo[0] * d1 + lo[1] * d2
    grid.setflags(write=False)
    return CompletedShape(frame=frame, cell_m=(float(cell[0]), float(cell[1])), heights_m=grid)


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

    For benchmarks that separate planning from perception; the clouds are ignored.
    """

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
