"""Collision checking of robot, table, obstacles and the manipulated object.

`CollisionChecker` wraps the compiled `regrasp._lazyprm.CollisionWorld`: forward
kinematics, an AABB broad phase and Coal's exact narrow phase on the same meshes
Pinocchio loads, all in C++. A checker is the mutable "data" of an immutable scene: each
planner or worker makes its own with `Scene.make_checker()`.

What may touch what depends on the situation (FORMATS.md):

========================  ====================  ===========================
situation                 fingers vs object     object vs table
========================  ====================  ===========================
free motion near object   forbidden             allowed (it rests there)
approach / release        allowed               allowed
holding, sliding          allowed               allowed
holding, lifted           allowed               forbidden
========================  ====================  ===========================
"""

from __future__ import annotations

import math
import threading
import weakref
import numbers
from collections import OrderedDict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from enum import Enum

import coal  # noqa: F401  - loads libcoal.so before the extension needs it
import numpy as np
import pinocchio as pin

from . import _lazyprm
from .errors import InvalidArgumentError, RobotModelError, SceneError
from .geometry import Transform, check_transform, invert, real_array
from .meshes import load_mesh, mesh_problem
from .robots import RobotModel
from .specs import Box, Cylinder, Mesh, Obstacle, Part, Shape, Sphere, TableSpec, TriangleMesh

DEFAULT_RESOLUTION_M = 0.01


class Situation(Enum):
    """Which contacts are allowed; see the module docstring."""

    FREE = "free"
    GRASPING = "grasping"
    HOLDING_ON_TABLE = "holding_on_table"
    HOLDING_LIFTED = "holding_lifted"


@dataclass(frozen=True)
class Contact:
    """One colliding pair, by name: `kind` is self, robot-env, robot-object or object-env."""

    kind: str
    first: str
    second: str


# ------------------------------------------------------------------ geometry → arrays

def coal_geometry_arrays(geometry: coal.CollisionGeometry) -> tuple[int, tuple[float, ...] | np.ndarray, np.ndarray | None]:
    """(kind, params, triangles) of a Coal geometry, in `CollisionWorld.add_geometry` terms.

    For a mesh, `params` is the (N, 3) vertex array and `triangles` the (M, 3) indices.
    """
    if isinstance(geometry, coal.Box):
        return _lazyprm.BOX, tuple(2.0 * np.asarray(geometry.halfSide)), None
    if isinstance(geometry, coal.Cylinder):
        return _lazyprm.CYLINDER, (geometry.radius, 2.0 * geometry.halfLength), None
    if isinstance(geometry, coal.Sphere):
        return _lazyprm.SPHERE, (geometry.radius,), None
    if isinstance(geometry, coal.BVHModelBase):
        vertices = np.array(geometry.vertices(), dtype=float)
        tris = np.empty((geometry.num_tris, 3), dtype=np.int32)
        for i in range(geometry.num_tris):
            t = geometry.tri_indices(i)
            tris[i] = (t[0], t[1], t[2])
        return _lazyprm.MESH, vertices, tris
    raise RobotModelError(f"unsupported collision geometry {type(geometry).__name__}: use boxes, cylinders, spheres or meshes")


def shape_arrays(shape: Shape) -> tuple[int, tuple[float, ...] | np.ndarray, np.ndarray | None]:
    """(kind, params, triangles) of a spec shape."""
    if isinstance(shape, Box):
        return _lazyprm.BOX, tuple(shape.size), None
    if isinstance(shape, Cylinder):
        return _lazyprm.CYLINDER, (shape.radius, shape.length), None
    if isinstance(shape, Sphere):
        return _lazyprm.SPHERE, (shape.radius,), None
    if isinstance(shape, Mesh):
        try:
            vertices, faces = load_mesh(str(shape.file), tuple(float(s) for s in shape.scale))
        except InvalidArgumentError as exc:
            raise SceneError("/", str(exc), value=str(shape.file)) from None
        return _lazyprm.MESH, vertices, faces
    if isinstance(shape, TriangleMesh):
        return _lazyprm.MESH, shape.vertices, shape.faces
    raise TypeError(f"unknown shape {shape!r}")


