"""The default grasp predictor: antipodal grasps on the table-completed object.

`AntipodalGraspPredictor` samples contact pairs on the table-completed object (see
`regrasp.perception.completion`): a single view misses the far side of the object, so
the near contact is a point of the completed surface and the far contact is found where
the closing line leaves the completed solid. Each pair whose line lies in both friction
cones becomes grasps at several approach directions around the closing axis (top-down
through side-on) and depths; those whose fingers or palm hit the table plane, the object
or the scene's other points are dropped. Their quality is `regrasp.grasps`'s business.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import ConvexHull, QhullError, cKDTree

from .. import _lazyprm
from ..errors import InvalidArgumentError
from ..geometry import finite_array
from .clouds import Plane, PointCloud, estimate_normals, estimate_table_plane
from .completion import CompletedShape, complete_on_table
from .predictors import Grasps, GripperGeometry

log = logging.getLogger(__name__)

__all__ = ["PAD_COMPLIANCE_M", "AntipodalGraspPredictor", "AntipodalSettings", "pads_seat"]


@dataclass(frozen=True, kw_only=True)
class AntipodalSettings:
    """Settings of `AntipodalGraspPredictor` (lengths in m, angles in rad).

    friction: Coulomb coefficient; the friction cone's half-angle is atan(friction).
    n_seeds: near contacts sampled on the completed surface. Where the object's
      high-quality grasps are few, they are found only with many seeds: the grasps of a
      hammer that both seat its faces flush and pass near its COM lie on a 1.4 cm strip of
      the handle next to the head (400 seeds left hammer-far without one).
    approach_angles_rad: approach directions about the closing axis; 0 is top-down
      (x along the table's downward normal), ±π/2 side-on.
    depth_offsets_m: how far toward the fingertips the contacts sit from the grasp
      origin (0: between the pad centres); deeper offsets let the tips clear the table
      on low objects.
    min_width_m: narrowest contact pair.
    table_clearance_m: least height of every gripper box corner above the table.
    table_band_m: scene points this close to the table plane are the table itself.
    object_tolerance_m: scene points this close to an object point are the object.
    crop_radius_m: scene points farther than this from the object are ignored.
    obstacle_voxel_m: scene points are thinned to one per voxel of this size.
    cell_m: footprint cell of the table completion.
    position_resolution_m / angle_resolution_rad: two grasps closer than this in origin
      and axes (object frame) are one; the better-scoring one is kept.
    max_grasps: most grasps returned (best scores first).
    complete_with_table: complete the view with the table before sampling; False uses
      the cloud as it is (for a complete, fused cloud; normals estimated if missing).
    complete_obstacles: treat the other scene points as solid down to the table too,
      so that obstacle faces hidden behind the object still block the fingers.
    flat_pads: keep only grasps whose flat pads squeeze the object without turning it
      (`pads_seat`); False keeps every pair in the friction cones (point fingers).
    """

    friction: float = 0.6
    n_seeds: int = 1200
    approach_angles_rad: tuple[float, ...] = tuple(float(a) for a in np.radians(np.arange(-90.0, 90.1, 15.0)))
    depth_offsets_m: tuple[float, ...] = (0.0, 0.01, 0.02)
    min_width_m: float = 0.005
    table_clearance_m: float = 0.003
    table_band_m: float = 0.005
    object_tolerance_m: float = 0.002
    crop_radius_m: float = 0.5
    obstacle_voxel_m: float = 0.004
    cell_m: float = 0.004
    position_resolution_m: float = 0.005
    angle_resolution_rad: float = math.radians(10.0)
    max_grasps: int = 1000
    complete_with_table: bool = True
    complete_obstacles: bool = True
    flat_pads: bool = True

    def __post_init__(self) -> None:
        if not (math.isfinite(self.friction) and self.friction > 0):
            raise InvalidArgumentError("friction", "must be a positive coefficient", value=self.friction)
        for name in ("n_seeds", "max_grasps"):
            value = getattr(self, name)
            if not (isinstance(value, (int, np.integer)) and value >= 1):
                raise InvalidArgumentError(name, "must be a positive integer", value=value)
        if not self.approach_angles_rad:
            raise InvalidArgumentError("approach_angles_rad", "must not be empty")
        if not self.depth_offsets_m:
            raise InvalidArgumentError("depth_offsets_m", "must not be empty")
        for name in ("min_width_m", "table_clearance_m", "table_band_m", "object_tolerance_m",
                     "crop_radius_m", "obstacle_voxel_m", "cell_m", "position_resolution_m", "angle_resolution_rad"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise InvalidArgumentError(name, "must be non-negative and finite", value=value)
        if self.cell_m <= 0:
            raise InvalidArgumentError("cell_m", "must be positive", value=self.cell_m)


@dataclass(frozen=True, eq=False)
class _Candidates:
    rot: np.ndarray      # (K,3,3) grasp frames in the world (columns x, y, z)
    origin: np.ndarray   # (K,3)
    width: np.ndarray    # (K,)
    antipodal: np.ndarray  # (K,) in [0, 1]
    centre: np.ndarray   # (K,3) midpoint of the contacts
    depth: np.ndarray    # (K,) depth offset (m)

    def take(self, keep: np.ndarray) -> _Candidates:
        return _Candidates(self.rot[keep], self.origin[keep], self.width[keep], self.antipodal[keep],
                           self.centre[keep], self.depth[keep])


@dataclass(frozen=True, kw_only=True, eq=False)
class AntipodalGraspPredictor:
    """Default `GraspPredictor`: antipodal grasps on the table-completed object cloud.

    `table_plane` is the support plane (default: estimated from the scene cloud each
    call, `estimate_table_plane`). Deterministic: each call draws from a fresh
    generator seeded with `seed`, so the same clouds give the same grasps.
    """

    gripper: GripperGeometry = field(default_factory=GripperGeometry)
    settings: AntipodalSettings = field(default_factory=AntipodalSettings)
    table_plane: Plane | None = None
    seed: int = 0

    def __call__(self, scene_cloud: PointCloud, object_cloud: PointCloud) -> Grasps:
        if object_cloud.object_pose is None:
            raise InvalidArgumentError("object_cloud.object_pose",
                                       "is required: grasps are returned in the object frame")
        world, widths, scores = self.predict_world(scene_cloud, object_cloud)
        grasps = Grasps.from_world(world, object_cloud.object_pose, widths, scores)
        return _canonical_unique(grasps, self.settings)

    def predict_world(self, scene_cloud: PointCloud, object_cloud: PointCloud
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World grasp poses (K,4,4), widths (K,) and scores (K,), before de-duplication."""
        st = self.settings
        rng = np.random.default_rng(self.seed)
        plane = self.table_plane if self.table_plane is not None else estimate_table_plane(scene_cloud, object_cloud)
        if st.complete_with_table:
            shape = complete_on_table(object_cloud, plane, cell_m=st.cell_m)
            surf_p, surf_n = shape.surface()
            centroid = shape.centroid_world()
        else:
            shape = None
            surf_p = object_cloud.points
            surf_n = object_cloud.normals if object_cloud.normals is not None else estimate_normals(object_cloud)
            centroid = surf_p.mean(axis=0)
        radius = float(np.linalg.norm(surf_p - centroid, axis=1).max()) + 1e-9

        cand = self._pairs_and_frames(surf_p, surf_n, plane, shape, rng)
        n_all = len(cand.width)
        cand = cand.take(self._clear_of_table(cand, plane))
        n_table = len(cand.width)
        hull = _hull_vertices(surf_p)
        cand = cand.take(self._clear_of_points(cand, surf_p, hull, shape))
        n_object = len(cand.width)
        obstacles = _obstacle_points(scene_cloud, object_cloud, plane, centroid, radius, st)
        obstacle_shape = None
        if st.complete_obstacles and len(obstacles) >= 10:
            # What rests on the table is solid down to it: this fills the parts of
            # obstacles hidden behind the object or each other from their visible tops.
            obstacle_shape = complete_on_table(PointCloud(obstacles), plane, cell_m=st.cell_m,
                                               min_height_m=st.table_band_m, fill_holes=False)
            obstacles = np.concatenate([obstacles, obstacle_shape.surface()[0]])
        cand = cand.take(self._clear_of_points(cand, obstacles, None, obstacle_shape))
        n_scene = len(cand.width)
        if st.flat_pads and n_scene:
            poses = np.zeros((n_scene, 4, 4))
            poses[:, :3, :3], poses[:, :3, 3], poses[:, 3, 3] = cand.rot, cand.origin, 1.0
            cand = cand.take(pads_seat(poses, surf_p, surf_n, st.friction, self.gripper))
        log.debug("grasp candidates: %d, clear of table %d, of the object %d, of the scene %d, seated by the pads %d",
                  n_all, n_table, n_object, n_scene, len(cand.width))

        centring = 1.0 - np.clip(np.linalg.norm(cand.centre - centroid, axis=1) / radius, 0.0, 1.0)
        max_depth = max(st.depth_offsets_m)
        shallow = 1.0 - cand.depth / max_depth if max_depth > 0 else np.ones(len(cand.depth))
        scores = np.clip(0.5 * cand.antipodal + 0.3 * centring + 0.2 * shallow, 0.0, 1.0)
        poses = np.zeros((len(cand.width), 4, 4))
        poses[:, :3, :3] = cand.rot
        poses[:, :3, 3] = cand.origin
        poses[:, 3, 3] = 1.0
        return poses, cand.width, scores

    # -- contact pairs ----------------------------------------------------------------

    def _pairs_and_frames(self, surf_p: np.ndarray, surf_n: np.ndarray, plane: Plane,
                          shape: CompletedShape | None, rng: np.random.Generator) -> _Candidates:
        st, gr = self.settings, self.gripper
        cos_cone = math.cos(math.atan(st.friction))
        up = plane.normal
        # Seeds whose closing line would be within the friction cone of the table normal
        # need a finger under the object: impossible while it rests on the table.
        seeds = np.nonzero(np.abs(surf_n @ up) < cos_cone)[0]
        if len(seeds) == 0:
            return _empty_candidates()
        if len(seeds) > st.n_seeds:
            seeds = np.sort(rng.choice(seeds, size=st.n_seeds, replace=False))
        p1, n1 = surf_p[seeds], surf_n[seeds]

        # March along the closing line -n1 and take the first surface point that faces
        # along it: where the line leaves the (completed) solid.
        spacing = st.cell_m if shape is not None else _median_spacing(surf_p)
        step = 0.5 * spacing
        w_max = gr.max_grasp_width_m
        ts = np.arange(max(st.min_width_m, step), w_max + step, step)
        probes = p1[:, None, :] - ts[None, :, None] * n1[:, None, :]
        tree = cKDTree(surf_p)
        dist, idx = tree.query(probes.reshape(-1, 3), k=1, distance_upper_bound=0.75 * spacing)
        dist, idx = dist.reshape(len(p1), len(ts)), idx.reshape(len(p1), len(ts))
        hit = np.isfinite(dist)
        idx_safe = np.where(hit, idx, 0)
        faces_out = np.einsum("mjk,mk->mj", surf_n[idx_safe], -n1) >= cos_cone
        exit_ = hit & faces_out
        has = exit_.any(axis=1)
        first = np.argmax(exit_, axis=1)
        rows = np.nonzero(has)[0]
        j2 = idx_safe[rows, first[rows]]
        p1, n1 = p1[rows], n1[rows]
        p2, n2 = surf_p[j2], surf_n[j2]
        chord = p2 - p1
        width = np.linalg.norm(chord, axis=1)
        ok = (width >= st.min_width_m) & (width <= w_max)
        u = chord / np.maximum(width, 1e-12)[:, None]
        c1 = -np.einsum("ij,ij->i", n1, u)
        c2 = np.einsum("ij,ij->i", n2, u)
        ok &= (c1 >= cos_cone) & (c2 >= cos_cone)
        p1, p2, u, width = p1[ok], p2[ok], u[ok], width[ok]
        antipodal = (np.minimum(c1[ok], c2[ok]) - cos_cone) / (1.0 - cos_cone)
        if len(u) == 0:
            return _empty_candidates()

        # Grasp frames: y = closing axis; x turns about y from top-down (θ = 0) to side-on.
        down = -up
        e1 = down - (u @ down)[:, None] * u
        norm = np.linalg.norm(e1, axis=1)
        vertical = norm < 1e-6
        if vertical.any():  # closing axis along the table normal: any horizontal reference
            alt = np.cross(u[vertical], np.array([1.0, 0.0, 0.0]))
            bad = np.linalg.norm(alt, axis=1) < 1e-6
            alt[bad] = np.cross(u[vertical][bad], np.array([0.0, 1.0, 0.0]))
            e1[vertical] = alt
            norm = np.linalg.norm(e1, axis=1)
        e1 /= norm[:, None]
        e2 = np.cross(u, e1)
        theta = np.asarray(st.approach_angles_rad, dtype=float)
        depth = np.asarray(st.depth_offsets_m, dtype=float)
        n_pair, n_th, n_d = len(u), len(theta), len(depth)
        x = (np.cos(theta)[None, :, None] * e1[:, None, :] + np.sin(theta)[None, :, None] * e2[:, None, :])
        x = np.broadcast_to(x[:, :, None, :], (n_pair, n_th, n_d, 3)).reshape(-1, 3)
        y = np.broadcast_to(u[:, None, None, :], (n_pair, n_th, n_d, 3)).reshape(-1, 3)
        z = np.cross(x, y)
        centre = np.broadcast_to((0.5 * (p1 + p2))[:, None, None, :], (n_pair, n_th, n_d, 3)).reshape(-1, 3)
        dep = np.broadcast_to(depth[None, None, :], (n_pair, n_th, n_d)).reshape(-1)
        origin = centre - dep[:, None] * x
        rot = np.stack([x, y, z], axis=2)
        rep = n_th * n_d
        return _Candidates(rot, origin, np.repeat(width, rep), np.repeat(antipodal, rep), centre, dep)

    # -- collision ----------------------------------------------------------------------

    def _clear_of_table(self, cand: _Candidates, plane: Plane) -> np.ndarray:
        """Every corner of the fingers and the palm at least `table_clearance_m` above the plane."""
        if len(cand.width) == 0:
            return np.zeros(0, dtype=bool)
        centres, half = self.gripper.boxes()
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
        corners = (centres[:, None, :] + signs[None, :, :] * half[:, None, :]).reshape(-1, 3)  # (24,3)
        normal_local = np.einsum("kji,j->ki", cand.rot, plane.normal)                       # Rᵀn
        heights = plane.signed_distance(cand.origin)[:, None] + normal_local @ corners.T
        return heights.min(axis=1) >= self.settings.table_clearance_m

    def _clear_of_points(self, cand: _Candidates, points: np.ndarray, hull: np.ndarray | None,
                         solid: CompletedShape | None) -> np.ndarray:
        """No point strictly inside a finger or the palm (fingers fully open), and no
        box lattice point (corners, edge and face midpoints, centre) inside `solid`.

        Per candidate and box (compiled, `_lazyprm.boxes_clear`): a box separated from
        `hull` (a convex set holding all points) along one of its axes is clear; else
        every point in the grid cells the box overlaps is tested, up to the first inside.
        The lattice test catches a box wholly inside a solid, which holds no point.
        """
        k = len(cand.width)
        if k == 0 or len(points) == 0:
            return np.ones(k, dtype=bool)
        centres, half = self.gripper.boxes()
        free = np.ones(k, dtype=bool)
        _lazyprm.boxes_clear(points, np.zeros((0, 3)) if hull is None else hull, cand.rot, cand.origin, centres, half,
                             _GRID_CELL_M, free)
        if solid is not None and free.any():
            grid = np.array([[a, b, c] for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1)], dtype=float)
            lattice = (centres[:, None, :] + grid[None, :, :] * half[:, None, :]).reshape(-1, 3)
            _lazyprm.lattice_clear(cand.rot, cand.origin, lattice, solid.frame, solid.cell_m, solid.heights_m, free)
        return free


