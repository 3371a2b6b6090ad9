"""Collision-free placements of the object on the table top.

A placement is a world pose of the object frame with its origin on the table-top plane
and rpy ``[0, 0, yaw]`` (the object rests on its bottom face, as at its start). The
object is seen only as a cloud, so it is represented by its `Footprint`: the bounding
rectangle of the (table-completed) cloud in the object frame, and its height.

A placement is accepted when the footprint lies on the table top (inside its edges by
`edge_margin_m`), the predicted centre of mass is over the table top inset by
`com_margin_m` (the support rule a slide keeps, `SUPPORT_MARGIN_M` by default, so that a
slide can end there), and the footprint is at least
`clearance_m` from every obstacle whose height range meets the object's. Obstacles are
reduced to convex footprint polygons (boxes and meshes: the hull of their vertices;
cylinders and spheres: circumscribed 32-gons) and a height range; footprints are
compared with a separating-axis test, so an accepted placement is truly clear.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from .errors import InvalidArgumentError
from .geometry import Transform, finite_array, yaw_of
from .perception import Plane, PointCloud, complete_on_table
from .specs import Box, Cylinder, Mesh, ObjectSpec, Obstacle, SceneSpec, Sphere, TableSpec, TriangleMesh

log = logging.getLogger(__name__)

__all__ = [
    "Footprint",
    "ObstacleFootprint",
    "PlacementSettings",
    "SUPPORT_MARGIN_M",
    "footprint_from_cloud",
    "footprint_from_object",
    "obstacle_footprints",
    "placement_pose",
    "placements_clear",
    "sample_placements",
]

_CIRCLE_SIDES = 32

SUPPORT_MARGIN_M = 0.09
"""Default inset (m) of the table top inside which a slide keeps the predicted centre of
mass (and a placement puts it). It covers the default (geometric) predictor's error: the
centroid of the table-completed cloud misses the true centre of mass horizontally by a
median of 6 mm but by up to 81 mm over the 4 shared and 12 benchmark scenes × 3 seeds
(the head-heavy hammer of rearrange-hammer-far; 36-43 mm for the microphone, tissue box
and rearrange-hammer); the oracle predictor's 5 mm noise is well inside it. 9 cm is that
worst case plus 1 cm for the motion between two checked waypoints. Every start and
goal of those scenes has its true centre of mass at least 10 cm inside the top's edges
(hammer-far's goal: 7.8 cm, reached by a place, which needs no slide)."""


@dataclass(frozen=True, kw_only=True)
class Footprint:
    """The object's bounding rectangle in its own frame's xy plane (m) and its height
    (m) above its bottom face (the object frame's origin)."""

    min_xy: tuple[float, float]
    max_xy: tuple[float, float]
    height_m: float

    def __post_init__(self) -> None:
        lo = finite_array(self.min_xy, "min_xy", (2,))
        hi = finite_array(self.max_xy, "max_xy", (2,))
        if np.any(hi < lo):
            raise InvalidArgumentError("max_xy", "must not be below min_xy", value=(lo.tolist(), hi.tolist()))
        if not (math.isfinite(self.height_m) and self.height_m > 0):
            raise InvalidArgumentError("height_m", "must be a positive length (m)", value=self.height_m)
        object.__setattr__(self, "min_xy", (float(lo[0]), float(lo[1])))
        object.__setattr__(self, "max_xy", (float(hi[0]), float(hi[1])))

    @property
    def centre_xy(self) -> np.ndarray:
        return 0.5 * (np.asarray(self.min_xy) + np.asarray(self.max_xy))

    def corners_xy(self) -> np.ndarray:
        """The rectangle's corners (4,2), counter-clockwise, object frame."""
        (x0, y0), (x1, y1) = self.min_xy, self.max_xy
        return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])


