"""The whole Fetch in MuJoCo: arm, torso, fingers and pads, with the scene's table, obstacles and object.

Model. The robot is compiled by MuJoCo's own URDF importer from the same URDF and
collision meshes the planner uses (`regrasp.robots.fetch_urdf_xml`: rtb-data 1.1.0 with
the head joined and prismatic fingers, 0–5 cm each), then extended as MJCF text:

- the base and head joints are fixed (base at `robot.base`, head at 0), as in planning;
- the finger links' URDF inertias are degenerate (iyy = izz = 0); they get a small
  valid one (2e-5, 3e-5, 3e-5 kg·m²) so MuJoCo accepts them;
- every robot body has gravity compensation (`gravcomp`), as the Fetch's arm
  controller does; the held object's weight is not compensated;
- collision meshes collide by their convex hulls (MuJoCo); the robot never collides
  with itself (the plan guarantees that, and hulls would overlap where meshes do not).

Control. Each planning joint has a position servo and a velocity servo,
τ = kp·(q_d − q) + kv·(q̇_d − q̇) + b·q̇_d, clamped to the URDF effort; b is the URDF
joint damping (fed forward so a moving joint does not lag behind its command). The
gains follow from each joint's inertia at the start configuration, M_ii (from
`mj_fullM`, including what the joint carries): kp = M_ii·ω², kv = 2ζ·M_ii·ω with
ω = 2π·`ARM_BANDWIDTH_HZ` and ζ = 1, so every joint tracks with the same critically
damped 20 Hz response (benchmarks/README.md reports the tracking error this gives
along timed plans). Each finger is a slide joint pushed by a force-limited motor
(|force| ≤ `gripper.force`; the URDF's 60 N effort is replaced by it), the two coupled by
an equality constraint as the Fetch's linkage couples them, and damped at `FINGER_DAMPING` N·s/m so the pads meet the
object gently; squeezing, each pad presses the object with `gripper.force`.

Contacts. Collision bits keep the contacts physical and few: the object touches the
table, the obstacles, the robot's links (not the finger meshes) and the pads; the
robot's links touch the table and obstacles. Each finger touches the object only
through its pad (`pads.PadContact`): a soft-finger contact sphere whose apex lies on the
pad face at the centre of the contact patch, with torsional and rolling friction
derived from that patch (see `regrasp.sim.pads`).
"""

from __future__ import annotations

import math
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..errors import InvalidArgumentError
from ..geometry import Transform
from ..grasps import GRAVITY_M_S2
from ..specs import SceneSpec
from . import _mjcf

ARM_BANDWIDTH_HZ = 20.0
"""Closed-loop natural frequency of every arm and torso joint's servo."""
ARM_DAMPING_RATIO = 1.0
ARM_ARMATURE = 0.05
"""Reflected motor inertia (kg·m², kg for the torso) added to every planning joint: the
URDF gives none, and without it the wrist roll (0.0015 kg·m²) gets a 23 N·m/rad servo that
a slide's table friction bends by 40 mrad."""
FINGER_DAMPING = 200.0
"""N·s/m on each finger slide: closing speed ≲ force / damping (0.5 m/s at 100 N)."""
FINGER_ARMATURE = 0.01
TIMESTEP_S = 0.002
FINGER_JOINTS = ("r_gripper_finger_joint", "l_gripper_finger_joint")
"""+y finger first (the r finger sits on the grasp frame's +y side)."""
FINGER_LINKS = ("r_gripper_finger_link", "l_gripper_finger_link")
PAD_GEOMS = ("pad_r", "pad_l")
PAD_FACE_Y_M = (-0.0157, 0.0157)
"""Inner face of each finger in its link frame (from the collision meshes): the pads' faces."""
PAD_RADIUS_M = 0.012
"""Radius of each pad's contact sphere (its apex lies on the pad face)."""
PAD_SOLREF = (0.004, 1.0)
"""Pad contact time constant (s) and damping ratio: at 2 timesteps, the stiffest MuJoCo
allows. Softer pads let a held object creep: measured on direct-can's grasp while the arm
carries it, 3.7 mm per 15 s at 0.01 s, 0.9 mm at 0.004 s (the no-slip solver on in both)."""
GRIPPER_LINK = "gripper_link"
ROBOT_GROUP = 3
"""Geom group of the robot's links (the object is group 0, pads 1, scenery 2)."""
FIXED_JOINTS = ("base_joint1", "base_joint2", "head_pan_joint", "head_tilt_joint")
FINGER_INERTIA = ("2e-5", "3e-5", "3e-5")

