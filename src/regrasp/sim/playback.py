"""Kinematic replay of a plan in MuJoCo: where the object goes, and what it touches.

The object is one free body (its parts as geoms) whose pose is set at every waypoint —
`T_world_object = FK_ee(q) · T_ee_grasp · inverse(grasp)` while `holding`
(`regrasp.foliation.constraints.object_pose`), the segment's `object_pose` otherwise —
followed by `mj_forward`, which runs MuJoCo's collision detection against the static
table and obstacles. No dynamics: this checks the plan's geometry with an independent
collision engine (MuJoCo collides meshes by their convex hulls, so a concave mesh
obstacle is over-approximated).

Contacts of the object with the table are expected while it rests or slides, and at
the first waypoint of `lift` / the last of `place` (≤ `lift_place_depth_m` of
penetration); elsewhere any table contact deeper than `depth_tol_m` is reported.
Object–obstacle contacts deeper than `depth_tol_m` are reported everywhere.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import InvalidArgumentError
from ..geometry import Transform
from ..specs import SceneSpec
from ..trajectory import Plan
from . import _mjcf


@dataclass(frozen=True, kw_only=True)
class ReplayContact:
    """One contact: where in the plan (segment, waypoint after densifying), with what, how deep."""

    segment: int
    waypoint: int
    action: str
    other: str
    """The obstacle's name, or "table"."""
    part: int
    depth_m: float
    position: tuple[float, float, float]


@dataclass(frozen=True, kw_only=True, eq=False)
class SegmentReplay:
    """One segment's replay: waypoints with an obstacle (or forbidden table) contact, deepest one."""

    index: int
    action: str
    holding: bool
    waypoints: int
    obstacle_contacts: int
    table_contacts: int
    max_depth_m: float
    object_poses: np.ndarray = field(repr=False)
    """(waypoints, 4, 4) world poses of the object."""


@dataclass(frozen=True, kw_only=True, eq=False)
class ReplayReport:
    segments: tuple[SegmentReplay, ...]
    first_contact: ReplayContact | None
    contacts: tuple[ReplayContact, ...] = field(repr=False)
    """Every reported contact, the deepest per (waypoint, other) pair."""

    @property
    def obstacle_contacts(self) -> int:
        """Waypoints, over the whole plan, at which the object touches an obstacle."""
        return sum(s.obstacle_contacts for s in self.segments)

    @property
    def table_contacts(self) -> int:
        return sum(s.table_contacts for s in self.segments)

    @property
    def collision_free(self) -> bool:
        return self.first_contact is None

    @property
    def final_object_pose(self) -> Transform | None:
        return self.segments[-1].object_poses[-1] if self.segments else None


def build_scene_model(spec: SceneSpec):
    """(MjModel, obstacle names by geom id) with the object free, table and obstacles static."""
    import mujoco  # noqa: PLC0415

    meshes: list[str] = []
    start = np.eye(4) if spec.object.start is None else spec.object.start
    obj = _mjcf.object_body(spec.object.parts, start, spec.object.friction, meshes)
    obstacles, names = _mjcf.obstacle_geoms(spec.obstacles, meshes)
    xml = _mjcf.document(_mjcf.table_geom(spec.table, spec.object.friction) + obstacles + obj, mesh_assets=meshes)
    model = mujoco.MjModel.from_xml_string(xml)
    by_geom = {mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, _mjcf.TABLE_GEOM): "table"}
    for i, name in enumerate(names):
        by_geom[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"obstacle{i}")] = name
    return model, by_geom


def replay(spec: SceneSpec, plan: Plan, *, max_step: float | None = None, depth_tol_m: float = 1e-4,
           lift_place_depth_m: float = 3e-3) -> ReplayReport:
    """Replay `plan` kinematically in MuJoCo and report the object's contacts.

    `max_step` (rad or m) densifies each path by joint-space interpolation before
    replaying (default: the plan's own waypoints, which FORMATS keeps ≤ 0.05 apart).
    """
    import mujoco  # noqa: PLC0415

    from ..foliation.constraints import object_pose  # noqa: PLC0415
    from ..kinematics import densify  # noqa: PLC0415
    from ..robots import load_robot  # noqa: PLC0415

    robot = load_robot(spec.robot)
    if tuple(plan.joint_names) != tuple(robot.planning_joints):
        raise InvalidArgumentError("plan.joint_names", "must equal the scene's planning joints, in order",
                                   value=plan.joint_names)
    pdata = robot.model.createData()
    model, others = build_scene_model(spec)
    data = mujoco.MjData(model)
    obj = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, _mjcf.OBJECT_BODY)
    part_of = {int(g): int(g) - int(model.body_geomadr[obj]) for g in range(model.ngeom)
               if model.geom_bodyid[g] == obj}
    quat = np.zeros(4)
    segments, contacts = [], []
    for si, seg in enumerate(plan.segments):
        path = seg.path if max_step is None else densify(seg.path, max_step)
        table_expected = (not seg.holding) or seg.action == "slide"
        poses = np.empty((len(path), 4, 4))
        obstacle_wps = table_wps = 0
        max_depth = 0.0
        for wi, q in enumerate(path):
            T = object_pose(robot, pdata, q, seg.grasp) if seg.holding else np.asarray(seg.object_pose)
            poses[wi] = T
            data.qpos[:3] = T[:3, 3]
            mujoco.mju_mat2Quat(quat, np.ascontiguousarray(T[:3, :3]).reshape(9))
            data.qpos[3:7] = quat
            mujoco.mj_forward(model, data)
            end_of_support = ((seg.action == "lift" and wi == 0) or (seg.action == "place" and wi == len(path) - 1))
            deepest: dict[str, tuple[float, int, np.ndarray]] = {}
            for ci in range(data.ncon):
                c = data.contact[ci]
                g1, g2 = int(c.geom1), int(c.geom2)
                if g1 in part_of and g2 in others:
                    part, other = part_of[g1], others[g2]
                elif g2 in part_of and g1 in others:
                    part, other = part_of[g2], others[g1]
                else:
                    continue
                depth = -float(c.dist)
                if other == "table":
                    if table_expected:
                        continue
                    if end_of_support and depth <= lift_place_depth_m:
                        continue
                if depth <= depth_tol_m:
                    continue
                if other not in deepest or depth > deepest[other][0]:
                    deepest[other] = (depth, part, np.array(c.pos))
            for other, (depth, part, pos) in deepest.items():
                contacts.append(ReplayContact(segment=si, waypoint=wi, action=seg.action, other=other, part=part,
                                              depth_m=depth, position=tuple(float(v) for v in pos)))
                max_depth = max(max_depth, depth)
            obstacle_wps += any(o != "table" for o in deepest)
            table_wps += "table" in deepest
        poses.setflags(write=False)
        segments.append(SegmentReplay(index=si, action=seg.action, holding=seg.holding, waypoints=len(path),
                                      obstacle_contacts=obstacle_wps, table_contacts=table_wps,
                                      max_depth_m=max_depth, object_poses=poses))
    return ReplayReport(segments=tuple(segments), first_contact=contacts[0] if contacts else None,
                        contacts=tuple(contacts))