def footprint_from_cloud(object_cloud: PointCloud, table_plane: Plane, *, cell_m: float = 0.004) -> Footprint:
    """The footprint of a (partial) object cloud: the bounding box, in the object frame,
    of its table completion (so an unseen back face still bounds it). Needs the cloud's
    `object_pose`."""
    if object_cloud.object_pose is None:
        raise InvalidArgumentError("object_cloud.object_pose",
                                   "is required to express the footprint in the object frame")
    shape = complete_on_table(object_cloud, table_plane, cell_m=cell_m)
    ii, jj = np.nonzero(shape.mask)
    # the corners of the occupied cells bound the solid exactly
    corners = np.concatenate([np.column_stack([(ii + a) * shape.cell_m[0], (jj + b) * shape.cell_m[1]])
                              for a in (0, 1) for b in (0, 1)])
    local = np.column_stack([corners, np.zeros(len(corners))])
    world = shape.to_world(local)
    pose = object_cloud.object_pose
    in_obj = (world - pose[:3, 3]) @ pose[:3, :3]
    top = float(shape.heights_m.max())
    return Footprint(min_xy=tuple(in_obj[:, :2].min(axis=0)), max_xy=tuple(in_obj[:, :2].max(axis=0)), height_m=top)


def footprint_from_object(obj: ObjectSpec) -> Footprint:
    """The true footprint from the object's parts (for checkers, simulators and tests)."""
    from .meshes import shape_mesh

    if not obj.parts:
        raise InvalidArgumentError("obj.parts", "must contain at least one part")
    verts = np.concatenate([shape_mesh(p.shape, p.pose, f"obj.parts[{i}].shape").vertices
                            for i, p in enumerate(obj.parts)])
    return Footprint(min_xy=tuple(verts[:, :2].min(axis=0)), max_xy=tuple(verts[:, :2].max(axis=0)),
                     height_m=float(verts[:, 2].max()))


# ----------------------------------------------------------------------------- obstacles


@dataclass(frozen=True, eq=False)
class ObstacleFootprint:
    """An obstacle's convex footprint polygon (V,2, counter-clockwise, world xy) that
    contains its shadow on the table, and the world height range (m) it spans."""

    name: str
    polygon: np.ndarray
    z_min: float
    z_max: float


def _hull_2d(points: np.ndarray) -> np.ndarray:
    try:
        return points[ConvexHull(points).vertices]  # counter-clockwise in 2D
    except (QhullError, ValueError):
        lo, hi = points.min(axis=0) - 1e-6, points.max(axis=0) + 1e-6  # degenerate: its bounding box
        return np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])


def _circle(radius: float, z: float) -> np.ndarray:
    """A circumscribed polygon of a circle (it contains the circle)."""
    a = np.linspace(0.0, 2 * math.pi, _CIRCLE_SIDES, endpoint=False)
    r = radius / math.cos(math.pi / _CIRCLE_SIDES)
    return np.column_stack([r * np.cos(a), r * np.sin(a), np.full(len(a), z)])


def obstacle_footprints(obstacles: Sequence[Obstacle]) -> tuple[ObstacleFootprint, ...]:
    """Convex footprints and height ranges of the scene's obstacles (any pose)."""
    out = []
    for i, ob in enumerate(obstacles):
        shape = ob.shape
        if isinstance(shape, Box):
            sx, sy, sz = (0.5 * v for v in shape.size)
            local = np.array([[x, y, z] for x in (-sx, sx) for y in (-sy, sy) for z in (-sz, sz)])
        elif isinstance(shape, Cylinder):
            half = 0.5 * shape.length
            local = np.concatenate([_circle(shape.radius, -half), _circle(shape.radius, half)])
        elif isinstance(shape, Sphere):
            r = shape.radius
            local = np.concatenate([_circle(r, 0.0), [[0.0, 0.0, -r], [0.0, 0.0, r]]])
            world_c = ob.pose[:3, 3]
            pts = local + world_c  # a sphere's shadow does not turn with it
            out.append(ObstacleFootprint(ob.name, _hull_2d(pts[:, :2]), float(world_c[2] - r), float(world_c[2] + r)))
            continue
        elif isinstance(shape, (Mesh, TriangleMesh)):
            from .meshes import shape_mesh

            local = np.asarray(shape_mesh(shape, np.eye(4), f"obstacles[{i}].shape").vertices, dtype=float)
        else:
            raise InvalidArgumentError(f"obstacles[{i}].shape", "unknown shape type", value=type(shape).__name__)
        world = local @ ob.pose[:3, :3].T + ob.pose[:3, 3]
        out.append(ObstacleFootprint(ob.name, _hull_2d(world[:, :2]), float(world[:, 2].min()),
                                     float(world[:, 2].max())))
    return tuple(out)


