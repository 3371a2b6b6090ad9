"""The planner's model of the object, built from what the camera saw and nothing else.

FORMATS.md: the planner's whole model of the object — its collision shape, how wide the
fingers must open, where it can be placed, its grasps and its centre of mass — comes
from perception, never from `parts`. This module turns a segmented object cloud into
that model: the cloud is completed on the table (`perception.complete_on_table`: every
seen point extruded down to the table), the completed height map is grown by a margin
that covers depth noise and the grid, and its solid becomes one closed triangle mesh in
the object frame. The result is an `ObjectSpec` whose single part is that mesh, so every
consumer of an object (collision worlds, intersections, motion) plans against the
perceived shape without knowing where it came from.

What the extrusion cannot see (an overhang, a part hidden under another or behind an
obstacle) is not in the model: a planner must look again when the view is too partial.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from ..errors import InvalidArgumentError
from ..geometry import Transform, invert
from .clouds import Plane, PointCloud
from .completion import CompletedShape, complete_on_table
from ..specs import ObjectSpec, Part, TriangleMesh

__all__ = ["ObjectModel", "ObjectModelSettings", "build_object_model", "grown", "height_map_mesh"]


@dataclass(frozen=True, kw_only=True)
class ObjectModelSettings:
    """How the object model is built from a cloud.

    cell_m: completion grid spacing (m); finer follows the outline more closely and
        costs more triangles.
    margin_m: the solid is grown by this much sideways and upward (m), so that depth
        noise (about 1 mm on the Fetch head camera), the grid and the missing rim of
        points along silhouette edges stay inside the model: a conservative model of
        what the camera did not quite see.
    min_height_m: points this close to the table (m) are taken as table, not object.
    """

    cell_m: float = 0.004
    margin_m: float = 0.003
    min_height_m: float = 0.002

    def __post_init__(self) -> None:
        for name in ("cell_m", "min_height_m"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise InvalidArgumentError(name, "must be a positive length (m)", value=v)
        if not (isinstance(self.margin_m, (int, float)) and math.isfinite(self.margin_m) and 0 <= self.margin_m < 0.05):
            raise InvalidArgumentError("margin_m", "must lie in [0, 0.05) m", value=self.margin_m)


@dataclass(frozen=True, kw_only=True, eq=False)
class ObjectModel:
    """The perceived object: `spec` is what planners use in place of the true object.

    `completed` is the table-completed height map and `solid` the same grown by the
    margin (the shape of `spec`), both in the world frame of the view; `cloud` holds the
    observed points in the object frame and `pose` the world pose of the object frame
    at the time of the view.
    """

    spec: ObjectSpec
    completed: CompletedShape
    solid: CompletedShape
    cloud: np.ndarray
    pose: Transform

    @property
    def mesh(self) -> TriangleMesh:
        shape = self.spec.parts[0].shape
        if not isinstance(shape, TriangleMesh):
            raise TypeError(f"an ObjectModel's part is a TriangleMesh, not {type(shape).__name__}")
        return shape

    @property
    def extent_m(self) -> np.ndarray:
        """(3,) axis-aligned size of the model in the object frame (m)."""
        v = self.mesh.vertices
        return v.max(axis=0) - v.min(axis=0)

    def contains(self, points_object: np.ndarray) -> np.ndarray:
        """Whether each point (N,3, object frame) lies inside the model's solid."""
        p = np.asarray(points_object, dtype=float).reshape(-1, 3)
        return self.solid.contains(p @ self.pose[:3, :3].T + self.pose[:3, 3])


def grown(shape: CompletedShape, margin_m: float) -> CompletedShape:
    """`shape` grown by `margin_m`: the footprint dilated by whole cells (at least
    `margin_m`, with a max filter of the heights) and every height raised by `margin_m`."""
    if margin_m <= 0:
        return shape
    cx, cy = shape.cell_m
    gx, gy = int(math.ceil(margin_m / cx - 1e-9)), int(math.ceil(margin_m / cy - 1e-9))
    h = np.pad(np.asarray(shape.heights_m, dtype=float), ((gx, gx), (gy, gy)))
    h = ndimage.maximum_filter(h, size=(2 * gx + 1, 2 * gy + 1), mode="constant")
    h = np.where(h > 0, h + margin_m, 0.0)
    h.setflags(write=False)
    frame = shape.frame.copy()
    frame[:3, 3] = frame[:3, 3] - gx * cx * frame[:3, 0] - gy * cy * frame[:3, 1]
    return CompletedShape(frame=frame, cell_m=shape.cell_m, heights_m=h)


