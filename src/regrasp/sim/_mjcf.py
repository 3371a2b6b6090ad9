"""MJCF text for regrasp scenes: the object's parts, the table, obstacles, a parallel-jaw gripper.

Everything is written as an XML string (the most stable MuJoCo interface across
versions) and compiled with `mujoco.MjModel.from_xml_string`. Mesh shapes are
inlined as vertex/face lists read through `regrasp.collision.shape_arrays`, so no
asset files are needed; MuJoCo collides meshes by their convex hull.

Collision bits: object geoms contype 1 / conaffinity 3, table and obstacles 1 / 1,
finger contact geoms 2 / 0 (or 0 / 0 while disabled), so the fingers touch only the object (never the table,
the obstacles or each other) and the object touches everything.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..collision import shape_arrays
from ..geometry import Transform
from ..grasps import GRAVITY_M_S2
from ..specs import Box, Cylinder, Mesh, TriangleMesh, Obstacle, Part, Shape, Sphere, TableSpec

OBJECT_BODY = "object"
TABLE_GEOM = "table"
PALM_BODY = "palm"
FINGER_JOINTS = ("finger_pos", "finger_neg")
PAD_GEOMS = ("pad_pos", "pad_neg")
"""The soft-finger contact spheres."""
PAD_BOX_GEOMS = ("pad_box_pos", "pad_box_neg")
"""The flat pad boxes."""
OBJECT_GROUP = 0
"""Geom group of the object's parts (ray casts select it)."""
FINGER_GROUP = 1
SCENERY_GROUP = 2


def _f(values: Sequence[float]) -> str:
    return " ".join(f"{float(v):.10g}" for v in values)


def _quat_wxyz(rot: np.ndarray) -> np.ndarray:
    import mujoco  # noqa: PLC0415

    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(rot, dtype=float).reshape(9))
    return q


def pose_attrs(T: Transform) -> str:
    """`pos="..." quat="..."` of a 4x4 transform (MuJoCo quaternions are w, x, y, z)."""
    return f'pos="{_f(T[:3, 3])}" quat="{_f(_quat_wxyz(T[:3, :3]))}"'


def shape_geom(shape: Shape, name: str, mesh_assets: list[str]) -> str:
    """The `type`/`size` (or `mesh`) attributes of a geom for a spec shape."""
    if isinstance(shape, Box):
        return f'type="box" size="{_f(0.5 * np.asarray(shape.size))}"'
    if isinstance(shape, Cylinder):
        return f'type="cylinder" size="{_f((shape.radius, 0.5 * shape.length))}"'
    if isinstance(shape, Sphere):
        return f'type="sphere" size="{_f((shape.radius,))}"'
    if isinstance(shape, (Mesh, TriangleMesh)):
        _, vertices, faces = shape_arrays(shape)
        mesh = f"{name}_mesh"
        mesh_assets.append(f'<mesh name="{mesh}" vertex="{_f(np.asarray(vertices).ravel())}" '
                           f'face="{" ".join(str(int(i)) for i in np.asarray(faces).ravel())}"/>')
        return f'type="mesh" mesh="{mesh}"'
    raise TypeError(f"unknown shape {shape!r}")


def object_body(parts: Sequence[Part], T_world_object: Transform, friction: float, mesh_assets: list[str],
                *, condim: int = 3) -> str:
    """A free body whose geoms are the parts; each part's mass is its geom's mass, so
    MuJoCo's body mass, centre of mass and inertia follow from the parts."""
    geoms = []
    for i, part in enumerate(parts):
        geoms.append(f'<geom name="part{i}" {shape_geom(part.shape, f"part{i}", mesh_assets)} '
                     f'{pose_attrs(part.pose)} mass="{max(float(part.mass), 1e-9):.10g}" '
                     f'friction="{friction:.6g} 0 0" condim="{condim}" contype="1" conaffinity="3" group="{OBJECT_GROUP}" '
                     'rgba="0.8 0.5 0.2 1"/>')
    return (f'<body name="{OBJECT_BODY}" {pose_attrs(T_world_object)}><freejoint name="object_free"/>'
            + "".join(geoms) + "</body>")


def table_geom(table: TableSpec, friction: float) -> str:
    return (f'<geom name="{TABLE_GEOM}" type="box" size="{_f(0.5 * np.asarray(table.size))}" '
            f'{pose_attrs(table.pose)} friction="{friction:.6g} 0 0" contype="1" conaffinity="1" group="{SCENERY_GROUP}" '
            'rgba="0.6 0.6 0.6 1"/>')


def obstacle_geoms(obstacles: Sequence[Obstacle], mesh_assets: list[str]) -> tuple[str, list[str]]:
    xml, names = [], []
    for i, ob in enumerate(obstacles):
        name = f"obstacle{i}"
        names.append(ob.name)
        xml.append(f'<geom name="{name}" {shape_geom(ob.shape, name, mesh_assets)} {pose_attrs(ob.pose)} '
                   f'contype="1" conaffinity="1" group="{SCENERY_GROUP}" rgba="0.3 0.4 0.8 1"/>')
    return "".join(xml), names