def _overlapping(rects: np.ndarray, poly: np.ndarray, clearance: float) -> np.ndarray:
    """(K,) whether each rectangle (K,4,2) comes within `clearance` of the convex polygon
    (V,2): no separating axis among both shapes' edge normals has a gap over it."""
    edges_r = rects[:, [1, 2], :] - rects[:, [0, 1], :]                   # (K,2,2)
    axes_r = np.stack([-edges_r[..., 1], edges_r[..., 0]], axis=-1)
    axes_r /= np.linalg.norm(axes_r, axis=-1, keepdims=True)
    edges_p = np.roll(poly, -1, axis=0) - poly
    axes_p = np.column_stack([-edges_p[:, 1], edges_p[:, 0]])
    axes_p = axes_p[np.linalg.norm(axes_p, axis=1) > 1e-12]
    axes_p /= np.linalg.norm(axes_p, axis=1, keepdims=True)

    pr = np.einsum("kvd,kad->kav", rects, axes_r)                          # (K,2,4)
    pp = np.einsum("vd,kad->kav", poly, axes_r)                           # (K,2,V)
    sep_r = (pr.min(axis=2) > pp.max(axis=2) + clearance) | (pp.min(axis=2) > pr.max(axis=2) + clearance)
    qr = rects @ axes_p.T                                                 # (K,4,E)
    qp = poly @ axes_p.T                                                  # (V,E)
    sep_p = (qr.min(axis=1) > qp.max(axis=0) + clearance) | (qp.min(axis=0) > qr.max(axis=1) + clearance)
    return ~(sep_r.any(axis=1) | sep_p.any(axis=1))


# ----------------------------------------------------------------------------- placements


def placement_pose(x: float, y: float, yaw: float, table: TableSpec) -> Transform:
    """The resting pose at (x, y) (world, m) with heading `yaw` (rad) on the table top."""
    c, s = math.cos(yaw), math.sin(yaw)
    pose = np.eye(4)
    pose[:2, :2] = [[c, -s], [s, c]]
    pose[:3, 3] = (x, y, table.top_height)
    return pose


def _table_frame(table: TableSpec) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centre (2,), unit axes (2,2: rows) and half sizes (2,) of a level table's top."""
    yaw = yaw_of(table.pose)
    c, s = math.cos(yaw), math.sin(yaw)
    return (np.asarray(table.pose[:2, 3], dtype=float), np.array([[c, s], [-s, c]]),
            0.5 * np.asarray(table.size[:2], dtype=float))


def placements_clear(poses: np.ndarray, footprint: Footprint, table: TableSpec,
                     obstacles: Sequence[ObstacleFootprint], *, clearance_m: float = 0.01,
                     edge_margin_m: float = 0.02, com_object: np.ndarray | None = None,
                     com_margin_m: float = SUPPORT_MARGIN_M) -> np.ndarray:
    """(K,) whether each resting pose (K,4,4) is a valid placement (see the module doc).

    `com_object` (3,) is the predicted COM in the object frame (default: the
    footprint's centre); it must lie over the table top inset by `com_margin_m` (m).
    """
    poses = finite_array(np.asarray(poses, dtype=float).reshape(-1, 4, 4), "poses", (None, 4, 4))
    if not (math.isfinite(clearance_m) and clearance_m >= 0):
        raise InvalidArgumentError("clearance_m", "must be a non-negative length (m)", value=clearance_m)
    if not math.isfinite(edge_margin_m):
        raise InvalidArgumentError("edge_margin_m", "must be finite (m)", value=edge_margin_m)
    if not (math.isfinite(com_margin_m) and com_margin_m >= 0):
        raise InvalidArgumentError("com_margin_m", "must be a non-negative length (m)", value=com_margin_m)
    k = len(poses)
    if k == 0:
        return np.zeros(0, dtype=bool)
    rot2, trans2 = poses[:, :2, :2], poses[:, :2, 3]
    rects = np.einsum("kij,vj->kvi", rot2, footprint.corners_xy()) + trans2[:, None, :]
    centre, axes, half = _table_frame(table)
    in_table = (rects - centre) @ axes.T                                    # (K,4,2) table coords
    ok = np.all(np.abs(in_table) <= half - edge_margin_m, axis=(1, 2))
    com_xy = footprint.centre_xy if com_object is None else finite_array(com_object, "com_object", (3,))[:2]
    com_world = np.einsum("kij,j->ki", rot2, com_xy) + trans2
    ok &= np.all(np.abs((com_world - centre) @ axes.T) <= half - com_margin_m, axis=1)
    bottom = poses[:, 2, 3]
    for ob in obstacles:
        meets = (ob.z_min < bottom + footprint.height_m + clearance_m) & (ob.z_max > bottom + 1e-6)
        live = np.nonzero(ok & meets)[0]
        if len(live):
            ok[live[_overlapping(rects[live], ob.polygon, clearance_m)]] = False
    return ok


