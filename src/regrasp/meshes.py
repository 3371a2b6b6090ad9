"""Triangle mesh files (STL, OBJ, PLY) read once and checked where they enter.

A mesh that trimesh reads without complaint can still be useless: a one-point OBJ, an
STL whose triangles all collapse to a line, float32 coordinates that overflowed to
infinity. The collision core would refuse such a mesh only when a checker is built,
far from the file that caused it; here it is refused as the file is read, with the
file's name and what is wrong.
"""

from __future__ import annotations

import logging
import warnings
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np

from .errors import InvalidArgumentError
from .geometry import Transform
from .specs import Box, Cylinder, Mesh, Shape, Sphere, TriangleMesh

if TYPE_CHECKING:
    import trimesh

log = logging.getLogger(__name__)

MAX_MESH_EXTENT_M = 1e3
"""Largest |coordinate| (m, after scaling) of a mesh vertex: no object or obstacle of a
table-top scene is a kilometre across, and beyond it float rounding eats the contacts."""
MIN_MESH_AREA_M2 = 1e-12
"""Smallest total triangle area (m², after scaling) of a usable mesh."""


def mesh_problem(vertices: np.ndarray, faces: np.ndarray) -> str | None:
    """Why a (scaled) vertex/face array pair is not a usable collision mesh, or None."""
    if faces.ndim != 2 or faces.shape[1] != 3 or len(faces) == 0:
        return "has no triangles"
    if vertices.ndim != 2 or vertices.shape[1] != 3 or len(vertices) < 3:
        return f"has {len(vertices)} vertices (at least 3 needed)"
    if faces.min() < 0 or faces.max() >= len(vertices):
        return "has triangles indexing missing vertices"
    if not np.all(np.isfinite(vertices)):
        return "has NaN or infinite coordinates (overflowed float32 values?)"
    extent = float(np.max(np.abs(vertices)))
    if extent > MAX_MESH_EXTENT_M:
        return f"has coordinates up to {extent:.3g} m (allowed: within {MAX_MESH_EXTENT_M:g} m after scaling)"
    used = np.unique(faces.ravel())
    if len(np.unique(vertices[used], axis=0)) < 3:
        return "reduces to fewer than 3 distinct vertices"
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    area = 0.5 * float(np.linalg.norm(np.cross(b - a, c - a), axis=1).sum())
    if not area > MIN_MESH_AREA_M2:
        return f"is degenerate: its triangles have a total area of {area:.3g} m² (all collapse to a line or a point)"
    return None


@lru_cache(maxsize=64)
def load_mesh(path: str, scale: tuple[float, float, float] = (1.0, 1.0, 1.0)) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (N, 3) float64 in metres, faces (M, 3) int32) of a mesh file, read-only.

    Raises `InvalidArgumentError` naming the file when it cannot be read or is degenerate.
    """
    import trimesh  # noqa: PLC0415 - only for scenes with mesh shapes

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # overflow in a float32 file: judged below
            mesh = trimesh.load(path, force="mesh")
            raw_vertices = np.asarray(mesh.vertices, dtype=float)
            raw_faces = np.asarray(mesh.faces)
    except Exception as exc:  # trimesh raises many types for bad files
        raise InvalidArgumentError("mesh", f"cannot read mesh file {path}: {type(exc).__name__}: {exc}") from None
    with np.errstate(all="ignore"):
        vertices = raw_vertices.reshape(-1, 3) * np.asarray(scale, dtype=float)
    if raw_faces.size and (raw_faces.dtype.kind not in "iu" or raw_faces.max() > np.iinfo(np.int32).max):
        raise InvalidArgumentError("mesh", f"mesh file {path} has invalid triangle indices")
    faces = raw_faces.reshape(-1, 3).astype(np.int32)
    with np.errstate(all="ignore"):
        problem = mesh_problem(vertices, faces)
    if problem:
        raise InvalidArgumentError("mesh", f"mesh file {path} {problem}")
    vertices.setflags(write=False)
    faces.setflags(write=False)
    return vertices, faces


def shape_mesh(shape: Shape, pose: Transform, name: str) -> trimesh.Trimesh:
    """A triangle mesh of `shape` placed at `pose` (world, m); `name` names the shape in errors."""
    import trimesh  # noqa: PLC0415 - only where meshes are built

    if isinstance(shape, Box):
        mesh = trimesh.creation.box(extents=shape.size)
    elif isinstance(shape, Cylinder):
        mesh = trimesh.creation.cylinder(radius=shape.radius, height=shape.length, sections=64)
    elif isinstance(shape, Sphere):
        mesh = trimesh.creation.icosphere(subdivisions=3, radius=shape.radius)
    elif isinstance(shape, Mesh):
        try:
            mesh = trimesh.load(str(shape.file), force="mesh")
        except Exception as exc:  # trimesh raises many types for unreadable files
            raise InvalidArgumentError(f"{name}.file", f"cannot be loaded as a mesh ({exc})",
                                       value=str(shape.file)) from None
        mesh.apply_transform(np.diag([*np.broadcast_to(shape.scale, 3), 1.0]))
    elif isinstance(shape, TriangleMesh):
        mesh = trimesh.Trimesh(vertices=np.array(shape.vertices), faces=np.array(shape.faces), process=False)
    else:
        raise InvalidArgumentError(name, "unknown shape type", value=type(shape).__name__)
    mesh.apply_transform(pose)
    return mesh
