"""Built-in and user robot models: Pinocchio kinematics plus Coal collision geometry.

A `RobotModel` is immutable once built. It holds a Pinocchio model reduced to the
planning joints and the gripper's finger joints (everything else locked), the collision
geometry of every link, and the facts a planner needs that a URDF does not say: the
planning-joint order and bounds, the default configuration, the grasp frame, how the
gripper opens, and which link pairs can really collide.

Planning vectors (`q`) are over `planning_joints` only, one value per joint (angles for
continuous joints, bounded to ±π). Pinocchio's own configuration (`cos, sin` for
continuous joints, plus the finger joints) is derived with `RobotModel.configuration`.
"""

from __future__ import annotations

import functools
import json
import logging
import math
import threading
import warnings
import xml.etree.ElementTree as ET
from collections import OrderedDict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from .errors import InvalidArgumentError, RobotModelError
from .geometry import Transform, real_array, rpy_to_matrix
from .specs import RobotSpec
from .urdf_check import UrdfFacts, read_urdf

log = logging.getLogger(__name__)

FETCH_PLANNING_JOINTS = (
    "torso_lift_joint", "shoulder_pan_joint", "shoulder_lift_joint", "upperarm_roll_joint",
    "elbow_flex_joint", "forearm_roll_joint", "wrist_flex_joint", "wrist_roll_joint",
)
FETCH_TUCK = (0.3, 1.32, 1.40, -0.2, 1.72, 0.0, 1.66, 0.0)
FETCH_FINGER_TRAVEL_M = 0.05  # each finger, from nearly closed to fully open
PANDA_PLANNING_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
PANDA_READY = (0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785)

_CONTINUOUS_TYPES = {"JointModelRUBX", "JointModelRUBY", "JointModelRUBZ", "JointModelRevoluteUnboundedUnaligned"}


@dataclass(frozen=True, kw_only=True)
class Gripper:
    """A parallel gripper driven by prismatic finger joints.

    `closed_gap_m` is the distance between the pads with every finger joint at 0
    (negative when the pads interpenetrate); each finger moves `max_travel_m` outward.
    """

    joint_names: tuple[str, ...]
    closed_gap_m: float
    max_travel_m: float
    finger_links: tuple[str, ...]

    @property
    def max_opening_m(self) -> float:
        """Largest distance between the pads (m)."""
        return self.closed_gap_m + len(self.joint_names) * self.max_travel_m

    def joint_value(self, opening_m: float) -> float:
        """Finger-joint value that puts the pads `opening_m` apart (clipped to the travel)."""
        if not math.isfinite(opening_m):
            raise InvalidArgumentError("opening_m", "must be finite", value=opening_m)
        travel = (opening_m - self.closed_gap_m) / max(len(self.joint_names), 1)
        return float(min(max(travel, 0.0), self.max_travel_m))


