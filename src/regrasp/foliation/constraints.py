"""Manifold constraints: what a held object must keep while the robot moves.

A constraint is `F(q) = 0` with Jacobian `J(q)`. The built-ins are evaluated in the
compiled core (no Python per Newton step); this module describes them, computes their
reference values from a start configuration, and evaluates them independently with
Pinocchio so that paths can be verified against a second implementation.

- `slide`: the object's height, roll and pitch stay at their values in `start`
  (3 equations) — it moves on the table plane in x, y and yaw only.
- `upright`: the object's roll and pitch stay fixed (2 equations) — it is carried
  upright.
- `none`: free motion.

Without a held object the constraint applies to the grasp frame itself.

A slide also has a support rule (`SupportRegion`): the table carries the object only
while its centre of mass is over the table top, so every state of a slide manifold keeps
the *predicted* centre of mass over the top inset by `SUPPORT_MARGIN_M`, a margin for the
predictor's error. The compiled core enforces it wherever it samples, projects or
interpolates a state; `support_slack` evaluates it again here with Pinocchio.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from enum import Enum
from typing import Protocol, runtime_checkable

import numpy as np
import pinocchio as pin

from .. import _lazyprm
from ..errors import InvalidArgumentError
from ..geometry import Transform, invert
from ..robots import RobotModel
from ..placements import SUPPORT_MARGIN_M
from ..specs import Box, Cylinder, Mesh, Part, Sphere, TableSpec, TriangleMesh


class ConstraintKind(str, Enum):
    NONE = "none"
    SLIDE = "slide"
    UPRIGHT = "upright"


@runtime_checkable
class UserConstraint(Protocol):
    """A constraint written in Python (the slower path: one Python call per evaluation).

    `nq` must equal the robot's planning joints, `dim` the number of equations
    (1 <= dim < nq); `residual(q)` returns shape (dim,), `jacobian(q)` shape (dim, nq).
    """

    nq: int
    dim: int

    def residual(self, q: np.ndarray) -> np.ndarray: ...

    def jacobian(self, q: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True, kw_only=True, eq=False)
class SupportRegion:
    """Where a slide may take the predicted centre of mass: a rectangle of the table top.

    `com_object` is the predicted centre of mass in the object frame; `centre_xy`,
    `axis_xy` (unit, along the rectangle's first side) and `half_xy` describe the
    rectangle in the world's xy plane, already inset by `margin_m`.
    """

    com_object: tuple[float, float, float]
    centre_xy: tuple[float, float]
    axis_xy: tuple[float, float]
    half_xy: tuple[float, float]
    margin_m: float

    @classmethod
    def on_table(cls, table: TableSpec, com_object: Sequence[float],
                 margin_m: float = SUPPORT_MARGIN_M) -> "SupportRegion":
        """The table's top face inset by `margin_m` (m), for the predicted `com_object`."""
        com = np.asarray(com_object, dtype=float).ravel()
        if com.shape != (3,) or not np.all(np.isfinite(com)):
            raise InvalidArgumentError("com_object", "must be a finite 3-vector (object frame, m)", value=com_object)
        half = 0.5 * np.asarray(table.size[:2], dtype=float)
        if not (isinstance(margin_m, (int, float)) and math.isfinite(margin_m) and 0.0 <= margin_m < float(half.min())):
            raise InvalidArgumentError("support_margin_m", f"must be a length in [0, {float(half.min()):g}) m "
                                       "(half the table's smaller side)", value=margin_m)
        R = np.asarray(table.pose)[:3, :3]
        axis = R[:2, 0] / max(float(np.linalg.norm(R[:2, 0])), 1e-12)
        return cls(com_object=tuple(float(v) for v in com), centre_xy=tuple(float(v) for v in table.pose[:2, 3]),
                   axis_xy=(float(axis[0]), float(axis[1])),
                   half_xy=tuple(float(v) for v in half - margin_m), margin_m=float(margin_m))

    def slack(self, T_world_object: Transform) -> float:
        """How far (m) inside the rectangle the predicted COM lies at this object pose
        (negative: outside, by that much along the worse side)."""
        T = np.asarray(T_world_object, dtype=float)
        c = T[:3, :3] @ np.asarray(self.com_object) + T[:3, 3]
        d = c[:2] - np.asarray(self.centre_xy)
        ax, ay = self.axis_xy
        along, across = d[0] * ax + d[1] * ay, -d[0] * ay + d[1] * ax
        return float(min(self.half_xy[0] - abs(along), self.half_xy[1] - abs(across)))

    def core_args(self) -> tuple:
        """The `support` argument of the compiled `LazyPRM.set_constraint`."""
        return (self.com_object, self.centre_xy, self.axis_xy, self.half_xy)

    def key(self, decimals: int = 6) -> tuple:
        return tuple(round(v, decimals) for v in (*self.com_object, *self.centre_xy, *self.axis_xy, *self.half_xy))


@dataclass(frozen=True, kw_only=True, eq=False)
class ManifoldConstraint:
    """A built-in constraint with its reference values.

    `grasp` is the grasp frame in the object frame (identity: the grasp frame itself is
    constrained); `z0` the object-frame origin's height on the manifold (slide);
    `up_in_object` the world up axis expressed in the object frame on the manifold;
    `support` (slide only) the support rule, None for none.
    """

    kind: ConstraintKind
    grasp: Transform
    z0: float = 0.0
    up_in_object: tuple[float, float, float] = (0.0, 0.0, 1.0)
    support: SupportRegion | None = None

    def __post_init__(self) -> None:
        if self.support is not None and self.kind is not ConstraintKind.SLIDE:
            raise InvalidArgumentError("support", "applies to slide constraints only", value=self.kind.value)

    @classmethod
    def free(cls) -> "ManifoldConstraint":
        return cls(kind=ConstraintKind.NONE, grasp=np.eye(4))

    @classmethod
    def at(cls, kind: ConstraintKind | str, robot: RobotModel, data: pin.Data, q: Sequence[float],
           grasp: Transform | None = None, *, support: SupportRegion | None = None) -> "ManifoldConstraint":
        """The constraint of `kind` whose manifold passes through configuration `q`."""
        kind = ConstraintKind(kind)
        grasp = np.eye(4) if grasp is None else np.asarray(grasp, dtype=float)
        if kind is ConstraintKind.NONE:
            return cls(kind=kind, grasp=grasp)
        T = object_pose(robot, data, q, grasp)
        up = T[:3, :3].T @ np.array([0.0, 0.0, 1.0])
        return cls(kind=kind, grasp=grasp, z0=float(T[2, 3]), up_in_object=tuple(float(v) for v in up),
                   support=support)

    @property
    def dim(self) -> int:
        return {ConstraintKind.NONE: 0, ConstraintKind.SLIDE: 3, ConstraintKind.UPRIGHT: 2}[self.kind]

    def key(self, decimals: int = 6) -> tuple:
        """Hashable identity of the manifold, for roadmap reuse."""
        return (self.kind.value, tuple(np.round(self.grasp, decimals).ravel()), round(self.z0, decimals),
                tuple(round(v, decimals) for v in self.up_in_object),
                None if self.support is None else self.support.key(decimals))

    def support_slack(self, robot: RobotModel, data: pin.Data, q: Sequence[float]) -> float:
        """The support rule at `q` (m inside the inset table top; negative: broken), with
        Pinocchio; +inf without a rule."""
        if self.support is None:
            return math.inf
        return self.support.slack(object_pose(robot, data, q, self.grasp))

    def deviation(self, robot: RobotModel, data: pin.Data, q: Sequence[float]) -> tuple[float, float]:
        """(height error m, tilt error rad) at `q`, computed with Pinocchio (not the core)."""
        if self.kind is ConstraintKind.NONE:
            return 0.0, 0.0
        T = object_pose(robot, data, q, self.grasp)
        w = T[:3, :3] @ np.asarray(self.up_in_object)
        tilt = math.acos(max(-1.0, min(1.0, float(w[2]) / float(np.linalg.norm(w)))))
        height = abs(float(T[2, 3]) - self.z0) if self.kind is ConstraintKind.SLIDE else 0.0
        return height, tilt


def object_pose(robot: RobotModel, data: pin.Data, q: Sequence[float], grasp: Transform) -> Transform:
    """World pose of an object held in `grasp`: FK_ee(q) · T_ee_grasp · grasp⁻¹ (FORMATS.md)."""
    qp = robot.configuration(np.asarray(q, dtype=float))
    pin.framesForwardKinematics(robot.model, data, qp)
    return np.asarray(data.oMf[robot.ee_frame_id].homogeneous) @ robot.T_ee_grasp @ invert(grasp)


def _support(part: Part, direction: np.ndarray) -> tuple[float, float]:
    """(min, max) of the part's points projected on `direction` (object frame)."""
    R, p = part.pose[:3, :3], part.pose[:3, 3]
    d_local = R.T @ direction
    c = float(direction @ p)
    shape = part.shape
    if isinstance(shape, Box):
        h = float(np.abs(d_local) @ (0.5 * np.asarray(shape.size)))
    elif isinstance(shape, Cylinder):
        along = abs(float(d_local[2]))
        h = shape.radius * math.sqrt(max(0.0, 1.0 - along * along)) + 0.5 * shape.length * along
    elif isinstance(shape, Sphere):
        h = shape.radius
    elif isinstance(shape, (Mesh, TriangleMesh)):
        from ..collision import shape_arrays  # noqa: PLC0415

        _, vertices, _ = shape_arrays(shape)
        proj = np.asarray(vertices) @ d_local
        return c + float(proj.min()), c + float(proj.max())
    else:  # pragma: no cover - specs admit no other shape
        raise InvalidArgumentError("part", f"unknown shape {shape!r}")
    return c - h, c + h


@lru_cache(maxsize=256)
def _part_mesh(part: Part):  # -> trimesh.Trimesh (imported lazily)
    from ..meshes import shape_mesh

    return shape_mesh(part.shape, part.pose, "part.shape")


def _slab_extent(part: Part, origin: np.ndarray, slabs: tuple[tuple[np.ndarray, float], ...],
                 axis: np.ndarray) -> tuple[float, float] | None:
    """(min, max) along `axis` of the part cut to the slabs |n·(x − origin)| <= h, or None
    if nothing of it lies there: the pads close on that piece, not on the whole part (a
    long bar held near one end, its closing axis a few degrees off square, is as wide
    as the bar at the pads, not as the bar's shadow along the tilted axis)."""
    from trimesh.intersections import slice_mesh_plane  # noqa: PLC0415

    mesh = _part_mesh(part)
    for normal, half in slabs:
        for sign in (1.0, -1.0):
            mesh = slice_mesh_plane(mesh, plane_normal=-sign * normal, plane_origin=origin + sign * half * normal)
            if mesh is None or len(mesh.vertices) == 0 or len(mesh.faces) == 0:
                return None
    # the cut solid's extremes lie on its boundary, which the uncapped cut keeps: original
    # faces inside the slab, and the new vertices where faces cross the slab's planes
    proj = np.asarray(mesh.vertices) @ axis
    return float(proj.min()), float(proj.max())


def object_width_along(parts: Sequence[Part], grasp: Transform, *, pad_half_length_m: float = 0.03,
                       pad_half_height_m: float = 0.0135) -> float:
    """Pad opening (m) that just encloses the object between the fingers.

    Only parts that reach into the pads' swept slab (within `pad_half_length_m` along the
    fingers and `pad_half_height_m` across them, about the grasp origin) count: a hammer
    held by the handle closes on the handle, not on the head. The fingers close
    symmetrically about the grasp origin, so the opening is twice the farther extent.
    """
    return float(object_widths_along(parts, np.asarray(grasp, dtype=float)[None], pad_half_length_m=pad_half_length_m,
                                     pad_half_height_m=pad_half_height_m)[0])


def object_widths_along(parts: Sequence[Part], grasps: np.ndarray, *, pad_half_length_m: float = 0.03,
                        pad_half_height_m: float = 0.0135) -> np.ndarray:
    """(K,) `object_width_along` of many grasps (K, 4, 4) at once: a perceived object's
    mesh vertices are tested against every grasp's slab in the compiled core."""
    G = np.ascontiguousarray(np.asarray(grasps, dtype=float).reshape(-1, 4, 4))
    c = np.sum(G[:, :3, 1] * G[:, :3, 3], axis=1)  # the grasp origin on the closing axis
    lo, hi = np.full(len(G), np.inf), np.full(len(G), -np.inf)
    for part in parts:
        if isinstance(part.shape, TriangleMesh):
            # a perceived object is one mesh: only the vertices inside the slab count
            # (its height-map mesh has a vertex at every grid corner, so they sample it)
            v = part.shape.vertices @ part.pose[:3, :3].T + part.pose[:3, 3]
            part_lo, part_hi = _lazyprm.slab_extents(v, G, pad_half_length_m, pad_half_height_m)
            lo, hi = np.minimum(lo, part_lo), np.maximum(hi, part_hi)
        else:
            for k, g in enumerate(G):
                clipped = _primitive_extent(part, g, pad_half_length_m, pad_half_height_m)
                if clipped is not None:
                    lo[k], hi[k] = min(lo[k], clipped[0]), max(hi[k], clipped[1])
    for k in np.flatnonzero(~np.isfinite(lo)):  # no part reaches the pads: the whole object's extent
        extents = [_support(p, G[k, :3, 1]) for p in parts]
        lo[k], hi[k] = min(e[0] for e in extents), max(e[1] for e in extents)
    return 2.0 * np.maximum(np.maximum(hi - c, c - lo), 0.0)


def _primitive_extent(part: Part, grasp: np.ndarray, pad_half_length_m: float,
                      pad_half_height_m: float) -> tuple[float, float] | None:
    """Extent along a grasp's closing axis of a primitive part cut to the pads' slab (None: outside it)."""
    origin, axis, along, across = grasp[:3, 3], grasp[:3, 1], grasp[:3, 0], grasp[:3, 2]
    for direction, half in ((along, pad_half_length_m), (across, pad_half_height_m)):
        lo, hi = _support(part, direction)
        c = float(direction @ origin)
        if hi < c - half or lo > c + half:
            return None
    return _slab_extent(part, origin, ((along, pad_half_length_m), (across, pad_half_height_m)), axis)