# collision bits: a pair collides when (contype_a & conaffinity_b) or (contype_b & conaffinity_a)
SCENERY_BITS = (1, 0)
OBJECT_BITS = (2, 1 | 4 | 8)
PAD_BITS = (4, 0)
LINK_BITS = (8, 1)
FINGER_BITS = (16, 1)


@lru_cache(maxsize=1)
def _fetch_mjcf() -> tuple[str, tuple[tuple[str, bytes], ...]]:
    """The Fetch as MuJoCo compiles it from the URDF (MJCF text) and its mesh files."""
    import mujoco  # noqa: PLC0415

    from ..robots import fetch_urdf_xml  # noqa: PLC0415

    xml, root = fetch_urdf_xml()
    urdf = ET.fromstring(xml)
    for joint in urdf.findall("joint"):
        if joint.get("name") in FIXED_JOINTS:
            joint.set("type", "fixed")
    for link in urdf.findall("link"):
        if link.get("name") in FINGER_LINKS:
            inertia = link.find("inertial/inertia")
            inertia.attrib.update(dict(zip(("ixx", "iyy", "izz"), FINGER_INERTIA)))
    meshes: dict[str, bytes] = {}
    for mesh in urdf.iter("mesh"):
        path = root / mesh.get("filename").replace("package://", "")
        meshes[path.name] = path.read_bytes()
    ext = ET.SubElement(urdf, "mujoco")
    ET.SubElement(ext, "compiler", {"discardvisual": "true", "strippath": "true", "fusestatic": "false"})
    model = mujoco.MjModel.from_xml_string(ET.tostring(urdf, encoding="unicode"), assets=meshes)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "fetch.xml"
        mujoco.mj_saveLastXML(str(out), model)
        text = out.read_text()
    return text, tuple(sorted(meshes.items()))


@dataclass(frozen=True, kw_only=True)
class Gains:
    """Per-joint servo gains in planning order: kp (N·m/rad or N/m), kv (N·m·s/rad), b (URDF damping)."""

    kp: np.ndarray
    kv: np.ndarray
    damping: np.ndarray


@dataclass(frozen=True, kw_only=True, eq=False)
class FetchModel:
    """A compiled scene with the Fetch, and the ids a simulation needs.

    `arm_qpos` / `arm_dof` index the planning joints in `qpos` / `qvel`; actuators are the
    position servos (`arm_pos`), the velocity servos (`arm_vel`) and the two finger motors
    (`finger_act`, +y finger first); `velocity_gain` turns a desired joint velocity into
    the velocity servo's command (it folds in the damping feed-forward).
    """

    model: object
    joint_names: tuple[str, ...]
    arm_qpos: np.ndarray
    arm_dof: np.ndarray
    arm_pos: np.ndarray
    arm_vel: np.ndarray
    finger_qpos: np.ndarray
    finger_act: np.ndarray
    gains: Gains
    velocity_gain: np.ndarray
    object_body: int
    gripper_body: int
    finger_bodies: tuple[int, int]
    pads: tuple[int, int]
    table_geom: int
    obstacle_geoms: dict[int, str] = field(repr=False)
    force: float = 0.0


def _f(values) -> str:
    return " ".join(f"{float(v):.10g}" for v in values)


def _scene_xml(spec: SceneSpec, object_pose: Transform, meshes: list[str]) -> str:
    obj = _mjcf.object_body(spec.object.parts, object_pose, spec.object.friction, meshes)
    obstacles, _ = _mjcf.obstacle_geoms(spec.obstacles, meshes)
    return _mjcf.table_geom(spec.table, spec.object.friction) + obstacles + obj


def _pad_xml(k: int, friction: float) -> str:
    """Each finger's pad sphere, apex on the face at the pad centre (moved onto the patch at grasp time)."""
    from .hold import PAD_SOLIMP  # noqa: PLC0415

    inward = -1.0 if k == 0 else 1.0  # r finger (+y side) presses toward -y
    y = PAD_FACE_Y_M[k] - inward * PAD_RADIUS_M
    return (f'<geom name="{PAD_GEOMS[k]}" type="sphere" size="{PAD_RADIUS_M:.6g}" pos="0.001 {y:.10g} 0" mass="0" '
            f'friction="{friction:.6g} 0 0" condim="6" priority="1" group="{_mjcf.FINGER_GROUP}" '
            f'solref="{_f(PAD_SOLREF)}" solimp="{_f(PAD_SOLIMP)}" rgba="0.1 0.8 0.1 1"/>')


