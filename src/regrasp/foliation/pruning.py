"""Cheap tests that rule (grasp, placement) pairs out before any IK, and grasp selection.

IK that fails costs every restart (tens of ms); these tests cost microseconds for the
whole grid, and never reject a pair the arm could reach:

- reach: the wrist centre (the first joint whose origin is fixed in the grasp frame; for
  the Fetch, `wrist_flex_joint`, 30.5 cm behind the grasp origin along -x) must lie within
  the arm's length (the sum of the link offsets between them, a triangle-inequality bound)
  of the shoulder (the first revolute joint, which the torso only raises);
- approach: the gripper must not come from below (grasp x pointing up), and neither the
  grasp origin nor the pre-grasp origin may lie below the table top;
- width: the object, where the pads reach it, must fit between the open fingers
  (`object_width_along` at most the largest opening): in approach and while holding
  the fingers may touch the object, and the collision checker cannot tell touching
  from passing through a part that sticks out past a finger;
- hand: the links the grasp pose fixes (for the Fetch the wrist roll link, the palm and
  the open fingers) must be clear of the table, the obstacles and the resting object
  (the fingers may touch the object at the grasp, not at the pre-grasp). It is the
  exact Coal test on the robot's own collision meshes, behind a bounding-volume filter,
  so what it rejects the full check would reject at any arm configuration.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from ..collision import coal_shape
from ..geometry import invert
from ..robots import RobotModel
from ..specs import Box, Obstacle, Part, Shape, TableSpec
from .constraints import object_widths_along

log = logging.getLogger(__name__)

__all__ = ["HandCheck", "ReachModel", "approach_ok", "fits_between_fingers", "select_grasps"]


def _probe_configs(robot: RobotModel) -> list[np.ndarray]:
    """A few fixed configurations spread over the joint box (deterministic, no rng)."""
    lo, hi = robot.lower, robot.upper
    n = robot.nq
    fractions = [np.full(n, 0.5), np.full(n, 0.2), np.full(n, 0.8),
                 np.where(np.arange(n) % 2 == 0, 0.15, 0.85), np.where(np.arange(n) % 2 == 0, 0.7, 0.3),
                 (np.arange(n) * 0.37 + 0.1) % 1.0]
    return [lo + f * (hi - lo) for f in fractions]


@dataclass(frozen=True, kw_only=True, eq=False)
class ReachModel:
    """A sphere-swept-segment bound of where the wrist centre can be.

    shoulder_lo / shoulder_hi: world positions (m) of the shoulder at the lowest and
    highest prismatic (torso) values; radius_m: the most the wrist centre can be from
    the shoulder; wrist_in_grasp: the wrist centre in the grasp frame (m). `enabled` is
    False when the robot's chain does not fit the model (then nothing is pruned).
    """

    shoulder_lo: np.ndarray
    shoulder_hi: np.ndarray
    radius_m: float
    wrist_in_grasp: np.ndarray
    enabled: bool = True

    @classmethod
    def disabled(cls) -> ReachModel:
        return cls(shoulder_lo=np.zeros(3), shoulder_hi=np.zeros(3), radius_m=math.inf,
                   wrist_in_grasp=np.zeros(3), enabled=False)

    @classmethod
    def of(cls, robot: RobotModel, data: pin.Data) -> ReachModel:
        """The bound for `robot`, from its kinematic tree and a few probe configurations."""
        model = robot.model
        jids = robot.joint_ids()
        kinds = [model.joints[j].shortname() for j in jids]
        revolute = [i for i, k in enumerate(kinds) if k.startswith("JointModelR")]
        if not revolute:
            return cls.disabled()
        s = revolute[0]
        if any(not kinds[i].startswith("JointModelP") for i in range(s)) or s > 1:
            log.debug("reach model: %s has more than one prismatic joint before its shoulder", robot.name)
            return cls.disabled()

        def origins(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            qp = robot.configuration(q)
            pin.framesForwardKinematics(model, data, qp)
            T = np.asarray(data.oMf[robot.ee_frame_id].homogeneous) @ robot.T_ee_grasp
            world = np.array([data.oMi[j].translation for j in jids])
            return T, world

        probes = [origins(q) for q in _probe_configs(robot)]
        wrist = len(jids) - 1
        for k in range(len(jids)):
            local = [np.linalg.solve(T, np.append(w[k], 1.0))[:3] for T, w in probes]
            if max(float(np.linalg.norm(v - local[0])) for v in local) < 1e-9:
                wrist = k
                break
        wrist_in_grasp = np.linalg.solve(probes[0][0], np.append(probes[0][1][wrist], 1.0))[:3]

        radius, j = 0.0, jids[wrist]
        while j != jids[s]:
            if j == 0:
                return cls.disabled()
            radius += float(np.linalg.norm(model.jointPlacements[j].translation))
            j = int(model.parents[j])

        q_lo, q_hi = robot.q_default.copy(), robot.q_default.copy()
        q_lo[:s], q_hi[:s] = robot.lower[:s], robot.upper[:s]
        lo, hi = origins(q_lo)[1][s], origins(q_hi)[1][s]
        return cls(shoulder_lo=lo, shoulder_hi=hi, radius_m=radius, wrist_in_grasp=wrist_in_grasp)

    def slack_m(self, T_world_grasp: np.ndarray) -> np.ndarray:
        """radius − distance from the shoulder segment to each wrist centre (N,) (m);
        negative means out of reach."""
        T = np.asarray(T_world_grasp, dtype=float).reshape(-1, 4, 4)
        if not self.enabled:
            return np.full(len(T), math.inf)
        w = T[:, :3, :3] @ self.wrist_in_grasp + T[:, :3, 3]
        seg = self.shoulder_hi - self.shoulder_lo
        length2 = float(seg @ seg)
        t = np.zeros(len(T)) if length2 < 1e-18 else np.clip((w - self.shoulder_lo) @ seg / length2, 0.0, 1.0)
        closest = self.shoulder_lo + t[:, None] * seg
        return self.radius_m - np.linalg.norm(w - closest, axis=1)


def approach_ok(T_world_grasp: np.ndarray, table_top_m: float, approach_distance_m: float,
                max_upward_approach: float) -> np.ndarray:
    """(N,) whether each world grasp approaches from above the table: its x axis rises by
    at most `max_upward_approach` (the cosine to world up) and the grasp and pre-grasp
    origins are above the table top."""
    T = np.asarray(T_world_grasp, dtype=float).reshape(-1, 4, 4)
    x = T[:, :3, 0]
    p = T[:, :3, 3]
    pre = p - approach_distance_m * x
    return (x[:, 2] <= max_upward_approach) & (p[:, 2] > table_top_m) & (pre[:, 2] > table_top_m)


def fits_between_fingers(parts: tuple[Part, ...], grasps: np.ndarray, max_opening_m: float) -> np.ndarray:
    """(K,) whether the object fits between the open fingers of each grasp (object frame)."""
    return object_widths_along(parts, np.asarray(grasps, dtype=float).reshape(-1, 4, 4)) <= max_opening_m


def _coal_tf(T: np.ndarray) -> coal.Transform3s:
    return coal.Transform3s(np.ascontiguousarray(T[:3, :3]), np.ascontiguousarray(T[:3, 3]))


@dataclass(frozen=True, eq=False)
class _Solid:
    """A shape, its pose in its parent frame and bounds: a box's half extents (an OBB
    test) or else a sphere's centre (in the shape frame) and radius; and for every shape
    its local bounding box (`box_centre`, `box_half`), for the box-against-box test."""

    geometry: coal.CollisionGeometry
    pose: np.ndarray
    half: np.ndarray | None
    centre: np.ndarray
    radius: float
    box_centre: np.ndarray
    box_half: np.ndarray


def _solid(geometry: coal.CollisionGeometry, pose: np.ndarray, shape: Shape | None = None) -> _Solid:
    if isinstance(shape, Box):
        half = 0.5 * np.asarray(shape.size, dtype=float)
        return _Solid(geometry, pose, half, np.zeros(3), float(np.linalg.norm(half)), np.zeros(3), half)
    geometry.computeLocalAABB()
    box = geometry.aabb_local
    lo, hi = np.asarray(box.min_), np.asarray(box.max_)
    centre = 0.5 * (lo + hi)
    return _Solid(geometry, pose, None, centre, float(0.5 * np.linalg.norm(hi - lo)), centre, 0.5 * (hi - lo))


def _boxes_apart(a: _Solid, Ta: np.ndarray, b: _Solid, Tb: np.ndarray) -> np.ndarray:
    """(N,) whether the bounding box of `a` at each pose `Ta` (N,4,4) and that of `b` at
    `Tb` are separated along one of the 15 axes of the separating-axis test (a shape lies
    in its box, so separated boxes cannot collide; the absolute rotations are padded, so
    a near-parallel edge pair never separates by rounding)."""
    ra, ha = Ta[:, :3, :3], a.box_half
    rb, hb = Tb[:3, :3], b.box_half
    ca = np.einsum("nij,j->ni", ra, a.box_centre) + Ta[:, :3, 3]
    cb = rb @ b.box_centre + Tb[:3, 3]
    R = np.einsum("nki,kj->nij", ra, rb)                 # b's axes in a's frame
    t = np.einsum("nki,nk->ni", ra, cb - ca)             # b's centre in a's frame
    absR = np.abs(R) + 1e-9
    apart = np.any(np.abs(t) > ha + absR @ hb, axis=1)
    apart |= np.any(np.abs(np.einsum("ni,nij->nj", t, R)) > np.einsum("i,nij->nj", ha, absR) + hb, axis=1)
    for i in range(3):
        i1, i2 = (i + 1) % 3, (i + 2) % 3
        for j in range(3):
            j1, j2 = (j + 1) % 3, (j + 2) % 3
            reach = (ha[i1] * absR[:, i2, j] + ha[i2] * absR[:, i1, j]
                     + hb[j1] * absR[:, i, j2] + hb[j2] * absR[:, i, j1])
            apart |= np.abs(t[:, i2] * R[:, i1, j] - t[:, i1] * R[:, i2, j]) > reach
    return apart


def _apart(a: _Solid, Ta: np.ndarray, b: _Solid, Tb: np.ndarray) -> np.ndarray:
    """(N,) whether the bound of `a` (a sphere) at each of the poses `Ta` (N,4,4) is apart
    from the bound of `b` (an OBB or a sphere) at world pose `Tb`."""
    ca = Ta[:, :3, :3] @ a.centre + Ta[:, :3, 3]
    if b.half is not None:
        local = (ca - Tb[:3, 3]) @ Tb[:3, :3]
        return np.linalg.norm(np.maximum(np.abs(local) - b.half, 0.0), axis=1) > a.radius
    cb = Tb[:3, :3] @ b.centre + Tb[:3, 3]
    return np.linalg.norm(ca - cb, axis=1) > a.radius + b.radius


class HandCheck:
    """Collision of the hand alone at a grasp-frame pose, fingers open.

    The hand is every collision geometry on the end effector's joint or a finger joint;
    their poses relative to the grasp frame are fixed once (fingers fully open, as in
    free motion and approach).
    """

    def __init__(self, robot: RobotModel, data: pin.Data, table: TableSpec | None, obstacles: tuple[Obstacle, ...],
                 parts: tuple[Part, ...]) -> None:
        model = robot.model
        pin.framesForwardKinematics(model, data, robot.configuration(robot.q_default))
        grasp_inv = invert(np.asarray(data.oMf[robot.ee_frame_id].homogeneous) @ robot.T_ee_grasp)
        joints = {int(model.frames[robot.ee_frame_id].parentJoint), *robot.gripper_joint_ids()}
        fingers = set(robot.gripper.finger_links) if robot.gripper else set()
        self.hand: list[tuple[_Solid, bool]] = []
        links: set[str] = set()
        for i, obj in enumerate(robot.collision_model.geometryObjects):
            if int(obj.parentJoint) in joints:
                world = np.asarray(data.oMi[obj.parentJoint].homogeneous) @ np.asarray(obj.placement.homogeneous)
                self.hand.append((_solid(obj.geometry, grasp_inv @ world), robot.geometry_link(i) in fingers))
                links.add(robot.geometry_link(i))
        self.links = frozenset(links)
        """Names of the hand's links (as `CollisionChecker.contacts` names them)."""
        env = [(Box(size=table.size), table.pose)] if table is not None else []
        env += [(o.shape, o.pose) for o in obstacles]
        self.env = [_solid(coal_shape(shape), np.asarray(pose, dtype=float), shape) for shape, pose in env]
        self.parts = [_solid(coal_shape(p.shape), np.asarray(p.pose, dtype=float), p.shape) for p in parts]
        self._request = coal.CollisionRequest()
        self._result = coal.CollisionResult()

    def blocked(self, T_world_grasp: np.ndarray, object_pose: np.ndarray | None, *,
                fingers_may_touch: bool) -> np.ndarray:
        """(N,) whether the hand at each grasp pose (N,4,4 or 4,4) hits the table, an
        obstacle or the object resting at `object_pose` (None: no object); the fingers
        may touch the object when `fingers_may_touch`."""
        T = np.asarray(T_world_grasp, dtype=float).reshape(-1, 4, 4)
        hit = np.zeros(len(T), dtype=bool)
        others = [(e, e.pose, True) for e in self.env]
        if object_pose is not None:
            others += [(p, np.asarray(object_pose, dtype=float) @ p.pose, False) for p in self.parts]
        for solid, finger in self.hand:
            Ta = T @ solid.pose
            for other, To, is_env in others:
                if not is_env and finger and fingers_may_touch:
                    continue
                todo = np.nonzero(~hit)[0]
                todo = todo[~_apart(solid, Ta[todo], other, To)]
                todo = todo[~_boxes_apart(solid, Ta[todo], other, To)]
                tf_other = _coal_tf(To)
                for n in todo:
                    self._result.clear()
                    if coal.collide(solid.geometry, _coal_tf(Ta[n]), other.geometry, tf_other, self._request,
                                    self._result):
                        hit[n] = True
        return hit


