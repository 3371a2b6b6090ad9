"""Scene and query files in, plan and path files out (FORMATS.md, version 1).

Validation happens here, once, at entry: a document either becomes a typed, immutable
spec (`regrasp.specs`) or raises `SceneError` naming the JSON pointer of the bad field,
what was found there and what is allowed. Nothing else escapes a reader, so a user never
sees a traceback from deep inside the planner.

Conventions the readers keep:

* Fields this version does not know are ignored: a format grows by adding fields.
* An optional field given as ``null`` counts as left out; a required one is an error.
* Relative file paths are resolved against the document's directory (``base_dir``;
  the current directory when parsing a dict without one) and must exist.
* Writing is deterministic: the same plan gives the same bytes (no timestamps, fixed
  key order, shortest round-trip floats), one waypoint per line.
"""

from __future__ import annotations

import dataclasses
import json
import math
import numbers
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, NoReturn, TypeVar

import numpy as np

from ._frozen import FrozenMap, readonly, thaw_json
from .perception.clouds import CLOUD_SUFFIXES, as_cloud, read_cloud
from .errors import InvalidArgumentError, RobotModelError, SceneError
from .meshes import load_mesh
from .geometry import Transform, make_transform, matrix_to_rpy, pose_to_dict, quat_to_matrix, rpy_to_matrix
from .specs import (
    Box,
    ConstraintSpec,
    Cylinder,
    GripperSpec,
    JointValues,
    Mesh,
    ObjectObservation,
    Obstacle,
    ObjectSpec,
    Part,
    QuerySpec,
    RobotSpec,
    SceneSpec,
    Shape,
    Sphere,
    TableSpec,
)
from .urdf_check import read_urdf
from .trajectory import ACTIONS, MODES, SEGMENT_FIELDS, PathResult, PathStatus, Plan, PlanStatus, Segment

__all__ = [
    "SCENE_FORMAT", "QUERY_FORMAT", "PLAN_FORMAT", "PATH_FORMAT", "BUILTIN_ROBOTS",
    "load_scene", "parse_scene", "load_query", "parse_query", "load_document",
    "plan_to_dict", "write_plan", "read_plan", "parse_plan",
    "path_to_dict", "write_path", "read_path", "parse_path", "to_json", "RUN_FORMAT", "run_to_dict", "write_run",
]

SCENE_FORMAT = "regrasp.scene/1"
QUERY_FORMAT = "regrasp.query/1"
PLAN_FORMAT = "regrasp.plan/1"
PATH_FORMAT = "regrasp.path/1"

BUILTIN_ROBOTS: tuple[str, ...] = ("fetch", "panda")
"""Robot names that need no `urdf`; any other name must come with one."""

SHAPES: tuple[str, ...] = ("box", "cylinder", "sphere", "mesh")
MESH_SUFFIXES: tuple[str, ...] = (".stl", ".obj", ".ply")
CONSTRAINT_TYPES: tuple[str, ...] = ("slide", "upright")

REST_HEIGHT_TOL_M = 1e-3
"""How far (m) a resting object's frame may be from the table-top height."""
REST_TILT_TOL_RAD = 1e-3
"""Largest roll or pitch (rad) of an object resting on the table."""
TABLE_LEVEL_TOL_RAD = 1e-3
"""Largest tilt (rad) of the table's top face: sliding and placing assume it level."""
TABLE_EDGE_TOL_M = 1e-6
"""Slack (m) for an object origin exactly on the table's edge."""
MAX_GRIPPER_OPENING_M = 0.2
DEFAULT_TIME_LIMIT_S = 10.0
MAX_COORDINATE_M = 1e6
"""Largest |x|, |y|, |z| (m) of a pose in a file: beyond it float rounding leaves no
millimetre, and products of such values overflow."""
MAX_SIZE_M = 1e3
"""Largest box edge, radius or length (m) of a shape: a table-top scene holds nothing a
kilometre across, and the collision core's bounds overflow long before 1e300."""
MAX_SEED = 2**64 - 1
"""Largest seed: the planner's generator takes a 64-bit unsigned seed."""

T = TypeVar("T")
S = TypeVar("S", SceneSpec, QuerySpec)


# --------------------------------------------------------------------------- reader


def _escape(key: str | int) -> str:
    """One JSON-pointer reference token (RFC 6901)."""
    return str(key).replace("~", "~0").replace("/", "~1")


def _kind(value: Any) -> str:
    """The JSON name of a value's type, for messages."""
    if value is None:
        return "null"
    if isinstance(value, (bool, np.bool_)):
        return "a boolean"
    if isinstance(value, numbers.Number):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, (list, tuple)):
        return "an array"
    if isinstance(value, Mapping):
        return "an object"
    return type(value).__name__