def coal_shape(shape: Shape) -> coal.CollisionGeometry:
    """The Coal geometry of a spec shape (for reference checks and tools)."""
    kind, params, tris = shape_arrays(shape)
    if kind == _lazyprm.BOX:
        return coal.Box(*params)
    if kind == _lazyprm.CYLINDER:
        return coal.Cylinder(*params)
    if kind == _lazyprm.SPHERE:
        return coal.Sphere(*params)
    mesh = coal.BVHModelOBBRSS()
    mesh.beginModel(len(tris), len(params))
    mesh.addVertices(np.asarray(params, dtype=float))
    mesh.addTriangles(np.asarray(tris, dtype=np.int64))
    mesh.endModel()
    return mesh


def _add(world: _lazyprm.CollisionWorld, where: int, body: int, T: np.ndarray, arrays, table: bool = False) -> int:
    kind, params, tris = arrays
    if kind == _lazyprm.MESH:
        return world.add_geometry(where, body, T, kind, vertices=params, triangles=tris, table=table)
    return world.add_geometry(where, body, T, kind, params=params, table=table)


_ROBOT_ARRAYS: weakref.WeakKeyDictionary[RobotModel, tuple] = weakref.WeakKeyDictionary()
"""Each robot's collision geometry as arrays, computed once per robot object. Keyed weakly by
the (immutable, identity-hashed) robot itself: an entry lives exactly as long as its robot, so
it never outlives it and never answers for another robot that reuses its address."""


def _robot_arrays(robot: RobotModel) -> tuple:
    """The core's arrays of every robot geometry; a degenerate mesh is an error naming its link."""
    arrays = _ROBOT_ARRAYS.get(robot)
    if arrays is None:
        out = []
        for i, obj in enumerate(robot.collision_model.geometryObjects):
            item = coal_geometry_arrays(obj.geometry)
            if item[0] == _lazyprm.MESH:
                problem = mesh_problem(item[1], item[2])
                if problem:
                    raise RobotModelError(f"link {robot.geometry_link(i)!r} collision mesh {obj.name!r} {problem}")
            out.append(item)
        arrays = tuple(out)
        _ROBOT_ARRAYS[robot] = arrays
    return arrays


def _se3(T: pin.SE3) -> np.ndarray:
    return np.asarray(T.homogeneous)


def add_chain(world: _lazyprm.CollisionWorld, robot: RobotModel) -> None:
    """The robot's kinematic chain into an empty compiled world, joint by joint as Pinocchio has it."""
    model = robot.model
    q_index = {jid: i for i, jid in enumerate(robot.joint_ids())}
    g_ids = set(robot.gripper_joint_ids())
    travel = robot.gripper.max_travel_m if robot.gripper else 0.0
    for jid in range(1, model.njoints):
        kind, axis = _joint_kind(model.joints[jid])
        world.add_joint(int(model.parents[jid]), _se3(model.jointPlacements[jid]), kind, axis,
                        q_index.get(jid, -1), 0 if jid in g_ids else -1, travel if jid in g_ids else 0.0)


def add_environment(world: _lazyprm.CollisionWorld, table: TableSpec | None, obstacles: Sequence[Obstacle]) -> None:
    """The table and the obstacles into a world that has its robot; then the world is final."""
    if table is not None:
        _add(world, _lazyprm.ENV, 0, table.pose, shape_arrays(Box(size=table.size)), table=True)
    for obs in obstacles:
        _add(world, _lazyprm.ENV, 0, obs.pose, shape_arrays(obs.shape))
    world.finalize()


# ------------------------------------------------------------------ built checkers, shared

_BUILT: "OrderedDict[tuple, tuple]" = OrderedDict()
_BUILT_LOCK = threading.Lock()
_ROBOT_WORLDS: "weakref.WeakKeyDictionary[RobotModel, _lazyprm.CollisionWorld]" = weakref.WeakKeyDictionary()
BUILT_CHECKERS_KEPT = 4
"""Robot-and-environment worlds `built_checker` keeps (least recently used dropped first)."""