def _grasp_distance(poses: np.ndarray, ref: np.ndarray, position_scale_m: float) -> np.ndarray:
    """Distance of every grasp (object frame) to grasp `ref`: origin offset over the
    scale plus the approach axes' difference plus the closing axes' (sign-free: a jaw
    turned 180° about its approach is the same grasp)."""
    dp = np.linalg.norm(poses[:, :3, 3] - ref[:3, 3], axis=1) / position_scale_m
    dx = np.linalg.norm(poses[:, :3, 0] - ref[:3, 0], axis=1)
    y = poses[:, :3, 1]
    dy = np.minimum(np.linalg.norm(y - ref[:3, 1], axis=1), np.linalg.norm(y + ref[:3, 1], axis=1))
    return dp + dx + dy


def _farthest_points(poses: np.ndarray, candidates: np.ndarray, chosen: list[int], count: int,
                     position_scale_m: float) -> list[int]:
    """Up to `count` more of `candidates` (grasp indices), each the one farthest from
    `chosen` and those picked so far; from scratch, the first pick is `candidates[0]`."""
    taken = set(chosen)
    candidates = np.array([c for c in candidates if c not in taken], dtype=np.int64)
    if count <= 0 or len(candidates) == 0:
        return []
    sub = poses[candidates]
    nearest = np.full(len(candidates), np.inf)
    for c in chosen:
        nearest = np.minimum(nearest, _grasp_distance(sub, poses[c], position_scale_m))
    out: list[int] = []
    while len(out) < min(count, len(candidates)):
        k = 0 if not chosen and not out else int(np.argmax(nearest))
        out.append(int(candidates[k]))
        nearest = np.minimum(nearest, _grasp_distance(sub, sub[k], position_scale_m))
        nearest[k] = -1.0
    return out