def build_fetch_model(spec: SceneSpec, *, q: np.ndarray, object_pose: Transform | None = None,
                      timestep: float = TIMESTEP_S) -> FetchModel:
    """The scene with the whole Fetch; gains are computed at the planning configuration `q`.

    Returns the compiled model; `q` (and open fingers) is where a simulation should start.
    """
    import mujoco  # noqa: PLC0415

    from ..robots import load_robot  # noqa: PLC0415

    if spec.robot.name != "fetch" or spec.robot.urdf is not None:
        raise InvalidArgumentError("robot.name", "the physics model is built for the built-in Fetch only",
                                   value=spec.robot.name)
    robot = load_robot(spec.robot)
    q = robot.check_vector(q, "q")
    text, mesh_files = _fetch_mjcf()
    doc = ET.fromstring(text)
    world = doc.find("worldbody")
    base = ET.Element("body", {"name": "robot_base"})
    base.attrib.update(_pose_dict(spec.robot.base))
    for child in list(world):
        world.remove(child)
        base.append(child)
    world.append(base)
    for body in base.iter("body"):
        body.set("gravcomp", "1")
    for joint in base.iter("joint"):
        if joint.get("name") in robot.planning_joints:
            joint.set("armature", f"{ARM_ARMATURE:g}")
    for geom in base.iter("geom"):
        geom.set("group", str(ROBOT_GROUP))  # rays that look for the object pass through the robot
    for body in base.iter("body"):
        if body.get("name") in FINGER_LINKS:
            k = FINGER_LINKS.index(body.get("name"))
            body.append(ET.fromstring(_pad_xml(k, spec.object.friction)))
            joint = body.find("joint")
            joint.set("damping", f"{FINGER_DAMPING:g}")
            joint.set("armature", f"{FINGER_ARMATURE:g}")
            force = float(spec.gripper.force)
            joint.set("actuatorfrcrange", f"{-force:.6g} {force:.6g}")  # the URDF's 60 N effort would cap the grip
    # the Fetch's fingers move together (one motor, a linkage): without the coupling the
    # squeezed object and both fingers would drift freely along the closing axis
    equality = ET.SubElement(doc, "equality")
    ET.SubElement(equality, "joint", {"joint1": FINGER_JOINTS[1], "joint2": FINGER_JOINTS[0], "polycoef": "0 1 0 0 0"})
    scene_meshes: list[str] = []
    start = spec.object.start if object_pose is None else object_pose
    for element in ET.fromstring(f"<w>{_scene_xml(spec, np.asarray(start, dtype=float), scene_meshes)}</w>"):
        world.append(element)
    asset = doc.find("asset")
    for m in scene_meshes:
        asset.append(ET.fromstring(m))
    option = ET.SubElement(doc, "option", {
        "timestep": f"{timestep:.6g}", "gravity": f"0 0 {-GRAVITY_M_S2:.6g}", "integrator": "implicitfast", "cone": "elliptic",
        "impratio": "10", "noslip_iterations": "30"})
    ET.SubElement(option, "flag", {"multiccd": "enable"})
    doc.find("compiler").set("inertiafromgeom", "auto")
    model = mujoco.MjModel.from_xml_string(ET.tostring(doc, encoding="unicode"), assets=dict(mesh_files))
    model = _with_actuators(doc, model, robot, q, spec.gripper.force, mesh_files)
    return _describe(model, robot, spec)


def _pose_dict(T: Transform) -> dict[str, str]:
    """MJCF `pos` and `quat` (w, x, y, z) attributes of a 4x4 transform."""
    T = np.asarray(T, dtype=float)
    return {"pos": _f(T[:3, 3]), "quat": _f(_mjcf._quat_wxyz(T[:3, :3]))}


def _gains(model, robot, q: np.ndarray) -> Gains:
    """kp, kv from the joints' inertia at `q` (module docstring); b from the URDF damping."""
    import mujoco  # noqa: PLC0415

    data = mujoco.MjData(model)
    qpos_ids, dof_ids = _arm_indices(model, robot)
    data.qpos[qpos_ids] = q
    mujoco.mj_forward(model, data)
    inertia = np.diag(_mass_matrix(model, data))[dof_ids]
    omega = 2 * math.pi * ARM_BANDWIDTH_HZ
    return Gains(kp=inertia * omega ** 2, kv=2 * ARM_DAMPING_RATIO * inertia * omega,
                 damping=np.array(model.dof_damping[dof_ids]))


def _mass_matrix(model, data) -> np.ndarray:
    """The dense joint-space inertia matrix (MuJoCo 4 takes `data`, MuJoCo 3 takes `data.qM`)."""
    import mujoco  # noqa: PLC0415

    full = np.zeros((model.nv, model.nv))
    if hasattr(data, "qM"):
        mujoco.mj_fullM(model, full, data.qM)
    else:
        mujoco.mj_fullM(model, data, full)
    return full


