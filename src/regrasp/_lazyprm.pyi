"""Typed boundary of the compiled core (regrasp._lazyprm)."""

from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike

from regrasp.trajectory import PathStatus

ROBOT: int
ENV: int
OBJECT: int
BOX: int
CYLINDER: int
SPHERE: int
MESH: int
KINDS: tuple[str, str, str, str]
NONE: int
SLIDE: int
UPRIGHT: int
USER: int
INT32_MAX: int
UINT64_MAX: int
MAX_TIME_LIMIT_S: float
MAX_SEGMENT_STEPS: int
SETTINGS: dict[str, tuple[str, float | None, float | None, bool]]

def check_setting(name: str, value: object) -> int | float | bool: ...
def check_settings(settings: object) -> dict[str, int | float | bool]: ...

class CollisionWorld:
    gripper_value: float
    fingers_touch_object: bool
    object_touch_table: bool
    checks: int
    use_sphere_covers: bool
    @property
    def object_mode(self) -> int: ...
    @property
    def num_bodies(self) -> int: ...
    def add_joint(self, parent: int, placement: ArrayLike, joint_type: int, axis: ArrayLike, qidx: int = -1,
                  gidx: int = -1, travel: float = 0.0) -> None: ...
    def add_geometry(self, where: int, body: int, T: ArrayLike, kind: int, params: ArrayLike = (),
                     vertices: ArrayLike | None = None, triangles: ArrayLike | None = None,
                     table: bool = False) -> int: ...
    def add_self_pair(self, a: int, b: int) -> None: ...
    def sphere_cover(self, where: int, index: int) -> np.ndarray: ...
    def decided_on_hull(self, where: int, index: int) -> bool: ...
    def set_finger(self, geom: int, is_finger: bool) -> None: ...
    def set_env_skip(self, geom: int, skip: bool) -> None: ...
    def finalize(self) -> None: ...
    def clone(self) -> CollisionWorld: ...
    def clear_object(self) -> None: ...
    def set_object_static(self, T_world_object: ArrayLike) -> None: ...
    def set_object_attached(self, body: int, T_body_object: ArrayLike) -> None: ...
    def release_object(self) -> None: ...
    def is_valid(self, q: ArrayLike) -> bool: ...
    def is_valid_batch(self, qs: ArrayLike) -> np.ndarray: ...
    def edge_steps(self, q0: ArrayLike, q1: ArrayLike, resolution_m: float = 0.01) -> int: ...
    def is_edge_valid(self, q0: ArrayLike, q1: ArrayLike, resolution_m: float = 0.01,
                      check_ends: bool = True) -> bool: ...
    def contacts(self, q: ArrayLike) -> list[tuple[str, int, int]]: ...
    def body_poses(self, q: ArrayLike) -> np.ndarray: ...

class _UserConstraint(Protocol):
    nq: int
    dim: int
    error: Exception | None
    def residual(self, q: np.ndarray) -> np.ndarray: ...
    def jacobian(self, q: np.ndarray) -> np.ndarray: ...

class CoreStats:
    """Counters of one core query and where its time went (s)."""
    collision_checks: int
    clearance_certificates: int
    samples: int
    projections_failed: int
    roadmap_nodes: int
    roadmap_edges: int
    searches: int
    tree_meets: int
    tree_nodes: int
    planning_time_s: float
    t_search: float
    t_validate: float
    t_trees: float
    t_escape: float
    t_grow: float
    t_link: float
    t_shortcut: float
    checks_by_purpose: dict[str, int]

class CoreResult:
    """What `LazyPRM.plan` answers; `path` is (N, nq), empty unless solved."""
    status: PathStatus
    path: np.ndarray
    stats: CoreStats
    @property
    def solved(self) -> bool: ...

class LazyPRM:
    lower: np.ndarray
    upper: np.ndarray
    def __init__(self, world: CollisionWorld, lower: ArrayLike, upper: ArrayLike, settings: object) -> None:
        """`settings`: a `regrasp.motion.PlannerSettings` (every field of `SETTINGS`)."""
    @property
    def settings(self) -> dict[str, int | float | bool]: ...
    def set_constraint(self, kind: int, body: int = 0, T_body_object: ArrayLike | None = None, z0: float = 0.0,
                       up_in_object: ArrayLike = (0.0, 0.0, 1.0), user: _UserConstraint | None = None,
                       support: tuple[ArrayLike, ArrayLike, ArrayLike, ArrayLike] | None = None) -> None: ...
    def support_slack(self, q: ArrayLike) -> float: ...
    def set_grasp_frame(self, body: int, T_body_grasp: ArrayLike) -> None: ...
    def clear(self) -> None: ...
    def clear_query(self) -> None: ...
    @property
    def roadmap_nodes(self) -> int: ...
    def residual(self, q: ArrayLike) -> float: ...
    def project(self, q: ArrayLike) -> np.ndarray | None: ...
    def plan(self, start: ArrayLike, goal: ArrayLike, time_limit_s: float,
             seed: int) -> CoreResult: ...

CARTESIAN_STATUS: tuple[str, ...]

class PoseIk:
    nq: int
    def __init__(self, world: CollisionWorld, body: int, T_body_frame: ArrayLike, lower: ArrayLike,
                 upper: ArrayLike, continuous: ArrayLike) -> None: ...
    def frame(self, q: ArrayLike) -> np.ndarray: ...
    def frames(self, qs: ArrayLike) -> np.ndarray: ...
    def solve(self, target: ArrayLike, q0: ArrayLike, tol_m: float, tol_rad: float, damping: float,
              max_step: float, max_iterations: int) -> np.ndarray | None: ...
    def follow(self, target: ArrayLike, q_from: ArrayLike, q_ref: ArrayLike, iterations: int, damping: float,
               pull: float, null_rounds: int, tol_m: float, tol_rad: float, max_newton_step: float,
               null_step: float) -> np.ndarray | None: ...
    def cartesian(self, q0: ArrayLike, goal: ArrayLike, step_m: float, step_rad: float, max_joint_step: float,
                  tol_m: float, tol_rad: float, damping: float, max_step: float,
                  max_iterations: int) -> tuple[str, np.ndarray, float, int, int]: ...

def slab_extents(vertices: ArrayLike, grasps: ArrayLike, half_length_m: float,
                 half_height_m: float) -> tuple[np.ndarray, np.ndarray]: ...


def nearest_neighbours(points: ArrayLike, queries: ArrayLike, k: int, radius: float,
                       keep: np.ndarray | None = ...) -> tuple[np.ndarray, np.ndarray]: ...


def boxes_clear(points: ArrayLike, hull: ArrayLike, rotations: ArrayLike, origins: ArrayLike, centres: ArrayLike,
                half_extents: ArrayLike, cell_m: float, free: np.ndarray) -> np.ndarray: ...


def lattice_clear(rotations: ArrayLike, origins: ArrayLike, lattice: ArrayLike, frame: ArrayLike,
                  cell_m: ArrayLike, heights: ArrayLike, free: np.ndarray) -> np.ndarray: ...


def pads_seat(poses: ArrayLike, points: ArrayLike, normals: ArrayLike, x_lo: float, x_hi: float, half_z: float,
              half_open: float, compliance: float, cos_cone: float, cell_m: float) -> np.ndarray: ...


def pad_contacts(poses: ArrayLike, points: ArrayLike, x_lo: float, x_hi: float, half_z: float,
                 band: float) -> np.ndarray: ...
