"""Where is the object now? Planar registration of a new view against the last model.

After a slide the robot knows where it meant to leave the object; friction and slip
decide where it really is. A new view is registered against the model built from the
previous view: the object rests on the table, so only x, y and yaw are estimated
(trimmed ICP in the table plane, every observed point matched to the nearest point of
the last view or of the walls its completion added, see `_reference`). The estimate is the pose of the same object frame the user
stated the goal in, so the goal keeps its meaning across re-plans.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass, replace

import numpy as np
from scipy.spatial import cKDTree

from ..errors import InvalidArgumentError
from ..geometry import Transform
from .object_model import ObjectModel

__all__ = ["PlanarFit", "register_all_round", "register_planar", "register_shift", "turned_about"]


@dataclass(frozen=True, kw_only=True, eq=False)
class PlanarFit:
    """The registered pose, how well the view fits the model there (trimmed RMS, m) and
    the share of the view's points within `COVER_M` of the model's surface. A fit of
    `register_all_round` also says how surely the view tells the yaw (`yaw_margin`)."""

    pose: Transform
    rms_m: float
    inlier_fraction: float
    iterations: int
    yaw_margin: float | None = None


START_YAWS_RAD: tuple[float, ...] = tuple(math.radians(d) for d in (0.0, -8.0, 8.0, -16.0, 16.0))
START_SHIFTS_M: tuple[float, ...] = (-0.03, -0.015, 0.015, 0.03)
"""Shifts (m) of further starting guesses along the object's long axis."""
"""Yaw offsets (rad) of the starting guesses: ICP alone finds the nearest minimum, and
a long object turned by a slip has one at every shift along its length."""