_GRID_CELL_M = 0.01
"""Cell of the point grid the compiled box tests bucket points in (m): about a finger's size."""


PAD_COMPLIANCE_M = 0.002
"""How far a squeezed pad conforms to the surface (m): points within this of the first one
a rigid flat pad meets touch it too (rubber pads, and the completed cloud's few-mm grain)."""


def pads_seat(grasp_poses: np.ndarray, surface_object: np.ndarray, normals_object: np.ndarray, friction: float,
              gripper: GripperGeometry | None = None, *, compliance_m: float = PAD_COMPLIANCE_M) -> np.ndarray:
    """Whether each grasp's flat pads squeeze the object without turning it, (K,) bool.

    A contact pair in both friction cones is antipodal for point fingers. The Fetch's
    pads are flat: a pad meeting a face at an angle touches it only along the pad's
    leading edge, and the two pads' edges sit on opposite sides, so the squeeze is a
    couple that turns the object until the faces are flush (a hammer head gripped at
    24° to its face turns 0.24 rad as the fingers close). Per pad, the contact is where
    a rigid pad closing from the open jaw first meets the surface (the points within its
    footprint and the opening, within `compliance_m` of the first), with the mean
    surface normal there. The grasp holds still when the line between the two contacts
    lies in both friction cones (two forces in equilibrium). A grasp whose pads touch
    nothing is not judged here (True): `contact_torques` gives it no holding.
    """
    geom = gripper or GripperGeometry()
    poses = finite_array(np.asarray(grasp_poses, dtype=float).reshape(-1, 4, 4), "grasp_poses", (None, 4, 4))
    pts = finite_array(surface_object, "surface_object", (None, 3))
    nrm = finite_array(normals_object, "normals_object", (len(pts), 3))
    if not (math.isfinite(friction) and friction > 0):
        raise InvalidArgumentError("friction", "must be a positive coefficient", value=friction)
    if not (math.isfinite(compliance_m) and compliance_m >= 0):
        raise InvalidArgumentError("compliance_m", "must be a non-negative length (m)", value=compliance_m)
    if len(poses) == 0:
        return np.ones(0, dtype=bool)
    return _lazyprm.pads_seat(poses, pts, nrm, geom.finger_tip_x_m - geom.finger_length_m, geom.finger_tip_x_m,
                              0.5 * geom.finger_height_m, 0.5 * geom.max_opening_m, compliance_m,
                              math.cos(math.atan(friction)), _GRID_CELL_M)


