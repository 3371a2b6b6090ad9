"""Synthetic intersection sets for the task-planner tests: no robot, random small vectors.

`make_intersections` takes the reachable (grasp, placement) pairs and which of them are
liftable; configurations are drawn from a seeded generator (only their identity matters
to the task planner), placements lie 0.2 m apart along x unless given.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

import numpy as np

from regrasp.foliation.records import GraspAtPlacement, IntersectionSet
from regrasp.geometry import make_transform, rpy_to_matrix

NQ = 4


def placement(x: float, y: float = 0.0, yaw: float = 0.0) -> np.ndarray:
    return make_transform((x, y, 0.72), rpy_to_matrix((0.0, 0.0, yaw)))


def make_intersections(pairs: Mapping[tuple[int, int], bool], *, n_placements: int, high_quality: Sequence[bool],
                       start: int = 0, goal: int = 1, seed: int = 0,
                       placements: Iterable[np.ndarray] | None = None) -> IntersectionSet:
    """pairs: {(grasp id, placement id): liftable}. A liftable pair needs a high-quality grasp."""
    rng = np.random.default_rng(seed)
    if placements is None:
        placements = (placement(0.6 + 0.2 * i) for i in range(n_placements))
    poses = tuple(placements)
    items = []
    for (g, p), liftable in sorted(pairs.items()):
        q_pre, q_grasp = rng.uniform(-1, 1, NQ), rng.uniform(-1, 1, NQ)
        q_lifted = rng.uniform(-1, 1, NQ) if liftable else None
        items.append(GraspAtPlacement(
            grasp_id=g, placement_id=p, q_pregrasp=q_pre, q_grasp=q_grasp,
            approach=np.linspace(q_pre, q_grasp, 3), q_lifted=q_lifted,
            lift=np.linspace(q_grasp, q_lifted, 3) if liftable else None))
    k = len(high_quality)
    return IntersectionSet(placements=poses, grasps=np.repeat(np.eye(4)[None], k, axis=0),
                           high_quality=np.asarray(high_quality, dtype=bool),
                           torques=np.where(np.asarray(high_quality), 0.01, 0.1), items=tuple(items),
                           start_placement=start, goal_placement=goal)


def q_init() -> np.ndarray:
    return np.zeros(NQ)


def random_intersections(n_placements: int, n_grasps: int, *, reach: float = 0.7, quality: float = 0.3,
                         seed: int = 0) -> IntersectionSet:
    """A large random set: each pair reachable with probability `reach`, a reachable pair of
    a high-quality grasp liftable with probability 0.8."""
    rng = np.random.default_rng(seed)
    hq = rng.random(n_grasps) < quality
    pairs = {(g, p): bool(hq[g] and rng.random() < 0.8)
             for g in range(n_grasps) for p in range(n_placements) if rng.random() < reach}
    xy = rng.uniform([0.5, -0.5], [1.1, 0.5], size=(n_placements, 2))
    yaw = rng.uniform(-np.pi, np.pi, n_placements)
    return make_intersections(pairs, n_placements=n_placements, high_quality=hq, start=0, goal=1, seed=seed + 1,
                              placements=[placement(x, y, t) for (x, y), t in zip(xy, yaw)])


# --- the scenarios the tests share -----------------------------------------------------------
# Placements lie 0.2 m apart along x, so no two are "nearby" under the default similarity rule.

COUNTS_PAIRS = {  # 3 placements x 4 grasps, some pairs missing; start 0, goal 2
    (0, 0): False, (0, 1): False, (0, 2): False,  # grasp 0: low quality, everywhere
    (1, 1): True, (1, 2): True,                   # grasp 1: high quality, liftable at 1 and 2
    (2, 0): False, (2, 2): False,                 # grasp 2: low quality
    (3, 0): True, (3, 1): False,                  # grasp 3: high quality, its lift failed at 1
}
COUNTS_QUALITY = (False, True, False, True)


def counts_set() -> IntersectionSet:
    return make_intersections(COUNTS_PAIRS, n_placements=3, high_quality=COUNTS_QUALITY, start=0, goal=2)


def direct_set() -> IntersectionSet:
    """A high-quality grasp (1) is reachable and liftable at the start and at the goal."""
    pairs = {(0, 0): False, (0, 1): False, (1, 0): True, (1, 2): True, (2, 0): False, (2, 2): False,
             (3, 1): True, (3, 2): True}
    return make_intersections(pairs, n_placements=3, high_quality=(False, True, False, True), start=0, goal=2)


def rearrange_set() -> IntersectionSet:
    """Nothing liftable at the start: slide with grasp 0 to placement 1, re-grasp with 1 (or 3)."""
    pairs = {(0, 0): False, (0, 1): False, (1, 1): True, (1, 2): True, (2, 0): False, (3, 1): True, (3, 2): True}
    return make_intersections(pairs, n_placements=3, high_quality=(False, True, False, True), start=0, goal=2)


def tiny_set() -> IntersectionSet:
    """One high-quality grasp, liftable at the start (0) and at the goal (1)."""
    return make_intersections({(0, 0): True, (0, 1): True}, n_placements=2, high_quality=(True,), start=0, goal=1)