@dataclass(frozen=True, kw_only=True)
class PlacementSettings:
    """How `sample_placements` samples (lengths in m).

    n_placements: most sampled placements returned (besides start and goal).
    n_yaws: headings sampled, evenly spaced from the start's heading.
    clearance_m: least gap between the footprint and any obstacle footprint.
    edge_margin_m: the footprint stays this far inside the table's edges.
    com_margin_m: the predicted centre of mass stays this far inside them (a slide's
        support rule, so that a slide may end at the placement).
    batch_size / max_batches: candidates drawn per round, and the most rounds.
    """

    n_placements: int = 64
    n_yaws: int = 8
    clearance_m: float = 0.01
    edge_margin_m: float = 0.02
    com_margin_m: float = SUPPORT_MARGIN_M
    batch_size: int = 256
    max_batches: int = 16

    def __post_init__(self) -> None:
        for name in ("n_placements", "n_yaws", "batch_size", "max_batches"):
            value = getattr(self, name)
            if not (isinstance(value, (int, np.integer)) and value >= 1):
                raise InvalidArgumentError(name, "must be a positive integer", value=value)
        for name in ("clearance_m", "edge_margin_m", "com_margin_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise InvalidArgumentError(name, "must be a non-negative length (m)", value=value)


def sample_placements(scene: SceneSpec, footprint: Footprint, rng: np.random.Generator, *,
                      settings: PlacementSettings = PlacementSettings(),
                      com_object: np.ndarray | None = None, include_start_goal: bool = True) -> list[Transform]:
    """Collision-free resting poses (4x4, world) of the object on the table top.

    The scene's start and goal placements come first (as given, when
    `include_start_goal`), then up to `settings.n_placements` sampled ones: xy uniform
    over the table top, yaw from `settings.n_yaws` evenly spaced headings starting at
    the start's, each kept when `placements_clear` accepts it. Only `rng` is drawn from.
    """
    if not isinstance(rng, np.random.Generator):
        raise InvalidArgumentError("rng", "must be a numpy.random.Generator", value=type(rng).__name__)
    table = scene.table
    obstacles = obstacle_footprints(scene.obstacles)
    out: list[Transform] = []
    if include_start_goal:
        for pose in (scene.object.start, scene.object.goal):
            if pose is not None and not any(np.allclose(pose, p) for p in out):
                out.append(np.array(pose, dtype=float))
    start = scene.object.start
    yaw0 = yaw_of(start) if start is not None else 0.0
    yaws = yaw0 + 2 * math.pi * np.arange(settings.n_yaws) / settings.n_yaws
    centre, axes, half = _table_frame(table)
    inner = np.maximum(half - settings.edge_margin_m, 0.0)
    sampled: list[Transform] = []
    for _ in range(settings.max_batches):
        local = rng.uniform(-inner, inner, size=(settings.batch_size, 2))
        xy = centre + local @ axes
        yaw = yaws[rng.integers(0, settings.n_yaws, settings.batch_size)]
        poses = np.stack([placement_pose(x, y, a, table) for (x, y), a in zip(xy, yaw, strict=True)])
        ok = placements_clear(poses, footprint, table, obstacles, clearance_m=settings.clearance_m,
                              edge_margin_m=settings.edge_margin_m, com_object=com_object,
                              com_margin_m=settings.com_margin_m)
        sampled.extend(poses[ok][: settings.n_placements - len(sampled)])
        if len(sampled) >= settings.n_placements:
            break
    if len(sampled) < settings.n_placements:
        log.info("found %d of %d placements", len(sampled), settings.n_placements)
    return out + [np.array(p) for p in sampled]