@dataclass(frozen=True, kw_only=True, eq=False)
class RobotModel:
    """An immutable robot: kinematics, collision geometry and planning conventions."""

    name: str
    model: pin.Model
    collision_model: pin.GeometryModel
    planning_joints: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    continuous: np.ndarray
    q_default: np.ndarray
    end_effector: str
    T_ee_grasp: Transform
    gripper: Gripper | None
    self_collision_pairs: tuple[tuple[int, int], ...]
    separated_pairs: tuple[tuple[int, int], ...] = ()
    camera_frame: str | None = None
    urdf_xml: str = field(default="", repr=False)
    package_dirs: tuple[str, ...] = ()

    @property
    def nq(self) -> int:
        """Number of planning joints."""
        return len(self.planning_joints)

    @property
    def ee_frame_id(self) -> int:
        return self.model.getFrameId(self.end_effector)

    def joint_ids(self) -> list[int]:
        """Pinocchio joint id of each planning joint, in planning order."""
        return [self.model.getJointId(n) for n in self.planning_joints]

    def gripper_joint_ids(self) -> list[int]:
        return [] if self.gripper is None else [self.model.getJointId(n) for n in self.gripper.joint_names]

    @functools.cached_property
    def _q_layout(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Index maps from planning values into Pinocchio's q (built once: the IK hot path)."""
        single_src, single_dst, double_src, double_dst = [], [], [], []
        for i, jid in enumerate(self.joint_ids()):
            joint = self.model.joints[jid]
            if joint.nq == 2:
                double_src.append(i)
                double_dst.append(joint.idx_q)
            else:
                single_src.append(i)
                single_dst.append(joint.idx_q)
        grip = [self.model.joints[j].idx_q for j in self.gripper_joint_ids()]
        as_int = lambda v: np.asarray(v, dtype=np.int64)  # noqa: E731
        return as_int(single_src), as_int(single_dst), as_int(double_src), as_int(double_dst), as_int(grip)

    def configuration(self, q: np.ndarray, opening_m: float | None = None) -> np.ndarray:
        """Pinocchio configuration of a planning vector and a gripper opening (m).

        `opening_m=None` means fully open.
        """
        q = np.asarray(q, dtype=float)
        single_src, single_dst, double_src, double_dst, grip = self._q_layout
        out = pin.neutral(self.model)
        out[single_dst] = q[single_src]
        angles = q[double_src]
        out[double_dst] = np.cos(angles)
        out[double_dst + 1] = np.sin(angles)
        if self.gripper is not None and len(grip):
            opening = self.gripper.max_opening_m if opening_m is None else opening_m
            out[grip] = self.gripper.joint_value(opening)
        return out

    def check_vector(self, q: Sequence[float], name: str = "q", *, limits: bool = True,
                     slack: float = 1e-5) -> np.ndarray:
        """A planning vector as float64, after checking its dtype (real), length, finiteness and limits."""
        arr = real_array(q, name)
        if arr.shape != (self.nq,):
            raise InvalidArgumentError(name, f"expected {self.nq} values over {list(self.planning_joints)}",
                                       value=list(np.ravel(arr))[:12])
        if not np.all(np.isfinite(arr)):
            raise InvalidArgumentError(name, "contains NaN or infinity", value=arr.tolist())
        if limits:
            bad = np.flatnonzero((arr < self.lower - slack) | (arr > self.upper + slack))
            if bad.size:
                i = int(bad[0])
                raise InvalidArgumentError(
                    name, f"joint {self.planning_joints[i]} = {arr[i]:.6g} is outside its limits "
                    f"[{self.lower[i]:.6g}, {self.upper[i]:.6g}]", value=float(arr[i]))
        return arr

    def vector_from(self, values: Mapping[str, float] | Sequence[float], name: str = "q") -> np.ndarray:
        """A planning vector from a joint map (missing joints take `q_default`) or a full vector."""
        if isinstance(values, Mapping):
            unknown = sorted(set(values) - set(self.planning_joints))
            if unknown:
                raise InvalidArgumentError(name, f"unknown joint(s) {unknown}; planning joints are "
                                           f"{list(self.planning_joints)}")
            arr = self.q_default.copy()
            for i, joint in enumerate(self.planning_joints):
                if joint in values:
                    arr[i] = float(values[joint])
            return self.check_vector(arr, name, limits=False)
        return self.check_vector(values, name, limits=False)

    def geometry_link(self, geom_index: int) -> str:
        """The link (frame) name a collision geometry belongs to."""
        obj = self.collision_model.geometryObjects[geom_index]
        return self.model.frames[obj.parentFrame].name


# --------------------------------------------------------------------------- builders

def _rtb_fetch_dir() -> Path:
    try:
        import rtbdata  # noqa: PLC0415 - optional until a Fetch is asked for
    except ImportError as exc:  # pragma: no cover - a declared dependency
        raise RobotModelError("the Fetch model needs the package rtb-data==1.1.0 (pip install rtb-data==1.1.0)") from exc
    root = Path(rtbdata.__file__).resolve().parent / "xacro"
    if not (root / "fetch_description" / "robots" / "fetch.urdf").is_file():
        raise RobotModelError(f"rtb-data has no fetch_description/robots/fetch.urdf under {root}")
    return root


def fetch_urdf_xml() -> tuple[str, Path]:
    """The Fetch URDF used by regrasp, and its package directory.

    rtb-data's `fetch.urdf` has fixed, nearly closed fingers and no head. We make the
    finger joints prismatic (0 to 5 cm each, as on the real robot, so the gripper can be
    modelled open) and join the head links of the same package's `fetch_camera.urdf`, so
    the arm cannot pass through the head and the camera sits where the Fetch's does.
    """
    root = _rtb_fetch_dir()
    robots = root / "fetch_description" / "robots"
    arm = ET.parse(robots / "fetch.urdf").getroot()
    camera = ET.parse(robots / "fetch_camera.urdf").getroot()
    have_links = {e.get("name") for e in arm.findall("link")}
    head_links = [e for e in camera.findall("link") if e.get("name") not in have_links]
    head_link_names = {e.get("name") for e in head_links}
    head_joints = [e for e in camera.findall("joint") if e.find("child").get("link") in head_link_names]
    for element in head_links + head_joints:
        arm.append(element)
    for joint in arm.findall("joint"):
        if joint.get("name") in ("l_gripper_finger_joint", "r_gripper_finger_joint"):
            joint.set("type", "prismatic")
            limit = joint.find("limit")
            if limit is None:
                limit = ET.SubElement(joint, "limit")
            limit.attrib.update({"lower": "0", "upper": str(FETCH_FINGER_TRAVEL_M), "effort": "60", "velocity": "0.05"})
    return ET.tostring(arm, encoding="unicode"), root


def _panda_paths() -> tuple[Path, Path, Path]:
    import pinocchio  # noqa: PLC0415

    prefix = Path(pinocchio.__file__).resolve()
    for parent in prefix.parents:
        candidate = parent / "share" / "example-robot-data" / "robots" / "panda_description"
        if candidate.is_dir():
            return candidate / "urdf" / "panda.urdf", candidate / "srdf" / "panda.srdf", parent / "share"
    raise RobotModelError("example-robot-data's panda_description was not found (pip install example-robot-data)")


def _build_full(urdf_xml: str, package_dirs: Sequence[str]) -> tuple[pin.Model, pin.GeometryModel]:
    """Pinocchio's model and collision geometry of a URDF that `read_urdf` accepted.

    A warning while parsing is an error, and so is a collision element Pinocchio dropped
    or a geometry it built unusable: each names the link."""
    facts = read_urdf(urdf_xml)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            model = pin.buildModelFromXML(urdf_xml)
            geom = pin.buildGeomFromUrdfString(model, urdf_xml, pin.GeometryType.COLLISION,
                                               package_dirs=list(package_dirs))
    except (RuntimeError, ValueError, Warning) as exc:
        raise RobotModelError(f"Pinocchio could not build the robot: {exc}") from exc
    built: dict[str, int] = {}
    for obj in geom.geometryObjects:
        link = model.frames[obj.parentFrame].name
        built[link] = built.get(link, 0) + 1
        problem = _geometry_problem(obj.geometry)
        if problem:
            raise RobotModelError(f"link {link!r} collision geometry {obj.name!r} {problem}")
    for link, expected in facts.collisions_per_link.items():
        if built.get(link, 0) != expected:
            raise RobotModelError(f"link {link!r}: the URDF gives {expected} collision element(s), Pinocchio built "
                                  f"{built.get(link, 0)} (a geometry it could not load was dropped)")
    return model, geom


def _geometry_problem(geometry: object) -> str | None:
    """Why a Coal geometry cannot be a collision shape (a cheap check; meshes are checked
    in full when the collision world is built), or None."""
    import coal  # noqa: PLC0415

    if isinstance(geometry, coal.Box):
        sizes = 2.0 * np.asarray(geometry.halfSide)
    elif isinstance(geometry, coal.Cylinder):
        sizes = np.array([geometry.radius, 2.0 * geometry.halfLength])
    elif isinstance(geometry, coal.Sphere):
        sizes = np.array([geometry.radius])
    elif isinstance(geometry, coal.BVHModelBase):
        vertices = np.asarray(geometry.vertices(), dtype=float).reshape(-1, 3)
        if geometry.num_tris < 1 or len(vertices) < 3:
            return f"is a degenerate mesh ({len(vertices)} vertices, {geometry.num_tris} triangles)"
        if not np.all(np.isfinite(vertices)):
            return "is a mesh with NaN or infinite coordinates"
        return None
    else:
        return f"is an unsupported shape {type(geometry).__name__} (boxes, cylinders, spheres or meshes)"
    if not np.all(np.isfinite(sizes) & (sizes > 0)):
        return f"has sizes {sizes.tolist()} (positive and finite required)"
    return None


def _bake_base(model: pin.Model, geom: pin.GeometryModel, base: Transform) -> None:
    """Put the robot base at `base` in the world by moving everything attached to the universe."""
    if np.allclose(base, np.eye(4)):
        return
    b = pin.SE3(base[:3, :3].copy(), base[:3, 3].copy())
    for jid in range(1, model.njoints):
        if model.parents[jid] == 0:
            model.jointPlacements[jid] = b * model.jointPlacements[jid]
    for frame in model.frames:
        if frame.parentJoint == 0:
            frame.placement = b * frame.placement
    for obj in geom.geometryObjects:
        if obj.parentJoint == 0:
            obj.placement = b * obj.placement


def _srdf_disabled(srdf: Path | None) -> set[frozenset[str]]:
    if srdf is None:
        return set()
    try:
        root = ET.parse(srdf).getroot()
    except (OSError, ET.ParseError) as exc:
        raise RobotModelError(f"cannot read SRDF {srdf}: {exc}") from exc
    return {frozenset((e.get("link1"), e.get("link2"))) for e in root.iter("disable_collisions")}


def _body_adjacent(model: pin.Model, a: int, b: int) -> bool:
    return a == b or model.parents[a] == b or model.parents[b] == a


def _chain_between(model: pin.Model, a: int, b: int) -> tuple[list[int], list[int]]:
    """Joints on the path from body `a` up to the common ancestor, and from `b` up to it."""
    def up(j: int) -> list[int]:
        out = []
        while j > 0:
            out.append(j)
            j = model.parents[j]
        return out
    ua, ub = up(a), up(b)
    common = set(ua) & set(ub)
    return [j for j in ua if j not in common], [j for j in ub if j not in common]


def _joint_range(model: pin.Model, jid: int) -> tuple[float, float]:
    joint = model.joints[jid]
    if joint.shortname() in _CONTINUOUS_TYPES:
        return -math.pi, math.pi
    return float(model.lowerPositionLimit[joint.idx_q]), float(model.upperPositionLimit[joint.idx_q])


def _extent_from(model: pin.Model, geom: pin.GeometryModel, gi: int, jid: int) -> float:
    """Upper bound of the distance from joint `jid`'s origin to any point of geometry `gi`
    (which rides on `jid` or a descendant): link offsets along the chain plus the shape's size."""
    obj = geom.geometryObjects[gi]
    g = obj.geometry
    g.computeLocalAABB()
    box = g.aabb_local
    half = 0.5 * (np.asarray(box.max_) - np.asarray(box.min_))
    centre = 0.5 * (np.asarray(box.max_) + np.asarray(box.min_))
    total = float(np.linalg.norm(obj.placement.translation + obj.placement.rotation @ centre) + np.linalg.norm(half))
    j = obj.parentJoint
    while j != jid and j > 0:
        total += float(np.linalg.norm(model.jointPlacements[j].translation))
        lo, hi = _joint_range(model, j)
        if model.joints[j].shortname().startswith("JointModelP"):
            total += max(abs(lo), abs(hi))
        j = model.parents[j]
    return total


def provably_separated(model: pin.Model, geom: pin.GeometryModel, i: int, j: int, *, max_joints: int = 2,
                       min_cell: float = 2e-3, budget: int = 20000) -> bool:
    """True when geometries `i` and `j` cannot touch anywhere within the joint limits.

    Only pairs whose relative pose depends on at most `max_joints` joints are tried. The
    joint box is searched branch-and-bound: a cell is clear when the exact Coal distance
    at its centre exceeds how far any point can move within the cell (each joint's
    half-width times the distance from that joint to the moving geometry, or the
    half-width itself for a prismatic joint). A cell that cannot be cleared down to
    `min_cell` (or a search over `budget` distance queries) keeps the pair.
    """
    import coal  # noqa: PLC0415

    gi, gj = geom.geometryObjects[i], geom.geometryObjects[j]
    side_i, side_j = _chain_between(model, gi.parentJoint, gj.parentJoint)
    joints = side_i + side_j
    if not joints or len(joints) > max_joints:
        return False
    lever = []
    for jid in joints:
        moving = i if jid in side_i else j
        prismatic = model.joints[jid].shortname().startswith("JointModelP")
        lever.append(1.0 if prismatic else _extent_from(model, geom, moving, jid))
    ranges = [_joint_range(model, jid) for jid in joints]
    data = model.createData()
    q = pin.neutral(model)
    request, result = coal.DistanceRequest(), coal.DistanceResult()

    def distance(values: Sequence[float]) -> float:
        for jid, v in zip(joints, values):
            joint = model.joints[jid]
            if joint.nq == 2:
                q[joint.idx_q], q[joint.idx_q + 1] = math.cos(v), math.sin(v)
            else:
                q[joint.idx_q] = v
        pin.forwardKinematics(model, data, q)
        Ti = data.oMi[gi.parentJoint] * gi.placement
        Tj = data.oMi[gj.parentJoint] * gj.placement
        result.clear()
        return coal.distance(gi.geometry, coal.Transform3s(Ti.rotation, Ti.translation),
                             gj.geometry, coal.Transform3s(Tj.rotation, Tj.translation), request, result)

    stack = [tuple((lo + hi) / 2 for lo, hi in ranges)], [tuple((hi - lo) / 2 for lo, hi in ranges)]
    cells = list(zip(*stack))
    queries = 0
    while cells:
        centre, half = cells.pop()
        queries += 1
        if queries > budget:
            return False
        d = distance(centre)
        motion = sum(l * h for l, h in zip(lever, half))
        if d > motion + 1e-6:
            continue
        if d <= 0.0 or max(half) < min_cell:
            return False
        k = int(np.argmax([l * h for l, h in zip(lever, half)]))
        for sign in (-1.0, 1.0):
            c = list(centre)
            h = list(half)
            h[k] /= 2.0
            c[k] += sign * h[k]
            cells.append((tuple(c), tuple(h)))
    return True


def self_collision_pairs(model: pin.Model, geom: pin.GeometryModel, q_defaults: Sequence[np.ndarray],
                         disabled_links: set[frozenset[str]], cache_key: str | None = None,
                         cache: SeparationCache | None = None,
                         ) -> tuple[tuple[tuple[int, int], ...], tuple[tuple[int, int], ...]]:
    """Geometry pairs that can really collide, in a deterministic order.

    Dropped: geometries on the same or adjacent bodies, pairs the SRDF disables, pairs
    already in contact at any of `q_defaults` (the default configuration with the
    gripper closed and open), and pairs `provably_separated` shows can never touch
    within the joint limits. Everything else is kept: no sampling, so no pair that can
    collide is ever lost to bad luck.

    Returns (pairs to check, pairs proven separated). The proof is the slow part (seconds
    for the Fetch); its result is cached by `cache_key` (a hash of the model) in `cache`
    (default `SEPARATION_CACHE`: this process, over the shipped `data/separated_pairs.json`).
    """
    n = len(geom.geometryObjects)
    links = [model.frames[o.parentFrame].name for o in geom.geometryObjects]
    candidates = []
    for i in range(n):
        for j in range(i + 1, n):
            gi, gj = geom.geometryObjects[i], geom.geometryObjects[j]
            if _body_adjacent(model, gi.parentJoint, gj.parentJoint):
                continue
            if frozenset((links[i], links[j])) in disabled_links:
                continue
            candidates.append((i, j))
    probe = pin.GeometryModel()
    for obj in geom.geometryObjects:
        probe.addGeometryObject(obj)
    for i, j in candidates:
        probe.addCollisionPair(pin.CollisionPair(i, j))
    data, gdata = model.createData(), pin.GeometryData(probe)
    touching: set[tuple[int, int]] = set()
    for q in q_defaults:
        pin.computeCollisions(model, data, probe, gdata, q, False)
        for k, pair in enumerate(probe.collisionPairs):
            if gdata.collisionResults[k].isCollision():
                touching.add((pair.first, pair.second))
    if touching:
        log.debug("self-collision filter drops pairs touching at the default configuration: %s",
                  sorted((links[i], links[j]) for i, j in touching))
    kept = [p for p in candidates if p not in touching]
    names = [o.name for o in geom.geometryObjects]
    cache = SEPARATION_CACHE if cache is None else cache
    cached = cache.get(cache_key) if cache_key else None
    if cached is not None:
        separated = {p for p in kept if frozenset((names[p[0]], names[p[1]])) in cached}
    else:
        separated = {p for p in kept if provably_separated(model, geom, *p)}
        if cache_key:
            cache.put(cache_key, [(names[i], names[j]) for i, j in sorted(separated)])
    if separated:
        log.debug("self-collision filter drops pairs that cannot touch within the limits: %s",
                  sorted((links[i], links[j]) for i, j in separated))
    return tuple(p for p in kept if p not in separated), tuple(sorted(separated))


SEPARATION_CACHE_FILE = Path(__file__).resolve().parent / "data" / "separated_pairs.json"


class SeparationCache:
    """Link pairs proven never to touch, by model hash (`separation_cache_key`).

    Starts from a file (the shipped proofs), read once on first use, and keeps what this
    process proves in memory (the file is never written). Entries are immutable frozensets
    of link-name pairs, so no caller can change what another reads; a lock guards the first
    read and every insertion, so robots may be built from several threads.
    """

    def __init__(self, file: Path | None = SEPARATION_CACHE_FILE) -> None:
        self.file = file
        self._entries: dict[str, frozenset[frozenset[str]]] | None = None
        self._lock = threading.Lock()

    def _loaded(self) -> dict[str, frozenset[frozenset[str]]]:
        with self._lock:
            if self._entries is None:
                self._entries = self._read()
            return self._entries

    def _read(self) -> dict[str, frozenset[frozenset[str]]]:
        if self.file is None:
            return {}
        try:
            doc = json.loads(self.file.read_text())
            return {str(k): frozenset(frozenset(pair) for pair in v) for k, v in dict(doc).items()}
        except (OSError, ValueError, TypeError) as exc:
            log.warning("ignoring the separation cache %s (%s): proofs are recomputed", self.file, exc)
            return {}

    def get(self, key: str) -> frozenset[frozenset[str]] | None:
        """The proven-separated pairs of the model hashed as `key`, or None when not yet proven."""
        return self._loaded().get(key)

    def put(self, key: str, pairs: Iterable[Sequence[str]]) -> None:
        """Remember, for this process, the separated link-name pairs of the model hashed as `key`."""
        entry = frozenset(frozenset(pair) for pair in pairs)
        entries = self._loaded()
        with self._lock:
            entries[key] = entry

    def __len__(self) -> int:
        return len(self._loaded())


SEPARATION_CACHE = SeparationCache()
"""The process-wide cache every built robot (`build_fetch`, `build_panda`, `build_custom`) consults;
pass another to `self_collision_pairs` to keep proofs apart."""


def separation_cache_key(urdf_xml: str, locked: Mapping[str, float], gripper_travel: float, srdf: Path | None) -> str:
    """Hash of everything the self-collision proof depends on."""
    import hashlib  # noqa: PLC0415

    h = hashlib.sha256()
    h.update(urdf_xml.encode())
    h.update(repr(sorted((k, round(float(v), 9)) for k, v in locked.items())).encode())
    h.update(repr(round(gripper_travel, 9)).encode())
    if srdf is not None:
        h.update(Path(srdf).read_bytes())
    return h.hexdigest()


def _assemble(name: str, urdf_xml: str, package_dirs: Sequence[str], *, base: Transform,
              planning_joints: Sequence[str], q_init: Mapping[str, float] | None, q_defaults: Mapping[str, float],
              locked: Mapping[str, float],
              end_effector: str, T_ee_grasp: Transform, finger_joints: Sequence[str],
              closed_gap_m: float | None, max_travel_m: float, srdf: Path | None,
              camera_frame: str | None) -> RobotModel:
    full, geom = _build_full(urdf_xml, package_dirs)
    names = list(full.names)
    for j in planning_joints:
        if j not in names:
            raise RobotModelError(f"planning joint {j!r} is not in the {name} model; joints: {names[1:]}")
    if not full.existFrame(end_effector):
        raise RobotModelError(f"end-effector frame {end_effector!r} is not in the {name} model")
    q_default = _ordered(planning_joints, q_init, q_defaults)
    keep = set(planning_joints) | set(finger_joints)
    lock_ids, q_ref = [], pin.neutral(full)
    for jid in range(1, full.njoints):
        jname = names[jid]
        joint = full.joints[jid]
        if jname in keep:
            continue
        lock_ids.append(jid)
        value = float(locked.get(jname, 0.0))
        if joint.nq == 2:
            q_ref[joint.idx_q], q_ref[joint.idx_q + 1] = math.cos(value), math.sin(value)
        elif joint.nq == 1:
            lo, hi = full.lowerPositionLimit[joint.idx_q], full.upperPositionLimit[joint.idx_q]
            q_ref[joint.idx_q] = min(max(value, lo), hi) if lo <= hi else value
    model, geom = pin.buildReducedModel(full, geom, lock_ids, q_ref)
    _bake_base(model, geom, base)

    lower, upper, continuous = [], [], []
    for jname in planning_joints:
        joint = model.joints[model.getJointId(jname)]
        if joint.nv != 1:
            raise RobotModelError(f"planning joint {jname!r} has {joint.nv} degrees of freedom; only 1-DoF joints are supported")
        if joint.shortname() in _CONTINUOUS_TYPES:
            lower.append(-math.pi), upper.append(math.pi), continuous.append(True)
        else:
            lower.append(float(model.lowerPositionLimit[joint.idx_q]))
            upper.append(float(model.upperPositionLimit[joint.idx_q]))
            continuous.append(False)
    lower_a, upper_a = np.array(lower), np.array(upper)
    q0 = np.asarray(q_default, dtype=float)
    if q0.shape != (len(planning_joints),):
        raise RobotModelError(f"default configuration has {q0.size} values for {len(planning_joints)} planning joints")

    gripper = None
    finger_links: list[str] = []
    if finger_joints:
        for jname in finger_joints:
            jid = model.getJointId(jname)
            finger_links += [f.name for f in model.frames if f.parentJoint == jid and f.type == pin.FrameType.BODY]
        gap = closed_gap_m if closed_gap_m is not None else 0.0
        gripper = Gripper(joint_names=tuple(finger_joints), closed_gap_m=gap, max_travel_m=max_travel_m,
                          finger_links=tuple(finger_links))

    robot = RobotModel(
        name=name, model=model, collision_model=geom, planning_joints=tuple(planning_joints),
        lower=lower_a, upper=upper_a, continuous=np.array(continuous), q_default=q0,
        end_effector=end_effector, T_ee_grasp=np.asarray(T_ee_grasp, dtype=float), gripper=gripper,
        self_collision_pairs=(), camera_frame=camera_frame, urdf_xml=urdf_xml, package_dirs=tuple(package_dirs),
    )
    defaults = [robot.configuration(q0, 0.0 if gripper else None)]
    if gripper is not None:
        defaults.append(robot.configuration(q0, None))
    key = separation_cache_key(urdf_xml, locked, max_travel_m, srdf)
    pairs, separated = self_collision_pairs(model, geom, defaults, _srdf_disabled(srdf), key)
    object.__setattr__(robot, "self_collision_pairs", pairs)
    object.__setattr__(robot, "separated_pairs", separated)
    for arr in (robot.lower, robot.upper, robot.continuous, robot.q_default, robot.T_ee_grasp):
        arr.setflags(write=False)
    return robot


def _ordered(planning: Sequence[str], q_init: Mapping[str, float] | None, defaults: Mapping[str, float]) -> list[float]:
    values = dict(defaults)
    if q_init:
        values.update(q_init)
    missing = [j for j in planning if j not in values]
    if missing:
        raise RobotModelError(f"no default value for planning joint(s) {missing}; give them in q_init")
    return [float(values[j]) for j in planning]


def build_fetch(spec: RobotSpec | None = None) -> RobotModel:
    """The Fetch of rtb-data 1.1.0: base joints fixed at 0, head joined, fingers modelled.

    Grasp frame = `gripper_link`: origin midway between the finger pads, x along the
    fingers, fingers closing along y. The pads open from -0.6 mm (joints at 0) to 9.94 cm.
    """
    spec = spec or RobotSpec(name="fetch")
    xml, root = fetch_urdf_xml()
    planning = spec.planning_joints or FETCH_PLANNING_JOINTS
    q_init = dict(spec.q_init or {})
    defaults = dict(zip(FETCH_PLANNING_JOINTS, FETCH_TUCK))
    locked = {"head_pan_joint": 0.0, "head_tilt_joint": 0.0, **{k: v for k, v in defaults.items() if k not in planning}}
    locked.update({k: v for k, v in q_init.items() if k not in planning})
    return _assemble(
        "fetch", xml, [str(root)], base=spec.base, planning_joints=planning,
        q_init=q_init, q_defaults=defaults, locked=locked,
        end_effector="gripper_link", T_ee_grasp=spec.grasp_frame if spec.grasp_frame is not None else np.eye(4),
        finger_joints=("l_gripper_finger_joint", "r_gripper_finger_joint"), closed_gap_m=-0.0006,
        max_travel_m=FETCH_FINGER_TRAVEL_M, srdf=spec.srdf, camera_frame="head_camera_link",
    )


def build_panda(spec: RobotSpec | None = None) -> RobotModel:
    """Franka Panda from example-robot-data; grasp frame on `panda_hand_tcp`, x along the fingers."""
    spec = spec or RobotSpec(name="panda")
    urdf, srdf, share = _panda_paths()
    planning = spec.planning_joints or PANDA_PLANNING_JOINTS
    q_init = dict(spec.q_init or {})
    defaults = dict(zip(PANDA_PLANNING_JOINTS, PANDA_READY))
    T = np.eye(4)
    T[:3, :3] = rpy_to_matrix((0.0, -math.pi / 2, 0.0))  # grasp x = tcp z (along the fingers)
    return _assemble(
        "panda", urdf.read_text(), [str(share)], base=spec.base, planning_joints=planning,
        q_init=q_init, q_defaults=defaults, locked={k: v for k, v in q_init.items() if k not in planning},
        end_effector=spec.end_effector or "panda_hand_tcp",
        T_ee_grasp=spec.grasp_frame if spec.grasp_frame is not None else T,
        finger_joints=("panda_finger_joint1", "panda_finger_joint2"), closed_gap_m=0.0, max_travel_m=0.04,
        srdf=spec.srdf or srdf, camera_frame=None,
    )


def build_custom(spec: RobotSpec) -> RobotModel:
    """A user's robot from `urdf` (+ optional `srdf`, `package_dirs`, `end_effector`)."""
    if spec.urdf is None:
        raise RobotModelError(f"robot {spec.name!r} is not built in (fetch, panda) and gives no urdf")
    try:
        xml = Path(spec.urdf).read_text(encoding="utf-8")
    except (OSError, UnicodeError) as exc:
        raise RobotModelError(f"cannot read URDF {spec.urdf}: {exc}") from exc
    full, _ = _build_full(xml, [str(p) for p in spec.package_dirs] or [str(Path(spec.urdf).parent)])
    movable = [n for n, j in zip(full.names[1:], full.joints[1:]) if j.nv == 1]
    fingers = tuple(n for n in movable if "finger" in n and full.joints[full.getJointId(n)].shortname().startswith("JointModelP"))
    planning = spec.planning_joints or tuple(n for n in movable if n not in fingers)
    unknown = [n for n in planning if n not in movable]
    if unknown:
        raise RobotModelError(f"planning joint(s) {unknown} are not one-degree-of-freedom joints of the URDF "
                              f"{spec.urdf}; its movable joints: {movable}")
    if not planning:
        raise RobotModelError(f"the URDF {spec.urdf} has no movable joint to plan for")
    if spec.end_effector is None:
        raise RobotModelError(f"robot {spec.name!r}: give end_effector (a frame name) for a URDF robot")
    q_defaults = {}
    for n in planning:
        j = full.joints[full.getJointId(n)]
        lo, hi = full.lowerPositionLimit[j.idx_q], full.upperPositionLimit[j.idx_q]
        q_defaults[n] = 0.0 if not (np.isfinite(lo) and np.isfinite(hi)) or lo <= 0.0 <= hi else 0.5 * (lo + hi)
    travel = 0.0
    if fingers:
        j = full.joints[full.getJointId(fingers[0])]
        travel = float(full.upperPositionLimit[j.idx_q])
    return _assemble(
        spec.name, xml, [str(p) for p in spec.package_dirs] or [str(Path(spec.urdf).parent)], base=spec.base,
        planning_joints=planning, q_init=spec.q_init, q_defaults=q_defaults,
        locked=dict(spec.q_init or {}), end_effector=spec.end_effector,
        T_ee_grasp=spec.grasp_frame if spec.grasp_frame is not None else np.eye(4),
        finger_joints=fingers, closed_gap_m=0.0, max_travel_m=travel, srdf=spec.srdf, camera_frame=None,
    )


BUILTIN_ROBOTS = {"fetch": build_fetch, "panda": build_panda}


@functools.lru_cache(maxsize=4)
def builtin_joint_facts(name: str) -> tuple[UrdfFacts, tuple[str, ...]]:
    """The URDF facts of a built-in robot and its default planning joints, without
    building it (the scene loader checks joint names with them)."""
    if name == "fetch":
        return read_urdf(fetch_urdf_xml()[0]), FETCH_PLANNING_JOINTS
    if name == "panda":
        return read_urdf(_panda_paths()[0].read_text()), PANDA_PLANNING_JOINTS
    raise RobotModelError(f"unknown robot {name!r}; built-in robots: {sorted(BUILTIN_ROBOTS)}, or give a urdf")


def load_robot(spec: RobotSpec) -> RobotModel:
    """The robot a scene or query asks for: a built-in by name, or a user URDF."""
    if spec.urdf is not None:
        return build_custom(spec)
    builder = BUILTIN_ROBOTS.get(spec.name)
    if builder is None:
        raise RobotModelError(f"unknown robot {spec.name!r}; built-in robots: {sorted(BUILTIN_ROBOTS)}, "
                              "or give a urdf")
    # A built-in robot is a function of its spec and never changes: scenes asking for the
    # same one share it, and with it the compiled worlds and IK built for it.
    key = _builtin_key(spec)
    with _BUILTIN_LOCK:
        robot = _BUILTIN_MODELS.get(key)
        if robot is not None:
            _BUILTIN_MODELS.move_to_end(key)
            return robot
    robot = builder(spec)
    with _BUILTIN_LOCK:
        _BUILTIN_MODELS[key] = robot
        while len(_BUILTIN_MODELS) > BUILTIN_MODELS_KEPT:
            _BUILTIN_MODELS.popitem(last=False)
    return robot


BUILTIN_MODELS_KEPT = 4
"""Built-in robot models `load_robot` keeps for reuse (least recently used dropped first)."""
_BUILTIN_MODELS: "OrderedDict[tuple, RobotModel]" = OrderedDict()
_BUILTIN_LOCK = threading.Lock()


def _builtin_key(spec: RobotSpec) -> tuple:
    """Every field of a built-in robot's spec, as exact values (poses as bytes)."""
    def pose(T: Transform | None) -> bytes | None:
        return None if T is None else np.ascontiguousarray(T, dtype=float).tobytes()

    q_init = None if spec.q_init is None else tuple(sorted((str(k), float(v)) for k, v in spec.q_init.items()))
    return (spec.name, pose(spec.base), None if spec.planning_joints is None else tuple(spec.planning_joints), q_init,
            spec.srdf, tuple(spec.package_dirs), spec.end_effector, pose(spec.grasp_frame))