def gripper_body(T_world_grasp: Transform, *, friction: float, torsional: float, half_opening: float,
                 pad_size: tuple[float, float, float], pad_center_x: float, pad_radius: float, finger_mass: float,
                 finger_damping: float, force: float, solref: tuple[float, float],
                 solimp: tuple[float, ...],
                 sphere_points: tuple[tuple[float, float] | None, tuple[float, float] | None] | None = None
                 ) -> tuple[str, str]:
    """(body xml, actuator xml) of a fixed palm at the grasp frame with two slide-jointed fingers.

    Each finger's joint measures its travel inward from fully open (0) to the centre
    (`half_opening`), along the grasp frame's ∓y; the finger body's frame has its origin
    on the pad face. A finger carries two contact geoms, of which the stability test
    enables one at a time: the flat pad box (`pad_size` = length along x, thickness,
    height along z, centred at `pad_center_x`; sliding friction only), which squeezes
    the object square while it rests on the table, and a soft-finger sphere of
    `pad_radius` (condim 4, torsional coefficient `torsional`; its apex on the pad
    face), which carries the lifted object. With `sphere_points` None the boxes touch
    and the spheres do not; otherwise the boxes do not and each finger's sphere sits at
    its (x, z) on the pad face (None: that finger touches nothing).
    """
    px, py, pz = pad_size
    fingers = []
    box_bits = 'contype="2"' if sphere_points is None else 'contype="0"'
    sides = ((FINGER_JOINTS[0], PAD_GEOMS[0], PAD_BOX_GEOMS[0], 1.0),
             (FINGER_JOINTS[1], PAD_GEOMS[1], PAD_BOX_GEOMS[1], -1.0))
    for k, (name, pad, box, side) in enumerate(sides):
        point = None if sphere_points is None else sphere_points[k]
        sphere_bits = 'contype="2"' if point is not None else 'contype="0"'
        sx, sz = point if point is not None else (0.0, 0.0)
        fingers.append(
            f'<body name="{name}_link" pos="0 {side * half_opening:.10g} 0">'
            f'<joint name="{name}" type="slide" axis="0 {-side:g} 0" range="0 {half_opening:.10g}" limited="true" '
            f'damping="{finger_damping:.6g}" armature="0.01"/>'
            f'<geom name="{box}" type="box" size="{_f((px / 2, py / 2, pz / 2))}" '
            f'pos="{pad_center_x:.10g} {side * py / 2:.10g} 0" mass="{finger_mass:.6g}" '
            f'friction="{friction:.6g} 0 0" condim="3" priority="1" {box_bits} conaffinity="0" group="{FINGER_GROUP}" '
            f'solref="{_f(solref)}" solimp="{_f(solimp)}" rgba="0.2 0.2 0.2 0.5"/>'
            f'<geom name="{pad}" type="sphere" size="{pad_radius:.10g}" pos="{sx:.10g} {side * pad_radius:.10g} {sz:.10g}" '
            f'mass="0" friction="{friction:.6g} {torsional:.6g} 0" condim="4" priority="1" {sphere_bits} conaffinity="0" '
            f'group="{FINGER_GROUP}" solref="{_f(solref)}" solimp="{_f(solimp)}" rgba="0.1 0.8 0.1 1"/>'
            "</body>")
    body = f'<body name="{PALM_BODY}" {pose_attrs(T_world_grasp)}>' + "".join(fingers) + "</body>"
    actuators = "".join(
        f'<motor name="{j}_motor" joint="{j}" gear="1" ctrllimited="true" ctrlrange="{-force:.6g} {force:.6g}"/>'
        for j in FINGER_JOINTS)
    return body, actuators


def document(worldbody: str, *, mesh_assets: Sequence[str] = (), actuators: str = "", timestep: float = 0.002,
             noslip_iterations: int = 30, extra_option: str = "") -> str:
    """The whole MJCF document. Elliptic friction cones, impratio 10 and MuJoCo's no-slip
    post-solver (`noslip_iterations`) make static friction — sliding and torsional — hold
    without the slow creep of plain soft constraints: a torque below the limit then
    turns the object by ~1e-4 rad instead of swinging it elastically."""
    assets = f"<asset>{''.join(mesh_assets)}</asset>" if mesh_assets else ""
    act = f"<actuator>{actuators}</actuator>" if actuators else ""
    return (f'<mujoco model="regrasp"><compiler angle="radian" inertiafromgeom="true"/>'
            f'<option timestep="{timestep:.6g}" gravity="0 0 {-GRAVITY_M_S2:.6g}" integrator="implicitfast" cone="elliptic" '
            f'impratio="10" noslip_iterations="{noslip_iterations}" {extra_option}/>'
            f"{assets}<worldbody>{worldbody}</worldbody>{act}</mujoco>")