def height_map_mesh(shape: CompletedShape) -> TriangleMesh:
    """A closed triangle mesh (world frame) of a completed shape's solid.

    Each occupied cell is a column from the table to its height: its top is a quad, its
    sides are walls wherever a neighbour is lower (down to the neighbour's height, or to
    the table), and its bottom lies on the table plane. Every grid corner of the solid is
    a vertex, so the vertices sample the solid densely (`object_width_along` uses them).
    """
    h = np.asarray(shape.heights_m, dtype=float)
    cx, cy = shape.cell_m
    frame = shape.frame
    nx, ny = h.shape
    if not (h > 0).any():
        raise InvalidArgumentError("object_cloud", "completes to an empty shape")
    vertices: list[np.ndarray] = []
    faces: list[np.ndarray] = []
    count = 0

    def quad(corners: np.ndarray) -> None:
        # corners (4,3) counter-clockwise seen from outside
        nonlocal count
        vertices.append(corners)
        faces.append(np.array([[count, count + 1, count + 2], [count, count + 2, count + 3]]))
        count += 4

    padded = np.pad(h, 1)
    for i, j in zip(*np.nonzero(h > 0)):
        x0, x1, y0, y1, z = i * cx, (i + 1) * cx, j * cy, (j + 1) * cy, h[i, j]
        quad(np.array([[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]]))
        # walls toward lower neighbours: -x, +x, -y, +y
        for di, dj in ((-1, 0), (1, 0), (0, -1), (0, 1)):
            zb = padded[i + 1 + di, j + 1 + dj]
            if zb >= z:
                continue
            if di == -1:
                quad(np.array([[x0, y0, zb], [x0, y0, z], [x0, y1, z], [x0, y1, zb]]))
            elif di == 1:
                quad(np.array([[x1, y0, zb], [x1, y1, zb], [x1, y1, z], [x1, y0, z]]))
            elif dj == -1:
                quad(np.array([[x0, y0, zb], [x1, y0, zb], [x1, y0, z], [x0, y0, z]]))
            else:
                quad(np.array([[x0, y1, zb], [x0, y1, z], [x1, y1, z], [x1, y1, zb]]))
    # the bottom, on the table: one quad per run of occupied cells along y
    for i in range(nx):
        occupied = np.flatnonzero(h[i] > 0)
        if not len(occupied):
            continue
        breaks = np.flatnonzero(np.diff(occupied) > 1)
        for first, last in zip(np.r_[occupied[0], occupied[breaks + 1]], np.r_[occupied[breaks], occupied[-1]]):
            x0, x1, y0, y1 = i * cx, (i + 1) * cx, first * cy, (last + 1) * cy
            quad(np.array([[x0, y0, 0.0], [x0, y1, 0.0], [x1, y1, 0.0], [x1, y0, 0.0]]))
    local = np.concatenate(vertices)
    world = local @ frame[:3, :3].T + frame[:3, 3]
    return TriangleMesh(vertices=world, faces=np.concatenate(faces))


def build_object_model(object_cloud: PointCloud, table_plane: Plane, object_pose: Transform, *, name: str,
                       mass_kg: float, friction: float, start: Transform | None = None, goal: Transform | None = None,
                       settings: ObjectModelSettings = ObjectModelSettings()) -> ObjectModel:
    """The perceived object from a segmented cloud (world frame) seen with the object at
    `object_pose`; `start`/`goal` go into the returned spec (default: `object_pose`)."""
    if not (isinstance(mass_kg, (int, float)) and math.isfinite(mass_kg) and mass_kg > 0):
        raise InvalidArgumentError("mass_kg", "must be a positive mass (kg)", value=mass_kg)
    completed = complete_on_table(object_cloud, table_plane, cell_m=settings.cell_m,
                                  min_height_m=settings.min_height_m)
    solid = grown(completed, settings.margin_m)
    mesh_world = height_map_mesh(solid)
    to_object = invert(np.asarray(object_pose, dtype=float))
    vertices = mesh_world.vertices @ to_object[:3, :3].T + to_object[:3, 3]
    # the model's bottom lies on the table, which is the object frame's z = 0 for a
    # resting object: clamp the last fraction of a millimetre of numerical error
    vertices[:, 2] = np.where(np.abs(vertices[:, 2]) < 1e-6, 0.0, vertices[:, 2])
    mesh = TriangleMesh(vertices=vertices, faces=mesh_world.faces)
    spec = ObjectSpec(name=name, parts=(Part(shape=mesh, mass=float(mass_kg), pose=np.eye(4)),),
                      friction=float(friction), start=object_pose if start is None else start, goal=goal)
    cloud = object_cloud.points @ to_object[:3, :3].T + to_object[:3, 3]
    return ObjectModel(spec=spec, completed=completed, solid=solid, cloud=cloud,
                       pose=np.asarray(object_pose, dtype=float))