def _empty_candidates() -> _Candidates:
    return _Candidates(np.zeros((0, 3, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros(0), np.zeros((0, 3)),
                       np.zeros(0))


def _median_spacing(points: np.ndarray) -> float:
    if len(points) < 2:
        return 0.004
    d, _ = cKDTree(points).query(points, k=2)
    return float(max(np.median(d[:, 1]), 1e-4))


def _hull_vertices(points: np.ndarray) -> np.ndarray:
    """Vertices of the convex hull of `points` (all points if the hull is degenerate)."""
    try:
        return points[ConvexHull(points).vertices]
    except (QhullError, ValueError):
        return points


def _voxel_downsample(points: np.ndarray, voxel_m: float) -> np.ndarray:
    """One point per occupied voxel (the lowest-index one), in input order."""
    if len(points) == 0 or voxel_m <= 0:
        return points
    keys = np.floor(points / voxel_m).astype(np.int64)
    _, first = np.unique(keys, axis=0, return_index=True)
    return points[np.sort(first)]


def _obstacle_points(scene_cloud: PointCloud, object_cloud: PointCloud, plane: Plane, centre: np.ndarray,
                     object_radius_m: float, st: AntipodalSettings) -> np.ndarray:
    """Scene points that are neither the object, nor the table, nor out of the gripper's
    reach around the object, thinned to one per `obstacle_voxel_m` voxel."""
    pts = scene_cloud.points
    keep = np.linalg.norm(pts - centre, axis=1) <= min(st.crop_radius_m, object_radius_m + _REACH_M)
    keep &= plane.signed_distance(pts) > st.table_band_m
    if keep.any() and len(object_cloud):
        d, _ = cKDTree(object_cloud.points).query(pts[keep], k=1, distance_upper_bound=st.object_tolerance_m)
        idx = np.nonzero(keep)[0]
        keep[idx[np.isfinite(d)]] = False
    return _voxel_downsample(pts[keep], st.obstacle_voxel_m)


_REACH_M = 0.25  # farther than this from the object's surface no gripper box reaches


_CANON = np.array([0.267, 0.802, 0.535])  # a generic direction: no grasp axis is ⊥ to it by design


def _canonical_unique(grasps: Grasps, st: AntipodalSettings) -> Grasps:
    """One representative per physical grasp: y turned to a fixed half-space (a 180°
    turn about x is the same grasp for a symmetric jaw), then near-duplicates merged
    (the best score kept), best scores first, at most `max_grasps`."""
    if len(grasps) == 0:
        return grasps
    poses = np.array(grasps.poses)
    flip = poses[:, :3, 1] @ _CANON < 0
    poses[flip, :3, 1:3] *= -1
    keys = np.concatenate([np.floor(poses[:, :3, 3] / max(st.position_resolution_m, 1e-9)),
                           np.round(poses[:, :3, 0] / max(st.angle_resolution_rad, 1e-9)),
                           np.round(poses[:, :3, 1] / max(st.angle_resolution_rad, 1e-9))], axis=1)
    order = np.argsort(-grasps.scores, kind="stable")
    _, first = np.unique(keys[order].astype(np.int64), axis=0, return_index=True)
    keep = order[np.sort(first)][: st.max_grasps]
    return Grasps(poses[keep], grasps.widths[keep], grasps.scores[keep])