def register_planar(model: ObjectModel, points_world: np.ndarray, initial: Transform, *, iterations: int = 40,
                    trim: float = 0.8, tolerance_m: float = 1e-5) -> PlanarFit:
    """The world pose of the object frame that puts `points_world` on the model's surface.

    `initial` is where the object is expected (the plan's pose after the motion); the
    search moves it in x, y and yaw only. It starts from `initial` and from `initial`
    shifted by the difference of the two views' centroids, each turned by
    `START_YAWS_RAD` (and moved along its long axis), and keeps the fit that puts the
    most of the view on the model, the nearest of those equally good. The worst
    `1 - trim` of the matches are dropped each round, so points of a surface the last
    view did not show (and could not model) pull less.
    """
    pts = np.asarray(points_world, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 10 or not np.isfinite(pts).all():
        raise InvalidArgumentError("points_world", "must be a finite (N>=10, 3) array", value=pts.shape)
    if not 0.1 <= trim <= 1.0:
        raise InvalidArgumentError("trim", "must lie in [0.1, 1]", value=trim)
    initial = np.asarray(initial, dtype=float)
    reference = _reference_of(model)
    starts = _starts(model, reference, pts, initial)
    fits = [_icp(reference, pts, start, iterations=iterations, trim=trim, tolerance_m=tolerance_m)
            for start in starts]
    # Rank by how much of the view lies on the model (untrimmed): a bar fitted a few
    # centimetres along its own length fits as tightly where it overlaps, but its end
    # hangs off the model. Of the fits as good as the best (a symmetric object fits at
    # many yaws), the one nearest to where the plan put the object.
    best = max(f.inlier_fraction for f in fits)
    tied = [f for f in fits if f.inlier_fraction >= best - TIE_FRACTION]
    return min(tied, key=lambda f: _nearness(initial, f))


def register_all_round(model: ObjectModel, points_world: np.ndarray, initial: Transform, *,
                       tie_fraction: float = 0.01) -> PlanarFit:
    """`register_planar` near `initial`, and a search all the way round: `initial` turned
    about the view's centre every 10° (`ALL_ROUND_YAWS_RAD`), each turn shifted onto the
    view (`register_shift`'s ICP in x, y) and scored by the share of the view on the
    model; the best `REFINE_STARTS` turns searched again on the whole view, every 2°
    within 6° (`FINE_STEPS_DEG`). The near fit stands unless the search's best explains
    `tie_fraction` more of the view.

    Why: ICP moves a nearly round object's yaw hardly at all, and not always toward the
    truth. A dispenser the closing pads turned 31° in the hand fitted 13° off the grasp
    near the plan's pose (97 % of the view on the model) while the true pose puts all
    of it there. Scoring turns directly finds the yaw the view tells.

    `yaw_margin` of the result is the best score less the best score of a turn at least
    `YAW_APART_RAD` from it (both on the same stride of the view): near 0 for a view that
    fits every yaw alike (a can's), clearly positive for one that tells the yaw."""
    pts = np.asarray(points_world, dtype=float)
    near = register_planar(model, pts, initial)
    reference = _reference_of(model)
    initial = np.asarray(initial, dtype=float)
    centre = pts[:, :2].mean(axis=0)
    sparse = pts[::max(1, math.ceil(len(pts) / COARSE_POINTS))]

    def shifted(points: np.ndarray, yaw: float) -> PlanarFit:
        return _shift_icp(reference, points, turned_about(initial, centre, yaw), iterations=40, trim=0.8,
                          tolerance_m=1e-5)

    yaws = (0.0, *ALL_ROUND_YAWS_RAD)
    coarse = [shifted(sparse, yaw) for yaw in yaws]
    order = sorted(range(len(yaws)), key=lambda i: -coarse[i].inlier_fraction)[:REFINE_STARTS]
    fine = [(yaw, shifted(pts, yaw)) for i in order for yaw in yaws[i] + np.radians(FINE_STEPS_DEG)]
    best_yaw, other = max(fine, key=lambda item: item[1].inlier_fraction)
    fit = other if other.inlier_fraction > near.inlier_fraction + tie_fraction else near
    apart = [f.inlier_fraction for yaw, f in zip(yaws, coarse) if abs(_wrapped(yaw - best_yaw)) >= YAW_APART_RAD]
    margin = _on_model(reference, sparse, other.pose) - (max(apart) if apart else 0.0)
    return replace(fit, yaw_margin=float(margin))


def turned_about(pose: Transform, centre_xy: np.ndarray, yaw: float) -> Transform:
    """`pose` turned by `yaw` about the vertical line through `centre_xy` (world)."""
    c, s = math.cos(yaw), math.sin(yaw)
    turn = np.array([[c, -s], [s, c]])
    out = pose.copy()
    out[:2, :3] = turn @ pose[:2, :3]
    out[:2, 3] = centre_xy + turn @ (pose[:2, 3] - centre_xy)
    return out


def _on_model(reference: "_Reference", pts: np.ndarray, pose: Transform) -> float:
    """The share of the view within `COVER_M` of the model's surface with the object at `pose`."""
    return float(np.mean(reference.tree.query((pts - pose[:3, 3]) @ pose[:3, :3])[0] <= COVER_M))


def _wrapped(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


def _starts(model: ObjectModel, reference: "_Reference", pts: np.ndarray, initial: Transform) -> list[Transform]:
    """The starting guesses: `initial` and `initial` shifted by the difference of the two
    views' centroids, each turned by `START_YAWS_RAD` and moved along the object's long
    axis by `START_SHIFTS_M` (along a long object's axis the sides tell nothing and ICP
    creeps)."""
    seen_before = model.cloud @ initial[:3, :3].T + initial[:3, 3]   # the last view, moved as planned
    shifted = initial.copy()
    shifted[:2, 3] += pts[:, :2].mean(axis=0) - seen_before[:, :2].mean(axis=0)
    starts = []
    for base in (initial, shifted):
        for yaw in START_YAWS_RAD:
            start = base.copy()
            c, s = math.cos(yaw), math.sin(yaw)
            start[:3, :3] = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ base[:3, :3]
            starts.append(start)
    axis = initial[:2, :2] @ reference.long_axis
    for base in (initial, shifted):
        for step in START_SHIFTS_M:
            start = base.copy()
            start[:2, 3] += step * axis
            starts.append(start)
    return starts


def _nearness(initial: Transform, fit: PlanarFit) -> float:
    """How far a fit lies from `initial`, yaw counted at `PRIOR_LEVER_M` per radian."""
    return float(np.abs(_planar_offset(initial, fit.pose) * [1.0, 1.0, PRIOR_LEVER_M]).sum())


def register_shift(model: ObjectModel, points_world: np.ndarray, initial: Transform, *, iterations: int = 40,
                   trim: float = 0.8, tolerance_m: float = 1e-5) -> PlanarFit:
    """Like `register_planar`, but only x and y move: the yaw is `initial`'s.

    For a look whose yaw something surer than the camera fixes (a hand that held the
    object on a horizontal closing line cannot have turned it about the vertical): a
    model built from one view leans a fit toward showing its seen side to the camera,
    and for a nearly round object that lean is all the yaw the view "sees"."""
    pts = np.asarray(points_world, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 10 or not np.isfinite(pts).all():
        raise InvalidArgumentError("points_world", "must be a finite (N>=10, 3) array", value=pts.shape)
    return _shift_icp(_reference_of(model), pts, initial, iterations=iterations, trim=trim, tolerance_m=tolerance_m)


def _shift_icp(reference: "_Reference", pts: np.ndarray, initial: Transform, *, iterations: int, trim: float,
               tolerance_m: float) -> PlanarFit:
    """Trimmed ICP in x and y only (point to point), from `initial` and at its yaw."""
    tree = reference.tree
    pose = np.asarray(initial, dtype=float).copy()
    rms, done = math.inf, 0
    for done in range(1, iterations + 1):
        local = (pts - pose[:3, 3]) @ pose[:3, :3]
        dist, idx = tree.query(local)
        keep = (dist <= np.quantile(dist, trim)) & (dist <= NEAR_M)
        if keep.sum() < 10:
            keep = dist <= np.quantile(dist, trim)
        step = pose[:3, :3] @ (local[keep] - reference.points[idx[keep]]).mean(axis=0)   # world-frame mean residual
        pose[:2, 3] += step[:2]
        new_rms = float(np.sqrt(np.mean(dist[keep] ** 2)))
        converged = abs(rms - new_rms) < tolerance_m and float(np.hypot(*step[:2])) < tolerance_m
        rms = new_rms
        if converged:
            break
    on_model = _on_model(reference, pts, pose)
    return PlanarFit(pose=pose, rms_m=rms, inlier_fraction=on_model, iterations=done)


NEAR_M = 0.01
"""Farthest match (m) that counts, once the fit is under way."""
PRIOR_WEIGHT = 0.01
"""Weight of the pull toward the start, per sqrt(point), against 1 for each match."""
PRIOR_LEVER_M = 0.05
"""Metres one radian of yaw counts as, in the prior and in ranking fits."""
COVER_M = 0.004
"""A view point within this distance (m) of the model's surface lies on the model."""
TIE_FRACTION = 0.002
"""Fits whose share of view points on the model is within this of the best's explain
the view equally well."""
COARSE_POINTS = 600
"""`register_all_round` scores its turns on a stride of about this many of the view's
points: an ICP round queries the nearest model point of every view point (3 ms for a
4,500-point view), and the search shifts 36 turns onto the view."""
REFINE_STARTS = 2
"""How many of the all-round search's best turns it searches again, finer, on the whole view."""
ALL_ROUND_YAWS_RAD: tuple[float, ...] = tuple(math.radians(d) for d in range(10, 360, 10))
"""Turns of the initial pose that `register_all_round` scores (besides no turn)."""
FINE_STEPS_DEG: tuple[float, ...] = (-6.0, -4.0, -2.0, 0.0, 2.0, 4.0, 6.0)
"""Turns (degrees) about each of the all-round search's best yaws that it tries on the whole view."""
YAW_APART_RAD = math.radians(45.0)
"""`yaw_margin` weighs the fit against the best turn at least this far from it."""


@dataclass(frozen=True, eq=False)
class _Reference:
    """What a model offers registration, built once per model: the reference points
    (`_reference`), their normals, their k-d tree and the object's long axis in the table
    plane (object frame)."""

    points: np.ndarray
    normals: np.ndarray
    tree: cKDTree
    long_axis: np.ndarray


_REFERENCES: "weakref.WeakKeyDictionary[ObjectModel, _Reference]" = weakref.WeakKeyDictionary()


def _reference_of(model: ObjectModel) -> _Reference:
    """The model's `_Reference`, cached while the model lives (a look registers against
    one model many times: the near search, the wide search, the landing's two fits)."""
    ref = _REFERENCES.get(model)
    if ref is None:
        points, normals = _reference(model)
        xy = points[:, :2] - points[:, :2].mean(axis=0)
        ref = _Reference(points, normals, cKDTree(points), np.linalg.eigh(xy.T @ xy)[1][:, -1])
        _REFERENCES[model] = ref
    return ref


def _reference(model: ObjectModel) -> tuple[np.ndarray, np.ndarray]:
    """The points (object frame) a new view is matched to, and their normals: the last
    view's own points, and the walls of its completed shape that the last view did not
    see (the far end of a bar seen from another place), moved in by half a grid cell:
    the completion puts a wall at the outer edge of the boundary cells, on average half
    a cell outside the object, and only walls facing the camera would pull every fit
    that way."""
    seen = np.asarray(model.cloud, dtype=float)
    _, idx = cKDTree(seen).query(seen, k=min(12, len(seen)))
    nb = seen[idx] - seen[idx].mean(axis=1, keepdims=True)
    _, vecs = np.linalg.eigh(np.einsum("nki,nkj->nij", nb, nb))
    seen_normals = vecs[:, :, 0]
    surface_world, normals_world = model.completed.surface()
    to_object = np.linalg.inv(model.pose)
    surface = surface_world @ to_object[:3, :3].T + to_object[:3, 3]
    normals = normals_world @ to_object[:3, :3].T
    wall = np.abs(normals[:, 2]) < 0.5
    inset = 0.5 * float(np.mean(model.completed.cell_m))
    walls = surface[wall] - inset * normals[wall]
    unseen = cKDTree(seen).query(walls)[0] > 2 * inset
    return np.vstack([seen, walls[unseen]]), np.vstack([seen_normals, normals[wall][unseen]])


def _planar_offset(a: Transform, b: Transform) -> np.ndarray:
    """(dx, dy, dyaw) of b relative to a, in the table plane (world x, y)."""
    r = a[:3, :3].T @ b[:3, :3]
    return np.array([b[0, 3] - a[0, 3], b[1, 3] - a[1, 3], math.atan2(r[1, 0], r[0, 0])])


def _icp(reference: _Reference, pts: np.ndarray, initial: Transform, *, iterations: int, trim: float,
         tolerance_m: float) -> PlanarFit:
    """Trimmed planar ICP from `initial` (point-to-plane rows plus lighter point-to-point
    rows) against the `reference`, with a weak pull toward `initial`."""
    surface, normals, tree = reference.points, reference.normals, reference.tree
    pose = np.asarray(initial, dtype=float).copy()
    rms = math.inf
    done = 0
    for done in range(1, iterations + 1):
        local = (pts - pose[:3, 3]) @ pose[:3, :3]          # the view in the object frame
        dist, idx = tree.query(local)
        # matches farther than NEAR_M are points of what the last view did not show (the
        # part a reveal slide brought out): they have no partner on the model
        keep = (dist <= np.quantile(dist, trim)) & (dist <= NEAR_M)
        if keep.sum() < 10:
            keep = dist <= np.quantile(dist, trim)
        p, q, n = local[keep], surface[idx[keep]], normals[idx[keep]]
        # point-to-plane in the table plane: rows [n_x, n_y, n·(ẑ × p)] (x, y, yaw) and,
        # so that top-face matches still pin the outline, point-to-point rows weighted less
        a_plane = np.column_stack([n[:, 0], n[:, 1], n[:, 1] * p[:, 0] - n[:, 0] * p[:, 1]])
        b_plane = -np.einsum("ij,ij->i", n[:, :2], (p - q)[:, :2])
        w = 0.3
        a_x = w * np.column_stack([np.ones(len(p)), np.zeros(len(p)), -p[:, 1]])
        a_y = w * np.column_stack([np.zeros(len(p)), np.ones(len(p)), p[:, 0]])
        # a weak prior toward the start holds what the view cannot tell (a can's yaw, a
        # bar's shift along its length) and is negligible where the view does tell
        dev = _planar_offset(initial, pose)
        pull = PRIOR_WEIGHT * math.sqrt(len(p)) * np.diag([1.0, 1.0, PRIOR_LEVER_M])
        a = np.vstack([a_plane, a_x, a_y, pull])
        b = np.concatenate([b_plane, -w * (p - q)[:, 0], -w * (p - q)[:, 1], -pull @ dev])
        tx, ty, yaw = np.linalg.lstsq(a, b, rcond=None)[0]
        c, s = math.cos(yaw), math.sin(yaw)
        r = np.array([[c, -s], [s, c]])
        t = np.array([tx, ty])
        # local' = R local + t moves the view onto the model; the object frame moves by the inverse
        step = np.eye(4)
        step[:2, :2] = r.T
        step[:2, 3] = -r.T @ t
        pose = pose @ step
        new_rms = float(np.sqrt(np.mean(dist[keep] ** 2)))
        converged = abs(rms - new_rms) < tolerance_m and np.hypot(tx, ty) < tolerance_m and abs(yaw) < 1e-5
        rms = new_rms
        if converged:
            break
    on_model = _on_model(reference, pts, pose)
    return PlanarFit(pose=pose, rms_m=rms, inlier_fraction=on_model, iterations=done)