def _is_number(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _bounds_text(gt: float | None = None, ge: float | None = None, le: float | None = None) -> str:
    limits = [f"{op} {v:g}" for op, v in ((">", gt), (">=", ge), ("<=", le)) if v is not None]
    return "a finite number" + (" " + " and ".join(limits) if limits else "")


class _Reader:
    """A value inside a document and its JSON pointer, so every check can say where it failed.

    Methods either return the value in its typed form or raise `SceneError` at this
    pointer (or a child's, for a missing field).
    """

    __slots__ = ("value", "pointer", "source")

    def __init__(self, value: Any, pointer: str = "", source: str | None = None) -> None:
        self.value = value
        self.pointer = pointer
        self.source = source

    # -- failing

    def fail(self, message: str, *, allowed: str | None = None) -> NoReturn:
        raise SceneError(self.pointer or "/", message, value=self.value, allowed=allowed, source=self.source)

    def wrong_type(self, allowed: str) -> NoReturn:
        self.fail(f"wrong type ({_kind(self.value)})", allowed=allowed)

    def missing(self, key: str, allowed: str | None = None) -> NoReturn:
        raise SceneError(f"{self.pointer}/{_escape(key)}", "missing required field", allowed=allowed,
                         source=self.source)

    # -- structure

    def child(self, key: str | int) -> _Reader:
        return _Reader(self.value[key], f"{self.pointer}/{_escape(key)}", self.source)

    def obj(self) -> _Reader:
        if not isinstance(self.value, Mapping):
            self.wrong_type("an object")
        return self

    def has(self, key: str) -> bool:
        """Whether an object gives `key` (a ``null`` counts as not given)."""
        return isinstance(self.value, Mapping) and self.value.get(key) is not None

    def req(self, key: str, allowed: str | None = None) -> _Reader:
        self.obj()
        if key not in self.value:
            self.missing(key, allowed)
        return self.child(key)

    def opt(self, key: str) -> _Reader | None:
        self.obj()
        return self.child(key) if self.has(key) else None

    def get(self, key: str, read: Callable[[_Reader], T], default: T) -> T:
        """`read` of an optional field, or `default` when it is left out."""
        child = self.opt(key)
        return default if child is None else read(child)

    def items(self) -> list[_Reader]:
        if not isinstance(self.value, (list, tuple)):
            self.wrong_type("an array")
        return [self.child(i) for i in range(len(self.value))]

    def entries(self) -> list[tuple[str, _Reader]]:
        self.obj()
        for key in self.value:
            if not isinstance(key, str):
                self.fail("object keys must be strings", allowed="string keys")
            if not _encodable(key):
                self.fail("a key is not valid Unicode (a lone surrogate escape)", allowed="text that UTF-8 can encode")
        return [(key, self.child(key)) for key in self.value]

    # -- scalars

    def number(self, *, gt: float | None = None, ge: float | None = None, le: float | None = None) -> float:
        allowed = _bounds_text(gt, ge, le)
        if not _is_number(self.value):
            self.wrong_type(allowed)
        try:
            x = float(self.value)
        except OverflowError:
            x = math.inf
        if not math.isfinite(x):
            self.fail("not a finite number", allowed=allowed)
        if (gt is not None and not x > gt) or (ge is not None and not x >= ge) or (le is not None and not x <= le):
            self.fail("out of range", allowed=allowed)
        return x

    def integer(self, *, ge: int | None = None, le: int | None = None) -> int:
        allowed = "an integer" + ("" if ge is None else f" >= {ge}") + ("" if le is None else f" and <= {le}")
        if not isinstance(self.value, numbers.Integral) or isinstance(self.value, (bool, np.bool_)):
            self.wrong_type(allowed)
        if (ge is not None and self.value < ge) or (le is not None and self.value > le):
            self.fail("out of range", allowed=allowed)
        return int(self.value)

    def boolean(self) -> bool:
        if not isinstance(self.value, bool):
            self.wrong_type("true or false")
        return self.value

    def string(self, *, choices: tuple[str, ...] | None = None, allowed: str | None = None,
               empty_ok: bool = False) -> str:
        """A string (non-empty unless `empty_ok`), one of `choices` if given."""
        if not isinstance(self.value, str):
            self.wrong_type(allowed or "a string")
        if not _encodable(self.value):
            self.fail("not valid Unicode (a lone surrogate escape)", allowed="text that UTF-8 can encode")
        if choices is not None and self.value not in choices:
            self.fail("unknown value", allowed=allowed or ", ".join(choices))
        if not self.value and not empty_ok:
            self.fail("empty string", allowed=allowed or "a non-empty string")
        return self.value

    def format_tag(self, expected: str) -> None:
        if not (isinstance(self.value, str) and self.value == expected):
            self.fail("unknown format", allowed=f'"{expected}"')

    # -- composites

    def vector(self, n: int, **bounds: float) -> tuple[float, ...]:
        items = self.items()
        if len(items) != n:
            self.fail(f"expected {n} numbers, got {len(items)}", allowed=f"{n} x {_bounds_text(**bounds)}")
        return tuple(item.number(**bounds) for item in items)

    def quaternion(self) -> tuple[float, ...]:
        """``[x, y, z, w]``, scaled so its largest entry is 1 (any non-zero norm will do)."""
        q = self.vector(4)
        scale = max(abs(c) for c in q)
        if scale == 0.0:
            self.fail("zero quaternion", allowed="[x, y, z, w] with a non-zero norm")
        return tuple(c / scale for c in q)

    def rotation_key(self) -> str:
        return "rpy" if self.has("rpy") else "quat"

    def pose(self, *, bounded: bool = True) -> Transform:
        """``{"xyz", "rpy"}`` or ``{"xyz", "quat"}`` as a read-only 4x4 transform.

        `bounded`: positions within `MAX_COORDINATE_M` (scene and query input); plan and
        path files, which the library wrote, round-trip any finite pose."""
        self.obj()
        if self.has("rpy") == self.has("quat"):
            self.fail("a pose gives exactly one of rpy and quat",
                      allowed='"xyz": [x, y, z] and one of "rpy": [roll, pitch, yaw] or "quat": [x, y, z, w]')
        xyz = self.req("xyz").vector(3, ge=-MAX_COORDINATE_M, le=MAX_COORDINATE_M) if bounded else self.req("xyz").vector(3)
        if self.has("rpy"):
            rot = rpy_to_matrix(self.child("rpy").vector(3))
        else:
            rot = quat_to_matrix(self.child("quat").quaternion())
        return readonly(make_transform(xyz, rot))

    def names(self) -> tuple[str, ...]:
        """A non-empty list of unique, non-empty strings (joint names)."""
        items = self.items()
        if not items:
            self.fail("empty list", allowed="at least one name")
        seen: dict[str, int] = {}
        for i, item in enumerate(items):
            name = item.string()
            if name in seen:
                item.fail(f"duplicate name (first at {self.pointer}/{seen[name]})", allowed="unique names")
            seen[name] = i
        return tuple(seen)

    def waypoints(self, width: int, *, min_rows: int = 0) -> np.ndarray:
        """An (N, width) read-only array of finite numbers.

        One numpy pass for the usual all-float file; a per-number pass only when that
        fails, to name the bad value's pointer.
        """
        rows = self.items()
        if len(rows) < min_rows:
            self.fail(f"expected at least {min_rows} waypoint(s)", allowed=f"a list of {width}-vectors")
        fast = _plain_matrix(self.value, width)
        if fast is not None:
            return readonly(fast)
        return readonly(np.array([row.vector(width) for row in rows], dtype=float).reshape(len(rows), width))

    def json_data(self) -> Any:
        """Free-form JSON (stats, extra fields): any structure, but numbers must be finite."""
        try:
            return _json_data(self)
        except RecursionError:
            self.fail("nested too deeply")


def _encodable(text: str) -> bool:
    """Whether UTF-8 can write `text` (JSON's \\ud800 escapes decode to lone surrogates it cannot)."""
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        return False
    return True


def _plain_matrix(rows: Any, width: int) -> np.ndarray | None:
    """`rows` as an array if it is a list of `width`-lists of plain finite numbers, else None."""
    plain = (float, int)
    if not all(type(row) is list and len(row) == width and all(type(x) in plain for x in row) for row in rows):
        return None
    try:
        arr = np.array(rows, dtype=float).reshape(len(rows), width)
    except OverflowError:
        return None
    return arr if np.isfinite(arr).all() else None


def _json_data(r: _Reader) -> Any:
    v = r.value
    if v is None or isinstance(v, (bool, str)):
        return v
    if isinstance(v, numbers.Integral) and not isinstance(v, np.bool_):
        return int(v)  # JSON integers have no range limit
    if _is_number(v):
        return r.number()
    if isinstance(v, (list, tuple)):
        return [_json_data(item) for item in r.items()]
    if isinstance(v, Mapping):
        return {key: _json_data(item) for key, item in r.entries()}
    r.wrong_type("JSON data")


def _build(r: _Reader, make: Callable[..., T], **fields: Any) -> T:
    """Construct a result type; its own checks, should one catch what the reader did not,
    still surface as a `SceneError` at this pointer."""
    try:
        return make(**fields)
    except InvalidArgumentError as exc:
        r.fail(str(exc))


# --------------------------------------------------------------------------- files


def _resolve(r: _Reader, base_dir: Path | None, *, directory: bool = False,
             suffixes: tuple[str, ...] | None = None) -> Path:
    """A path field, resolved against the document's directory; it must exist."""
    what = "directory" if directory else "file"
    text = r.string(allowed=f"a path to an existing {what}")
    try:
        path = Path(text)
        if not path.is_absolute():
            path = (base_dir if base_dir is not None else Path.cwd()) / path
        exists = path.is_dir() if directory else path.is_file()
    except (OSError, ValueError) as exc:
        r.fail(f"cannot access {what}: {exc}")
    if not exists:
        r.fail(f"{what} does not exist: {path}", allowed=f"a path to an existing {what}, relative to the document")
    if suffixes is not None and path.suffix.lower() not in suffixes:
        r.fail("unsupported file type", allowed=", ".join(s[1:].upper() for s in suffixes))
    return path


def _read_json(path: str | Path) -> Any:
    """The parsed document of a file; unreadable or malformed files are SceneErrors at ``/``."""
    source = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise SceneError("/", f"not UTF-8 text: {exc.reason} at byte {exc.start}", source=source,
                         allowed="a JSON document in UTF-8 (a BOM is allowed)") from None
    except (OSError, ValueError) as exc:
        raise SceneError("/", f"cannot read the file: {exc}", source=source) from exc
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise SceneError("/", f"not valid JSON: {exc.msg} at line {exc.lineno} column {exc.colno}",
                         source=source) from exc
    except (ValueError, RecursionError) as exc:
        raise SceneError("/", f"not valid JSON: {exc}", source=source) from exc


def _document_dir(path: str | Path) -> Path:
    return Path(path).absolute().parent


# --------------------------------------------------------------------------- geometry fields


def _scale(r: _Reader) -> tuple[float, float, float]:
    if _is_number(r.value):
        s = r.number(gt=0)
        return (s, s, s)
    if isinstance(r.value, (list, tuple)):
        sx, sy, sz = r.vector(3, gt=0)
        return (sx, sy, sz)
    r.wrong_type("a number > 0 or three numbers > 0")


def _shape(r: _Reader, base_dir: Path | None) -> Shape:
    kind = r.req("shape").string(choices=SHAPES)
    if kind == "box":
        sx, sy, sz = r.req("size").vector(3, gt=0, le=MAX_SIZE_M)
        return Box(size=(sx, sy, sz))
    if kind == "cylinder":
        return Cylinder(radius=r.req("radius").number(gt=0, le=MAX_SIZE_M),
                        length=r.req("length").number(gt=0, le=MAX_SIZE_M))
    if kind == "sphere":
        return Sphere(radius=r.req("radius").number(gt=0, le=MAX_SIZE_M))
    return _mesh(r.req("file"), r, base_dir)


def _mesh(file_r: _Reader, r: _Reader, base_dir: Path | None) -> Mesh:
    """A mesh shape whose file is read and checked now (`regrasp.meshes`), so a degenerate
    or unreadable mesh is refused at its pointer rather than when a checker is built."""
    mesh = Mesh(file=_resolve(file_r, base_dir, suffixes=MESH_SUFFIXES), scale=r.get("scale", _scale, (1.0, 1.0, 1.0)))
    try:
        load_mesh(str(mesh.file), tuple(float(v) for v in mesh.scale))
    except InvalidArgumentError as exc:
        file_r.fail(str(exc).removeprefix("mesh: "), allowed="a mesh with at least one non-degenerate triangle and "
                    "finite coordinates")
    return mesh


def _obstacles(r: _Reader, base_dir: Path | None) -> tuple[Obstacle, ...]:
    out: list[Obstacle] = []
    first: dict[str, int] = {}
    for i, item in enumerate(r.items()):
        name_r = item.req("name")
        name = name_r.string()
        if name in first:
            name_r.fail(f"duplicate obstacle name (first at {r.pointer}/{first[name]}/name)", allowed="unique names")
        first[name] = i
        out.append(Obstacle(name=name, shape=_shape(item, base_dir), pose=item.req("pose").pose()))
    return tuple(out)


def _table(r: _Reader) -> TableSpec:
    sx, sy, sz = r.req("size").vector(3, gt=0, le=MAX_SIZE_M)
    pose_r = r.req("pose")
    pose = pose_r.pose()
    if not float(np.abs(pose[2, :3]).max()) >= math.cos(TABLE_LEVEL_TOL_RAD):
        pose_r.child(pose_r.rotation_key()).fail(
            "the table must be level: its top face horizontal",
            allowed=f"one of its axes vertical within {TABLE_LEVEL_TOL_RAD:g} rad")
    return TableSpec(size=(sx, sy, sz), pose=pose)


def _over_table(table: TableSpec, xy: np.ndarray) -> bool:
    """Whether the point of the table-top plane above `xy` lies on the table's top face."""
    point = np.array([xy[0], xy[1], table.top_height])
    local = table.pose[:3, :3].T @ (point - table.pose[:3, 3])
    return bool(np.all(np.abs(local) <= 0.5 * np.asarray(table.size) + TABLE_EDGE_TOL_M))


def _placement(r: _Reader, table: TableSpec) -> Transform:
    """An object pose that rests on the table: at its top height, upright, over its top face."""
    pose = r.pose()
    top = table.top_height
    if not abs(pose[2, 3] - top) <= REST_HEIGHT_TOL_M:
        r.child("xyz").child(2).fail(f"the object must rest on the table top (height {top:.6g} m)",
                                     allowed=f"{top:.6g} m within {REST_HEIGHT_TOL_M:g} m")
    roll, pitch, _ = matrix_to_rpy(pose[:3, :3])
    if not max(abs(roll), abs(pitch)) <= REST_TILT_TOL_RAD:
        r.child(r.rotation_key()).fail("an object resting on the table is upright: roll and pitch 0",
                                       allowed=f"[0, 0, yaw] within {REST_TILT_TOL_RAD:g} rad")
    if not _over_table(table, pose[:2, 3]):
        r.child("xyz").fail("the object must stand over the table top", allowed="x, y over the table's top face")
    return pose


# --------------------------------------------------------------------------- scene parts


def _parts(r: _Reader, base_dir: Path | None) -> tuple[Part, ...]:
    """`parts`, or one uniform-density `mesh` part with the whole `mass`."""
    allowed = '"parts", or "mesh" and "mass"'
    if r.has("parts") and r.has("mesh"):
        r.fail("an object gives parts or a mesh, not both", allowed=allowed)
    if r.has("mesh"):
        mesh = _mesh(r.child("mesh"), r, base_dir)
        return (Part(shape=mesh, mass=r.req("mass").number(gt=0), pose=readonly(np.eye(4))),)
    parts_r = r.req("parts", allowed)
    items = parts_r.items()
    if not items:
        parts_r.fail("an object needs at least one part", allowed="a non-empty list of parts")
    return tuple(Part(shape=_shape(p, base_dir), mass=p.req("mass").number(gt=0), pose=p.req("pose").pose())
                 for p in items)


OBSERVATION_BELOW_TABLE_TOL_M = 0.005
"""How far (m) below the table top an observed point may lie (depth noise at the contact)."""


def _observation(r: _Reader, base_dir: Path | None, table: TableSpec) -> ObjectObservation:
    """`object.observation`: a segmented cloud (PLY/.npy file or inline points) and the camera pose."""
    r.obj()
    cloud_r = r.req("cloud", "a PLY or .npy file, or a list of [x, y, z] points")
    source = None
    try:
        if isinstance(cloud_r.value, str):
            source = _resolve(cloud_r, base_dir, suffixes=CLOUD_SUFFIXES)
            points = read_cloud(source, "cloud")
        elif isinstance(cloud_r.value, list):
            points = as_cloud(cloud_r.waypoints(3), "cloud")
        else:
            cloud_r.wrong_type("a PLY or .npy file name, or a list of [x, y, z] points")
    except InvalidArgumentError as exc:
        cloud_r.fail(str(exc).removeprefix("cloud: "))
    top = table.top_height
    low = points[:, 2] < top - OBSERVATION_BELOW_TABLE_TOL_M
    if low.any():
        k = int(np.argmax(low))
        raise SceneError(cloud_r.pointer, f"point {k} lies {1000 * (top - points[k, 2]):.1f} mm below the table top: "
                         "the cloud must be the object resting on the table, in the world frame",
                         value=points[k].tolist(), allowed=f"every z >= {top - OBSERVATION_BELOW_TABLE_TOL_M:.6g} m",
                         source=cloud_r.source)
    camera = r.req("camera").pose()
    return ObjectObservation(points=points, camera=readonly(camera), source=source)


def _object(r: _Reader, base_dir: Path | None, table: TableSpec | None) -> ObjectSpec:
    """A scene's object (with `table`: named, with start and goal resting on it) or a
    query's held object (no `table`: its pose follows from the joints and the grasp).

    A scene's object may give an `observation` (a camera's cloud) and then may leave out
    its parts; it must then give its `mass`.
    """
    r.obj()
    name = r.req("name").string() if table is not None else r.get("name", _Reader.string, "object")
    observation = _observation(r.child("observation"), base_dir, table) if (
        table is not None and r.has("observation")) else None
    mass_kg = None
    if observation is not None and not (r.has("parts") or r.has("mesh")):
        parts: tuple[Part, ...] = ()
        mass_kg = r.req("mass", "the object's mass (kg): a scene without parts must weigh its object").number(gt=0)
    else:
        parts = _parts(r, base_dir)
    friction = r.req("friction").number(ge=0)
    if table is None:
        for key in ("start", "goal"):
            if r.has(key):
                r.child(key).fail("a held object has no start or goal: its pose follows from the joints "
                                  "and the grasp", allowed="no start or goal")
        return ObjectSpec(name=name, parts=parts, friction=friction)
    start = _placement(r.req("start"), table)
    goal = _placement(r.req("goal"), table)
    return ObjectSpec(name=name, parts=parts, friction=friction, start=start, goal=goal, observation=observation,
                      mass_kg=mass_kg)


def _joint_map(r: _Reader) -> FrozenMap[str, float]:
    values = {}
    for name, item in r.entries():
        if not name:
            item.fail("empty joint name", allowed="joint names")
        values[name] = item.number()
    return FrozenMap(values)


def _robot(r: _Reader, base_dir: Path | None) -> RobotSpec:
    r.obj()
    """A built-in robot by `name`, or a user's robot by `urdf` (any name; it then needs
    `end_effector`, since no model default exists)."""
    r.obj()
    if r.has("urdf"):
        urdf: Path | None = _resolve(r.child("urdf"), base_dir)
        name = r.get("name", _Reader.string, "custom")
        end_effector: str | None = r.req("end_effector", "the end-effector frame of the URDF").string()
    else:
        urdf = None
        name = r.req("name").string(choices=BUILTIN_ROBOTS,
                                    allowed=", ".join(BUILTIN_ROBOTS) + ' (any other name needs "urdf")')
        end_effector = r.get("end_effector", _Reader.string, None)
    return RobotSpec(
        name=name,
        base=r.get("base", _Reader.pose, readonly(np.eye(4))),
        planning_joints=r.get("planning_joints", _Reader.names, None),
        q_init=r.get("q_init", _joint_map, None),
        urdf=urdf,
        srdf=r.get("srdf", lambda s: _resolve(s, base_dir), None),
        package_dirs=r.get("package_dirs", lambda d: _directories(d, base_dir), ()),
        end_effector=end_effector,
        grasp_frame=r.get("grasp_frame", _Reader.pose, None),
    )


def _robot_joints(r: _Reader, spec: RobotSpec) -> tuple[str, ...]:
    """The planning joints `spec`'s robot will have, checked against its URDF now: a
    URDF problem (bad geometry, zero axis, lower > upper) fails at ``/robot/urdf``, an
    unknown planning joint at its entry, an unknown `q_init` joint at its key."""
    from .robots import builtin_joint_facts  # noqa: PLC0415 - needs the robot packages

    if spec.urdf is not None:
        urdf_r = r.child("urdf")
        try:
            facts = read_urdf(Path(spec.urdf).read_text(encoding="utf-8"))
        except (OSError, UnicodeError) as exc:
            urdf_r.fail(f"cannot read the URDF: {exc}")
        except RobotModelError as exc:
            urdf_r.fail(f"bad URDF: {exc}")
        default = facts.default_planning_joints()
    else:
        try:
            facts, default = builtin_joint_facts(spec.name)
        except RobotModelError as exc:
            r.child("name").fail(str(exc))
    movable = facts.movable
    if spec.planning_joints is not None:
        for i, joint in enumerate(spec.planning_joints):
            if joint not in movable:
                r.child("planning_joints").child(i).fail(
                    "not a movable (revolute, continuous or prismatic) joint of the robot",
                    allowed=", ".join(movable))
    if spec.q_init is not None:
        for joint in spec.q_init:
            if joint not in facts.joint_types:
                r.child("q_init").child(joint).fail(f"unknown joint {joint!r}", allowed="joint names of the robot")
    planning = spec.planning_joints if spec.planning_joints is not None else default
    if not planning:
        r.fail("the robot has no movable joint to plan for", allowed="a URDF with a revolute or prismatic joint")
    return planning


def _directories(r: _Reader, base_dir: Path | None) -> tuple[Path, ...]:
    return tuple(_resolve(item, base_dir, directory=True) for item in r.items())


def _gripper(r: _Reader) -> GripperSpec:
    return GripperSpec(max_holding_torque=r.req("max_holding_torque").number(ge=0),
                       force=r.get("force", lambda f: f.number(gt=0), 100.0))


# --------------------------------------------------------------------------- query parts


def _joint_values(r: _Reader, planning_joints: tuple[str, ...]) -> JointValues:
    """A joint map over (some of) the planning joints, or a full vector over them."""
    if isinstance(r.value, Mapping):
        values = _joint_map(r)
        for name in values:
            if name not in planning_joints:
                r.child(name).fail(f"unknown planning joint {name!r}", allowed=", ".join(planning_joints))
        return values
    if not isinstance(r.value, (list, tuple)):
        r.wrong_type("a map of joint name to value, or a list of values over robot.planning_joints")
    values = tuple(item.number() for item in r.items())
    if not values:
        r.fail("empty joint vector", allowed="one value per planning joint")
    if len(values) != len(planning_joints):
        r.fail(f"expected {len(planning_joints)} values, got {len(values)}", allowed="one value per planning joint")
    return values


def _constraint(r: _Reader, base_dir: Path | None) -> ConstraintSpec:
    kind = r.req("type").string(choices=CONSTRAINT_TYPES)
    grasp = r.req("grasp").pose()
    held = r.get("object", lambda o: _object(o, base_dir, table=None), None)
    return ConstraintSpec(type=kind, grasp=grasp, object=held)  # type: ignore[arg-type]


def _opening(r: _Reader) -> float:
    return r.req("opening").number(gt=0, le=MAX_GRIPPER_OPENING_M)


# --------------------------------------------------------------------------- scene and query


def parse_scene(doc: Any, *, base_dir: str | Path | None = None, source: str | None = None) -> SceneSpec:
    """A `regrasp.scene/1` document as a `SceneSpec`; `SceneError` names any bad field.

    `base_dir` is where relative file paths start (the current directory if None);
    `source` labels errors (a file name).
    """
    base = None if base_dir is None else Path(base_dir)
    r = _Reader(doc, "", source).obj()
    r.req("format").format_tag(SCENE_FORMAT)
    name = r.req("name").string()
    robot_r = r.req("robot")
    robot = _robot(robot_r, base)
    _robot_joints(robot_r, robot)
    table = _table(r.req("table"))
    return SceneSpec(
        name=name,
        robot=robot,
        table=table,
        obstacles=r.get("obstacles", lambda o: _obstacles(o, base), ()),
        object=_object(r.req("object"), base, table),
        gripper=_gripper(r.req("gripper")),
    )


def load_scene(path: str | Path) -> SceneSpec:
    """Read and validate a scene file; relative paths in it start at its directory."""
    spec = parse_scene(_read_json(path), base_dir=_document_dir(path), source=str(path))
    return _with_source(spec, path)


def parse_query(doc: Any, *, base_dir: str | Path | None = None, source: str | None = None) -> QuerySpec:
    """A `regrasp.query/1` document as a `QuerySpec`; `SceneError` names any bad field."""
    base = None if base_dir is None else Path(base_dir)
    r = _Reader(doc, "", source).obj()
    r.req("format").format_tag(QUERY_FORMAT)
    name = r.req("name").string()
    robot_r = r.req("robot")
    robot = _robot(robot_r, base)
    planning = _robot_joints(robot_r, robot)
    return QuerySpec(
        name=name,
        robot=robot,
        table=r.get("table", _table, None),
        obstacles=r.get("obstacles", lambda o: _obstacles(o, base), ()),
        start=_joint_values(r.req("start"), planning),
        goal=_joint_values(r.req("goal"), planning),
        constraint=r.get("constraint", lambda c: _constraint(c, base), None),
        gripper_opening=r.get("gripper", _opening, None),
        time_limit_s=r.get("time_limit", lambda t: t.number(gt=0), DEFAULT_TIME_LIMIT_S),
        seed=r.get("seed", lambda s: s.integer(ge=0, le=MAX_SEED), 0),
    )


def load_query(path: str | Path) -> QuerySpec:
    """Read and validate a query file; relative paths in it start at its directory."""
    spec = parse_query(_read_json(path), base_dir=_document_dir(path), source=str(path))
    return _with_source(spec, path)


def load_document(path: str | Path) -> SceneSpec | QuerySpec:
    """A scene or a query file, by its `format` (anything else is a `SceneError` at /format)."""
    doc = _read_json(path)
    source = str(path)
    if isinstance(doc, Mapping) and doc.get("format") == QUERY_FORMAT:
        return _with_source(parse_query(doc, base_dir=_document_dir(path), source=source), path)
    if isinstance(doc, Mapping) and doc.get("format") != SCENE_FORMAT:
        raise SceneError("/format", "unknown format", value=doc.get("format"),
                         allowed=f'"{SCENE_FORMAT}" or "{QUERY_FORMAT}"', source=source)
    return _with_source(parse_scene(doc, base_dir=_document_dir(path), source=source), path)


def _with_source(spec: S, path: str | Path) -> S:
    return dataclasses.replace(spec, source=Path(path).absolute())  # type: ignore[type-var]


# --------------------------------------------------------------------------- plans and paths


def _pose_dict(pose: Transform) -> dict[str, list[float]]:
    """`pose_to_dict`, with -0.0 written as 0.0."""
    return {k: [v + 0.0 for v in vs] for k, vs in pose_to_dict(pose).items()}


def _segment_to_dict(seg: Segment) -> dict[str, Any]:
    doc: dict[str, Any] = {"mode": seg.mode, "action": seg.action, "holding": seg.holding}
    if seg.object_pose is not None:
        doc["object_pose"] = _pose_dict(seg.object_pose)
    if seg.grasp is not None:
        doc["grasp"] = _pose_dict(seg.grasp)
    doc.update(thaw_json(seg.extra))
    doc["path"] = seg.path.tolist()
    if seg.time_from_start is not None:
        doc["time_from_start"] = seg.time_from_start.tolist()
    return doc


def plan_to_dict(plan: Plan) -> dict[str, Any]:
    """The `regrasp.plan/1` document of a plan (plain dicts, lists and floats)."""
    doc: dict[str, Any] = {"format": PLAN_FORMAT, "scene": plan.scene, "status": plan.status.value}
    if plan.reason is not None:
        doc["reason"] = plan.reason
    doc["joint_names"] = list(plan.joint_names)
    doc["segments"] = [_segment_to_dict(s) for s in plan.segments]
    doc["stats"] = thaw_json(plan.stats)
    return doc


def path_to_dict(result: PathResult) -> dict[str, Any]:
    """The `regrasp.path/1` document of a motion-planning result."""
    doc: dict[str, Any] = {"format": PATH_FORMAT, "name": result.name, "status": result.status.value}
    if result.reason is not None:
        doc["reason"] = result.reason
    doc["joint_names"] = list(result.joint_names)
    doc["path"] = result.path.tolist()
    doc["stats"] = thaw_json(result.stats)
    return doc


RUN_FORMAT = "regrasp.run/1"


def run_to_dict(report: Any) -> dict[str, Any]:
    """The `regrasp.run/1` document of an `execution.RunReport`."""
    doc: dict[str, Any] = {"format": RUN_FORMAT, "scene": report.scene, "status": report.status}
    if report.reason is not None:
        doc["reason"] = report.reason
    doc.update(physics=bool(report.physics), observations=int(report.observations), replans=int(report.replans))
    if report.object_final is not None:
        doc["object_final"] = _pose_dict(report.object_final)
    if report.goal_error is not None:
        doc["goal_error"] = dict(report.goal_error)
    if report.max_tilt_in_hand_rad is not None:
        doc["max_tilt_in_hand_rad"] = round(float(report.max_tilt_in_hand_rad), 6)
    doc["dropped"] = bool(report.dropped)
    doc["executed"] = plan_to_dict(report.executed)
    return doc


def write_run(report: Any, path: str | Path) -> None:
    """Write a run report (`regrasp.run/1`); the same run gives the same bytes."""
    _write(to_json(run_to_dict(report)), path)


def to_json(doc: Mapping[str, Any]) -> str:
    """The deterministic text of a document, as `write_plan`/`write_path` write it.

    Nested containers one item a line, flat arrays (an xyz, a waypoint) on one line,
    keys in the document's order, floats in shortest round-trip form, a final newline.
    """
    return _emit(doc, 0) + "\n"


def _emit(value: Any, depth: int) -> str:
    inner, outer = " " * (depth + 1), " " * depth
    if isinstance(value, Mapping) and value:
        items = (f"{inner}{json.dumps(str(k))}: {_emit(v, depth + 1)}" for k, v in value.items())
        return "{\n" + ",\n".join(items) + "\n" + outer + "}"
    if isinstance(value, (list, tuple)) and any(isinstance(v, (Mapping, list, tuple)) for v in value):
        items = (inner + _emit(v, depth + 1) for v in value)
        return "[\n" + ",\n".join(items) + "\n" + outer + "]"
    return json.dumps(thaw_json(value), allow_nan=False)


def _write(text: str, path: str | Path) -> None:
    Path(path).write_bytes(text.encode("utf-8"))  # bytes: no platform newline translation


def write_plan(plan: Plan, path: str | Path) -> None:
    """Write a plan file (`regrasp.plan/1`); the same plan always gives the same bytes."""
    _write(to_json(plan_to_dict(plan)), path)


def write_path(result: PathResult, path: str | Path) -> None:
    """Write a path file (`regrasp.path/1`); the same result always gives the same bytes."""
    _write(to_json(path_to_dict(result)), path)


def _segment(r: _Reader, width: int) -> Segment:
    r.obj()
    mode = r.req("mode").string(choices=MODES)
    action = r.req("action").string(choices=ACTIONS)
    holding = r.req("holding").boolean()
    object_pose = r.get("object_pose", lambda p: p.pose(bounded=False), None)
    grasp = r.get("grasp", lambda p: p.pose(bounded=False), None)
    if holding and grasp is None:
        r.missing("grasp", "a pose: required while holding")
    if not holding and object_pose is None:
        r.missing("object_pose", "a pose: required while not holding")
    path = r.req("path").waypoints(width, min_rows=1)
    times = r.get("time_from_start", lambda t: _times(t, len(path)), None)
    extra = {key: item.json_data() for key, item in r.entries() if key not in SEGMENT_FIELDS}
    return _build(r, Segment, mode=mode, action=action, holding=holding, path=path,
                  object_pose=object_pose, grasp=grasp, time_from_start=times, extra=extra)


def _times(r: _Reader, n: int) -> tuple[float, ...]:
    """`time_from_start`: one non-negative time per waypoint, non-decreasing."""
    times = r.vector(n, ge=0.0)
    for k in range(1, n):
        if times[k] < times[k - 1]:
            r.child(k).fail(f"time {times[k]:g} s comes before the previous waypoint's {times[k - 1]:g} s",
                            allowed="non-decreasing times")
    return times


def _stats(r: _Reader) -> dict[str, Any]:
    r.obj()
    return r.json_data()


def _reason(r: _Reader, required: bool) -> str | None:
    if required:
        return r.req("reason", "a string saying why").string()
    return r.get("reason", lambda s: s.string(allowed="a string", empty_ok=True), None)


def parse_plan(doc: Any, *, source: str | None = None) -> Plan:
    """A `regrasp.plan/1` document as a `Plan`; `SceneError` names any bad field."""
    r = _Reader(doc, "", source).obj()
    r.req("format").format_tag(PLAN_FORMAT)
    scene = r.req("scene").string()
    status = PlanStatus(r.req("status").string(choices=tuple(s.value for s in PlanStatus)))
    names = r.req("joint_names").names()
    segments_r = r.req("segments")
    segments = tuple(_segment(s, len(names)) for s in segments_r.items())
    if status is PlanStatus.SOLVED and not segments:
        segments_r.fail("a solved plan has at least one segment", allowed="a non-empty list of segments")
    return _build(r, Plan, scene=scene, status=status, joint_names=names, segments=segments,
                  stats=r.get("stats", _stats, {}), reason=_reason(r, status is PlanStatus.INFEASIBLE))


def read_plan(path: str | Path) -> Plan:
    """Read and validate a plan file."""
    return parse_plan(_read_json(path), source=str(path))


def read_executed_plan(path: str | Path) -> Plan:
    """The plan of a plan file, or of a run report (`regrasp.run/1`): what it `executed`."""
    doc = _read_json(path)
    if isinstance(doc, Mapping) and doc.get("format") == RUN_FORMAT:
        executed = _Reader(doc, "", str(path)).req("executed").obj()
        return parse_plan(executed.value, source=f"{path} (executed)")
    return parse_plan(doc, source=str(path))


def parse_path(doc: Any, *, source: str | None = None) -> PathResult:
    """A `regrasp.path/1` document as a `PathResult`; `SceneError` names any bad field."""
    r = _Reader(doc, "", source).obj()
    r.req("format").format_tag(PATH_FORMAT)
    name = r.req("name").string()
    status = PathStatus(r.req("status").string(choices=tuple(s.value for s in PathStatus)))
    names = r.req("joint_names").names()
    path = r.req("path").waypoints(len(names), min_rows=1 if status is PathStatus.SOLVED else 0)
    invalid = status in (PathStatus.INVALID_START, PathStatus.INVALID_GOAL)
    return _build(r, PathResult, name=name, status=status, joint_names=names, path=path,
                  stats=r.get("stats", _stats, {}), reason=_reason(r, invalid))


def read_path(path: str | Path) -> PathResult:
    """Read and validate a path file."""
    return parse_path(_read_json(path), source=str(path))
