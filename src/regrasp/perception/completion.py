"""Table completion: a partial object cloud extruded down to the table it rests on.

A single view from above sees the top faces whole, so extruding every visible point
straight down to the table plane recovers the occluded back walls of boxes and cans
(the paper's "imaginary table point cloud"). The result, `CompletedShape`, is a height
map over a footprint grid; the object model, the grasp predictor, the COM predictors
and the placements all build on it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.spatial import ConvexHull, QhullError

from ..errors import InvalidArgumentError
from ..geometry import Transform
from .clouds import Plane, PointCloud

__all__ = ["CompletedShape", "complete_on_table"]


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