def built_checker(robot: RobotModel, table: TableSpec | None, obstacles: Sequence[Obstacle], *,
                  resolution_m: float = DEFAULT_RESOLUTION_M) -> "CollisionChecker":
    """A fresh checker (no object, gripper open, FREE) cloned from one built once per robot,
    table and obstacles: building the robot's meshes takes ~0.5 s, a clone shares them.

    The key is the identity of the robot, table and obstacle objects (specs are immutable);
    the cache holds them, so an identity is never reused while its entry lives."""
    obstacles = tuple(obstacles)
    key = (id(robot), id(table), *map(id, obstacles), float(resolution_m))
    with _BUILT_LOCK:
        entry = _BUILT.get(key)
        if entry is not None:
            _BUILT.move_to_end(key)
    if entry is None:
        # the robot's own meshes are built once per robot; the environment goes into a copy
        bare = _ROBOT_WORLDS.get(robot)
        if bare is None:
            bare = CollisionChecker(robot, None, (), resolution_m=resolution_m).world
            _ROBOT_WORLDS[robot] = bare
        world = bare.clone()
        add_environment(world, table, obstacles)
        template = CollisionChecker(robot, table, obstacles, resolution_m=resolution_m, _world=world)
        entry = (template, robot, table, obstacles)
        with _BUILT_LOCK:
            _BUILT[key] = entry
            while len(_BUILT) > BUILT_CHECKERS_KEPT:
                _BUILT.popitem(last=False)
    return entry[0].clone()


# ------------------------------------------------------------------ the checker