def _arm_indices(model, robot) -> tuple[np.ndarray, np.ndarray]:
    import mujoco  # noqa: PLC0415

    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in robot.planning_joints]
    if min(ids) < 0:
        raise InvalidArgumentError("robot.planning_joints", "a planning joint is missing from the MuJoCo model",
                                   value=list(robot.planning_joints))
    return np.array([model.jnt_qposadr[i] for i in ids]), np.array([model.jnt_dofadr[i] for i in ids])


def _with_actuators(doc: ET.Element, model, robot, q: np.ndarray, force: float, mesh_files):
    """Recompile with the servos (gains from the model without them) and the finger motors."""
    import mujoco  # noqa: PLC0415

    g = _gains(model, robot, q)
    act = ET.SubElement(doc, "actuator")
    for name, kp in zip(robot.planning_joints, g.kp):
        ET.SubElement(act, "position", {"name": f"{name}_pos", "joint": name, "kp": f"{kp:.8g}"})
    for name, kv in zip(robot.planning_joints, g.kv):
        ET.SubElement(act, "velocity", {"name": f"{name}_vel", "joint": name, "kv": f"{kv:.8g}"})
    for name in FINGER_JOINTS:
        ET.SubElement(act, "motor", {"name": f"{name}_motor", "joint": name, "ctrllimited": "true",
                                     "ctrlrange": f"{-force:.6g} {force:.6g}"})
    return mujoco.MjModel.from_xml_string(ET.tostring(doc, encoding="unicode"), assets=dict(mesh_files))


def _describe(model, robot, spec: SceneSpec) -> FetchModel:
    import mujoco  # noqa: PLC0415

    def aid(kind, name: str) -> int:
        i = mujoco.mj_name2id(model, kind, name)
        if i < 0:
            raise InvalidArgumentError("model", f"{name} is missing from the MuJoCo model")
        return int(i)

    A, B, G, J = (mujoco.mjtObj.mjOBJ_ACTUATOR, mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_GEOM,
                  mujoco.mjtObj.mjOBJ_JOINT)
    qpos_ids, dof_ids = _arm_indices(model, robot)
    gains = Gains(kp=np.array([model.actuator_gainprm[aid(A, f"{n}_pos"), 0] for n in robot.planning_joints]),
                  kv=np.array([model.actuator_gainprm[aid(A, f"{n}_vel"), 0] for n in robot.planning_joints]),
                  damping=np.array(model.dof_damping[dof_ids]))
    obj = aid(B, _mjcf.OBJECT_BODY)
    robot_bodies = set()
    base = aid(B, "robot_base")
    for b in range(model.nbody):
        p = b
        while p not in (0, base):
            p = int(model.body_parentid[p])
        if p == base:
            robot_bodies.add(b)
    fingers = tuple(aid(B, n) for n in FINGER_LINKS)
    pads = tuple(aid(G, n) for n in PAD_GEOMS)
    table = aid(G, _mjcf.TABLE_GEOM)
    obstacles = {aid(G, f"obstacle{i}"): ob.name for i, ob in enumerate(spec.obstacles)}
    for g in range(model.ngeom):
        body = int(model.geom_bodyid[g])
        if g in pads:
            bits = PAD_BITS
        elif body == obj:
            bits = OBJECT_BITS
        elif body in fingers:
            bits = FINGER_BITS
        elif body in robot_bodies:
            bits = LINK_BITS
        else:
            bits = SCENERY_BITS
        model.geom_contype[g], model.geom_conaffinity[g] = bits
    return FetchModel(
        model=model, joint_names=tuple(robot.planning_joints), arm_qpos=qpos_ids, arm_dof=dof_ids,
        arm_pos=np.array([aid(A, f"{n}_pos") for n in robot.planning_joints]),
        arm_vel=np.array([aid(A, f"{n}_vel") for n in robot.planning_joints]),
        finger_qpos=np.array([model.jnt_qposadr[aid(J, n)] for n in FINGER_JOINTS]),
        finger_act=np.array([aid(A, f"{n}_motor") for n in FINGER_JOINTS]),
        gains=gains, velocity_gain=1.0 + gains.damping / gains.kv,
        object_body=obj, gripper_body=aid(B, GRIPPER_LINK), finger_bodies=fingers, pads=pads,
        table_geom=table, obstacle_geoms=obstacles, force=float(spec.gripper.force))