def select_grasps(poses: np.ndarray, high_quality: np.ndarray, torques: np.ndarray, usable: np.ndarray,
                  max_grasps: int, *, preferred: np.ndarray | None = None,
                  position_scale_m: float = 0.03) -> np.ndarray:
    """Indices of at most `max_grasps` usable grasps that cover the object.

    Half the quota goes to high-quality grasps (transfer needs them), half to
    low-quality ones (a rearrangement slides with them); a class with too few cedes its
    share. Within a class, half its share goes first to `preferred` grasps (those clear
    at the start placement: only they can begin a plan), then farthest-point sampling
    spreads the rest over positions and approach directions, starting from the
    lowest-torque grasp. High-quality grasps come first in the result.
    """
    idx = np.arange(len(poses))
    usable = np.asarray(usable, dtype=bool)
    high_quality = np.asarray(high_quality, dtype=bool)
    preferred = np.ones(len(poses), dtype=bool) if preferred is None else np.asarray(preferred, dtype=bool)
    high = idx[usable & high_quality]
    low = idx[usable & ~high_quality]
    n_high = min(len(high), max(max_grasps - min(len(low), max_grasps // 2), 0))
    n_low = min(len(low), max_grasps - n_high)
    out: list[int] = []
    for members, count in ((high, n_high), (low, n_low)):
        if not count:
            continue
        members = members[np.argsort(torques[members], kind="stable")]
        first = members[preferred[members]]
        chosen = _farthest_points(poses, first, [], (count + 1) // 2, position_scale_m)
        chosen += _farthest_points(poses, members, chosen, count - len(chosen), position_scale_m)
        out += chosen
    return np.array(out, dtype=np.int64)