class CollisionChecker:
    """State and edge validity for one robot in one environment, with an optional object.

    Parameters
    ----------
    robot: the robot model.
    table: the support table (checked as an obstacle; the object may rest on it).
    obstacles: static obstacles.
    resolution_m: largest motion, in metres, of any robot or held-object point between two
        checked states of an edge.
    """

    def __init__(self, robot: RobotModel, table: TableSpec | None, obstacles: Sequence[Obstacle], *,
                 resolution_m: float = DEFAULT_RESOLUTION_M, _world: _lazyprm.CollisionWorld | None = None) -> None:
        if (isinstance(resolution_m, bool) or not isinstance(resolution_m, numbers.Real)
                or not 1e-5 <= resolution_m < math.inf):
            raise InvalidArgumentError("resolution_m", "must be a finite number of metres >= 1e-5",
                                       value=resolution_m)
        self.robot = robot
        self.table = table
        self.obstacles = tuple(obstacles)
        self.resolution_m = float(resolution_m)
        self._env_names: list[str] = ["table"] if table is not None else []
        self._env_names += [o.name for o in self.obstacles]
        self._object_names: list[str] = []
        if _world is None:
            self.world = _lazyprm.CollisionWorld()
            self._build()
        else:
            self.world = _world
            self.world.clear_object()
        self._parts: tuple[Part, ...] = ()
        self.set_gripper_opening(None)
        self.situation = Situation.FREE
        self.set_situation(Situation.FREE)

    # ---- building
    def _build(self) -> None:
        world = self.world
        add_chain(world, self.robot)
        fingers = set(self.robot.gripper.finger_links) if self.robot.gripper else set()
        for i, (obj, arrays) in enumerate(zip(self.robot.collision_model.geometryObjects,
                                              _robot_arrays(self.robot))):
            idx = _add(world, _lazyprm.ROBOT, int(obj.parentJoint), _se3(obj.placement), arrays)
            if idx != i:  # the core numbers robot geometries in insertion order
                raise RobotModelError(f"collision world numbered geometry {obj.name!r} {idx}, expected {i}")
            if self.robot.geometry_link(i) in fingers:
                world.set_finger(i, True)
        for a, b in self.robot.self_collision_pairs:
            world.add_self_pair(a, b)
        add_environment(world, self.table, self.obstacles)

    def clone(self) -> "CollisionChecker":
        """A fresh checker on the same robot and environment, sharing the built geometry.

        The copy has no object, the gripper open and the FREE situation.
        """
        return CollisionChecker(self.robot, self.table, self.obstacles, resolution_m=self.resolution_m,
                                _world=self.world.clone())

    # ---- object
    def set_object(self, parts: Sequence[Part], name: str = "object") -> None:
        """The object's parts (object frame). It is not placed until `place_object`/`attach_object`."""
        self.world.clear_object()
        self._parts = tuple(parts)
        self._object_names = []
        for k, part in enumerate(self._parts):
            _add(self.world, _lazyprm.OBJECT, 0, part.pose, shape_arrays(part.shape))
            self._object_names.append(f"{name}/part{k}")

    def place_object(self, T_world_object: Transform) -> None:
        """The object rests at a world pose and is an obstacle to the robot."""
        self._require_object()
        self.world.set_object_static(check_transform(T_world_object, "T_world_object"))

    def attach_object(self, grasp: Transform) -> None:
        """The object moves with the end effector, held in `grasp` (grasp frame in the object frame)."""
        self._require_object()
        grasp = check_transform(grasp, "grasp")
        ee = self.robot.model.frames[self.robot.ee_frame_id]
        T_body_object = _se3(ee.placement) @ self.robot.T_ee_grasp @ invert(grasp)
        self.world.set_object_attached(int(ee.parentJoint), T_body_object)

    def remove_object(self) -> None:
        """No object in the world (it is neither an obstacle nor held)."""
        self.world.release_object()

    def _require_object(self) -> None:
        if not self._parts:
            raise InvalidArgumentError("object", "call set_object(parts) first")

    # ---- situation
    def set_gripper_opening(self, opening_m: float | None) -> None:
        """Distance between the finger pads (m); None = fully open."""
        if self.robot.gripper is None:
            return
        if opening_m is not None and (isinstance(opening_m, bool) or not isinstance(opening_m, numbers.Real)):
            raise InvalidArgumentError("opening_m", "must be a number of metres or None", value=opening_m)
        opening = self.robot.gripper.max_opening_m if opening_m is None else float(opening_m)
        if not (math.isfinite(opening) and 0.0 <= opening <= self.robot.gripper.max_opening_m + 1e-9):
            raise InvalidArgumentError("opening_m", f"must lie in [0, {self.robot.gripper.max_opening_m:.4f}] m",
                                       value=opening_m)
        self.world.gripper_value = self.robot.gripper.joint_value(opening)

    def set_situation(self, situation: Situation) -> None:
        """Set which contacts are allowed (see the module docstring)."""
        self.situation = situation
        self.world.fingers_touch_object = situation is not Situation.FREE
        self.world.object_touch_table = situation is not Situation.HOLDING_LIFTED

    # ---- queries
    @property
    def checks(self) -> int:
        """State checks performed by this checker so far."""
        return int(self.world.checks)

    def is_valid(self, q: Sequence[float]) -> bool:
        """No collision at `q` (self, table, obstacles, object as the situation allows)."""
        return bool(self.world.is_valid(q))

    def is_valid_batch(self, qs: np.ndarray) -> np.ndarray:
        return self.world.is_valid_batch(qs)

    def is_edge_valid(self, q0: Sequence[float], q1: Sequence[float], *, check_ends: bool = True) -> bool:
        """The straight joint-space segment q0→q1 is free at `resolution_m`."""
        return bool(self.world.is_edge_valid(q0, q1, self.resolution_m, check_ends))

    def is_path_valid(self, path: Iterable[Sequence[float]]) -> bool:
        """Every waypoint and every segment between consecutive waypoints is free."""
        arr = real_array(list(path) if not isinstance(path, np.ndarray) else path, "path")
        if arr.size == 0:
            return True
        if arr.ndim != 2 or arr.shape[1] != self.robot.nq:
            raise InvalidArgumentError("path", f"must be an (N, {self.robot.nq}) array of waypoints", value=arr.shape)
        if not np.all(np.isfinite(arr)):  # all of it: the check below may stop at the first collision
            raise InvalidArgumentError("path", "contains NaN or infinity")
        points = list(arr)
        if not self.is_valid(points[0]):
            return False
        return all(self.world.is_edge_valid(a, b, self.resolution_m, False) and self.is_valid(b)
                   for a, b in zip(points, points[1:]))

    def contacts(self, q: Sequence[float]) -> list[Contact]:
        """Every colliding pair at `q`, by name, for diagnostics."""
        names = [self.robot.geometry_link(i) for i in range(len(self.robot.collision_model.geometryObjects))]
        groups = {"self": (names, names), "robot-env": (names, self._env_names),
                  "robot-object": (names, self._object_names), "object-env": (self._object_names, self._env_names)}
        out = []
        for kind, a, b in self.world.contacts(q):
            first, second = groups[kind]
            out.append(Contact(kind, first[a], second[b]))
        return out

    def body_poses(self, q: Sequence[float]) -> np.ndarray:
        """World pose of each Pinocchio joint body at `q` (index 0 = universe)."""
        return self.world.body_poses(q)


