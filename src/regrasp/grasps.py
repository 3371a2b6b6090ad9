"""Grasp quality: the gravitational torque a grasp carries, and the ranking it gives.

Quality (FORMATS.md): with the object resting in its lifted orientation, a grasp
carries the gravitational torque ``τ = m·g·|(a × ẑ)·(c − p)|`` about its closing axis,
where `a` is the unit closing axis (the grasp frame's y axis) and `p` the grasp origin,
both in the world frame, `c` the centre of mass and ``ẑ`` up; it is high-quality when
``τ ≤ max_holding_torque``. For a horizontal closing axis τ = m·g·d, d the horizontal
distance from the COM to the axis; for a vertical axis τ = 0.

The grasps themselves come from a predictor (`regrasp.perception`, default
`AntipodalGraspPredictor`), the centre of mass from a COM predictor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import _lazyprm
from .errors import InvalidArgumentError
from .geometry import Transform, finite_array, readonly_transform
from .perception.predictors import Grasps, GripperGeometry

__all__ = [
    "CONTACT_BAND_M",
    "GRAVITY_M_S2",
    "RankedGrasps",
    "contact_torques",
    "holding_torques",
    "is_high_quality",
    "pad_contact_points",
    "rank_grasps",
]

GRAVITY_M_S2 = 9.81
"""Standard gravity (m/s²) of every torque the library computes."""

_Z = np.array([0.0, 0.0, 1.0])


# ----------------------------------------------------------------------------- quality


def holding_torques(grasp_poses: np.ndarray, com_object: np.ndarray, mass_kg: float, *,
                    object_pose: Transform | None = None, gravity_m_s2: float = GRAVITY_M_S2) -> np.ndarray:
    """Gravitational torque (N·m) about each grasp's closing axis, shape (K,).

    `grasp_poses` (K,4,4) are grasp frames in the object frame, `com_object` (3,) the
    centre of mass in the object frame (m), `mass_kg` the total mass. `object_pose`
    is the object's resting (lifted) world pose; only its rotation matters, and a yaw
    does not change τ, so the default (identity) is right for any ``[0, 0, yaw]`` rest.
    """
    poses = np.asarray(grasp_poses, dtype=float)
    if poses.size == 0:
        return np.zeros(0)
    poses = finite_array(poses.reshape(-1, 4, 4) if poses.ndim == 2 else poses, "grasp_poses", (None, 4, 4))
    com = finite_array(com_object, "com_object", (3,))
    if not (math.isfinite(mass_kg) and mass_kg >= 0):
        raise InvalidArgumentError("mass_kg", "must be a non-negative mass (kg)", value=mass_kg)
    rot = np.eye(3) if object_pose is None else readonly_transform(object_pose, "object_pose")[:3, :3]
    axis = poses[:, :3, 1] @ rot.T                     # a, world
    lever = np.cross(axis, _Z)                         # a × ẑ
    offset = (com - poses[:, :3, 3]) @ rot.T           # c − p, world (translation cancels)
    return mass_kg * gravity_m_s2 * np.abs(np.einsum("ij,ij->i", lever, offset))


CONTACT_BAND_M = 0.01
"""Surface points within this of a pad's outermost point in its footprint count as pressed
by it: a rigid pad squeezes a flat face square, so the whole face it covers touches, but
not a narrower part behind (a handle next to a hammer's head)."""


def pad_contact_points(grasp_poses: np.ndarray, surface_object: np.ndarray, gripper: GripperGeometry | None = None,
                       *, band_m: float = CONTACT_BAND_M) -> np.ndarray:
    """Where each grasp's pads press on the object: (K, 3) object frame (NaN: a pad touches nothing).

    `surface_object` (N, 3) are points of the object's surface in the object frame (for a
    single view: the table-completed shape's surface). Per pad, the points inside the
    pad's footprint (its rectangle swept along the closing axis) within `band_m` of the
    outermost one along the closing axis form its patch; the result is the midpoint of
    the two patch centroids, projected on the closing line's plane (grasp y = 0). This
    is the point gravity's lever is really measured to: with the grasp shifted along the
    fingers (so the tips clear the table), the pads press well away from the grasp origin.
    """
    geom = gripper or GripperGeometry()
    poses = finite_array(np.asarray(grasp_poses, dtype=float).reshape(-1, 4, 4), "grasp_poses", (None, 4, 4))
    pts = finite_array(surface_object, "surface_object", (None, 3))
    if not (math.isfinite(band_m) and band_m >= 0):
        raise InvalidArgumentError("band_m", "must be a non-negative length (m)", value=band_m)
    if len(poses) == 0:
        return np.zeros((0, 3))
    # compiled: per grasp, one pass over the points (a (grasps x points) array in numpy)
    return _lazyprm.pad_contacts(poses, pts, geom.finger_tip_x_m - geom.finger_length_m, geom.finger_tip_x_m,
                                 0.5 * geom.finger_height_m, band_m)


def contact_torques(grasp_poses: np.ndarray, contact_points_object: np.ndarray, com_object: np.ndarray,
                    mass_kg: float, *, gravity_m_s2: float = GRAVITY_M_S2) -> np.ndarray:
    """τ of FORMATS.md with p = where the pads press (`pad_contact_points`) instead of the
    grasp origin, (K,) N·m; a grasp whose pads touch nothing gets +inf (it holds nothing)."""
    poses = np.asarray(grasp_poses, dtype=float).reshape(-1, 4, 4)
    pts = np.asarray(contact_points_object, dtype=float).reshape(-1, 3)
    if len(pts) != len(poses):
        raise InvalidArgumentError("contact_points_object", f"must be ({len(poses)}, 3)", value=pts.shape)
    shifted = poses.copy()
    shifted[:, :3, 3] = np.where(np.isfinite(pts), pts, 0.0)
    tau = holding_torques(shifted, com_object, mass_kg, gravity_m_s2=gravity_m_s2) if len(poses) else np.zeros(0)
    return np.where(np.isfinite(pts).all(axis=1), tau, np.inf)


def is_high_quality(torques_nm: np.ndarray, max_holding_torque: float) -> np.ndarray:
    """Boolean (K,): whether each torque is within the gripper's holding limit (N·m)."""
    if not (math.isfinite(max_holding_torque) and max_holding_torque >= 0):
        raise InvalidArgumentError("max_holding_torque", "must be a non-negative torque (N·m)",
                                   value=max_holding_torque)
    return np.asarray(torques_nm, dtype=float) <= max_holding_torque


@dataclass(frozen=True, eq=False)
class RankedGrasps:
    """Grasps in rank order (high-quality first, then torque ascending, then score
    descending) with their torques (N·m), quality flags and `order`, the indices into
    the grasps that were ranked."""

    grasps: Grasps
    torques_nm: np.ndarray
    high_quality: np.ndarray
    order: np.ndarray

    def __len__(self) -> int:
        return len(self.grasps)

    @property
    def n_high_quality(self) -> int:
        return int(self.high_quality.sum())


def rank_grasps(grasps: Grasps, com_object: np.ndarray, mass_kg: float, max_holding_torque: float, *,
                object_pose: Transform | None = None) -> RankedGrasps:
    """Rank grasps for a predicted COM (object frame): high-quality first, then by
    torque ascending, then by the predictor's score descending (ties keep input order)."""
    torques = holding_torques(grasps.poses, com_object, mass_kg, object_pose=object_pose)
    high = is_high_quality(torques, max_holding_torque)
    order = np.lexsort((-grasps.scores, torques, ~high)) if len(grasps) else np.zeros(0, dtype=np.int64)
    return RankedGrasps(grasps.take(order), torques[order], high[order], order)