def _joint_kind(joint) -> tuple[int, np.ndarray]:
    name = joint.shortname()
    axes = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}
    if name in ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRUBX", "JointModelRUBY", "JointModelRUBZ"):
        return 0, np.array(axes[name[-1]])
    if name in ("JointModelPX", "JointModelPY", "JointModelPZ"):
        return 1, np.array(axes[name[-1]])
    if name == "JointModelRevoluteUnaligned":
        return 0, np.asarray(joint.extract().axis, dtype=float)
    if name == "JointModelRevoluteUnboundedUnaligned":
        # the binding exposes no axis here: it is the angular part of the motion subspace
        jdata = joint.createData()
        q = np.zeros(joint.nq)
        q[0] = 1.0  # (cos, sin) of 0
        joint.calc(jdata, np.concatenate([np.zeros(joint.idx_q), q]) if joint.idx_q else q)
        return 0, np.asarray(jdata.S, dtype=float).reshape(6)[3:].copy()
    if name == "JointModelPrismaticUnaligned":
        return 1, np.asarray(joint.extract().axis, dtype=float)
    raise RobotModelError(f"unsupported joint type {name}: regrasp plans revolute and prismatic joints")


# ------------------------------------------------------------------ reference check

class ReferenceChecker:
    """Brute-force all-pairs check with `pinocchio.computeCollisions` on the same meshes.

    Slow on purpose: it exists to verify `CollisionChecker` (tests, benchmarks). It
    checks every self pair the fast checker checks *and* the pairs the model proved can
    never touch, so agreement also tests that proof; and every robot-environment pair.
    Robot-object pairs are not modelled.
    """

    def __init__(self, robot: RobotModel, table: TableSpec | None, obstacles: Sequence[Obstacle]) -> None:
        self.robot = robot
        geom = pin.GeometryModel()
        n_robot = len(robot.collision_model.geometryObjects)
        for obj in robot.collision_model.geometryObjects:
            geom.addGeometryObject(obj)
        env = []
        if table is not None:
            env.append(("table", Box(size=table.size), table.pose))
        env += [(o.name, o.shape, o.pose) for o in obstacles]
        for name, shape, pose in env:
            g = pin.GeometryObject(f"env/{name}", 0, 0, pin.SE3(pose[:3, :3].copy(), pose[:3, 3].copy()), coal_shape(shape))
            geom.addGeometryObject(g)
        for a, b in sorted(robot.self_collision_pairs + robot.separated_pairs):
            geom.addCollisionPair(pin.CollisionPair(a, b))
        for i in range(n_robot):
            for e in range(len(env)):
                geom.addCollisionPair(pin.CollisionPair(i, n_robot + e))
        self.geom = geom
        self.data = robot.model.createData()
        self.gdata = pin.GeometryData(geom)

    def is_valid(self, q: Sequence[float], opening_m: float | None = None) -> bool:
        qp = self.robot.configuration(np.asarray(q, dtype=float), opening_m)
        return not pin.computeCollisions(self.robot.model, self.data, self.geom, self.gdata, qp, True)

