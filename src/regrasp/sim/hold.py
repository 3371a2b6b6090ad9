"""The paper's grasp-stability test in MuJoCo: grasp, pull the table away, watch the object turn.

Sequence (all simulated, deterministic for a given input):

1. `settle_s` with the object resting on the table and the fingers held open;
2. `CLOSE_S` ramping each finger's force from 0 to `spec.gripper.force`, then `HOLD_S`
   at full force: the flat pad boxes squeeze the object square between them while the
   table still carries it;
3. each pad's contact patch is found by ray casting (`regrasp.sim.pads`), the pad boxes'
   contacts are switched off and each pad's soft-finger contact sphere is moved onto
   its patch's centroid and switched on; `HOLD_S` more on the table;
4. the table's contacts are switched off (the moment "the table is removed") and the
   object hangs in the fixed gripper for `duration_s`.

ΔR is the rotation angle (rad) of the object relative to the palm between the table's
removal and the end; stability = 1 / ΔR, capped at `STABILITY_CAP` (ΔR below 1e-3 rad),
and 0 when the object falls out of the grasp.

Contact model while lifted. Each finger touches the object through one sphere (radius
`PAD_RADIUS_M`, apex on the pad face at the centroid of the pad's contact patch, where
the pad's resultant normal force acts): a soft-finger point contact with condim 4, i.e.
sliding friction μ = `spec.object.friction` in two tangential directions plus torsional
friction about the contact normal. MuJoCo's torsional coefficient μ_t has units of
length: a contact transmits up to μ_t·f_n of moment about its normal (elliptic cone,
exactly so with no tangential load). For a real pad pressed on a flat face with a
uniform circular contact patch of radius r, integrating the sliding friction over the
patch gives μ_t = (2/3)·μ·r.

The two pads carry gravity's moment about the closing axis, so the simulated holding
limit is

    τ_hold = 2 · μ_t · F            (F = spec.gripper.force per pad)

less a few per cent for the tangential load (each pad also carries m·g/2 against
μ·F). By default μ_t = max_holding_torque / (2·F), which makes τ_hold equal the
scene's `gripper.max_holding_torque` — the simulator then judges the grasps the way
FORMATS.md's τ = m·g·d ≤ max_holding_torque does, but from dynamics (with the object's
real inertia, the tangential load, MuJoCo's soft contacts, and d measured to where the
pads really touch) rather than from the formula. For the shared scenes
(max_holding_torque ≈ m·g·2 cm, F = 100 N, μ = 0.6) this is μ_t ≈ 0.4–1.1 mm, an
equivalent patch radius r = 3·μ_t/(2·μ) ≈ 1–3 mm: the small contact patch of hard
fingertips. Pass `torsional_friction` to use your own μ_t.

Why the boxes do not hold the lifted object: MuJoCo's box–box collider puts up to four
contact points at the corners of the overlap, and their *sliding* friction (≈ μ·F·r per
pad, r ≈ 1–3 cm) holds about 2 N·m: measured, the hammer held by box pads carries
τ = 1.5 N·m (6.6× its limit) and only turns at 2.7 N·m, the cereal box holds 4× its
limit — every grasp of the scenes would count as stable. On the table they are right:
they square the object up against the pads, as a real parallel gripper does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InvalidArgumentError
from ..geometry import Transform, check_transform, invert, rotation_angle
from ..grasps import GRAVITY_M_S2
from ..perception import GripperGeometry
from ..specs import SceneSpec
from . import _mjcf
from .pads import PadPatch, contact_patch, face_grid

STABILITY_CAP = 1e3
"""stability = min(1/ΔR, STABILITY_CAP): ΔR below 1 mrad counts as not turning at all."""
CLOSE_S = 0.3
"""Time (s) over which the grip force ramps from 0 to `spec.gripper.force`."""
HOLD_S = 0.2
"""Time (s) at full grip force before the table is removed."""
HALF_OPENING_M = 0.05
"""Each pad opens 5 cm from the grasp frame (Fetch: 10 cm between pads)."""
GRIPPER = GripperGeometry()
"""Pad geometry (the Fetch's, as the grasp predictor sees it): 6 cm along the fingers, 2.64 cm across."""
PAD_SIZE_M = (GRIPPER.finger_length_m, GRIPPER.finger_thickness_m, GRIPPER.finger_height_m)
"""Pad box: length along the fingers (x), thickness, height (z)."""
PAD_CENTER_X_M = GRIPPER.finger_tip_x_m - 0.5 * GRIPPER.finger_length_m
"""Centre of the pad along the fingers in the grasp frame (tips at +31 mm)."""
PATCH_REACH_M = 0.002
"""A surface this far in front of a pad face still counts as touched (soft contact margin)."""
PAD_RADIUS_M = 0.012
"""Radius of the contact sphere of each pad (its apex lies on the pad face)."""
FINGER_MASS_KG = 0.1
FINGER_DAMPING = 200.0
"""N·s/m on each finger's slide: closing speed stays ≲ F/damping, so the pads meet the object gently."""
PAD_SOLREF = (0.01, 1.0)
"""Pad contact time constant and damping ratio: stiffer (0.004 s, at the 2·timestep limit)
makes the light fingers chatter and the object creep ~1 mm/s; 0.02 s is softer than needed."""
PAD_SOLIMP = (0.95, 0.99, 0.001, 0.5, 2.0)
FALL_DROP_M = 0.05
"""`fell` when the object drops more than this relative to the gripper."""


@dataclass(frozen=True, kw_only=True, eq=False)
class StabilityResult:
    """What the stability test saw.

    `delta_r` is the angle (rad) the object turned relative to the gripper after the
    table went away; `stability` = min(1/ΔR, STABILITY_CAP), or 0 when `fell`. After the table went away,
    `max_slip_m` is the largest displacement, relative to the gripper, of the object's
    material point that sat at the grasp origin (between the pads) — sliding in the grip,
    not swinging about it — and `drop_m` that point's largest fall (world z);
    `com_displacement_m` / `com_drop_m` are the same for the centre of mass (they include
    the swing). `fell` is true when at the end neither pad touches the object, or
    `drop_m` > 5 cm (pulled down out of the fingers).
    `final_relative_pose` is the object's pose in the grasp frame at the end (compare
    `inverse(grasp)`), `gravity_torque` the FORMATS τ = m·g·|(a×ẑ)·(c−p)| of the grasp,
    `holding_torque` the model's nominal limit 2·μ_t·F, `torsional_friction` μ_t (m).
    `pad_patches` are the two pads' contact patches (+y pad first; None: that pad touched
    nothing) and `contact_torque` gravity's torque about the line through their
    centroids, as the lifted object first carries it — it differs from `gravity_torque`
    when the pads touch away from the grasp origin.
    """

    delta_r: float
    stability: float
    fell: bool
    max_slip_m: float
    drop_m: float
    com_displacement_m: float
    com_drop_m: float
    final_relative_pose: Transform
    gravity_torque: float
    holding_torque: float
    torsional_friction: float
    pad_contacts_at_release: int
    contact_torque: float
    pad_patches: tuple[PadPatch | None, PadPatch | None]
    angle_trace: np.ndarray = field(repr=False)
    """(N, 2): time since the table's removal (s) and ΔR so far (rad)."""


def gravity_torque(spec: SceneSpec, grasp: Transform, object_pose: Transform | None = None) -> float:
    """FORMATS.md's τ = m·g·|(a × ẑ)·(c − p)| for `grasp` with the object at `object_pose`."""
    from ..perception import true_center_of_mass  # noqa: PLC0415

    T_obj = spec.object.start if object_pose is None else object_pose
    T_g = T_obj @ grasp
    a = T_g[:3, 1]
    c = T_obj[:3, :3] @ true_center_of_mass(spec.object) + T_obj[:3, 3]
    lever = np.cross(a, np.array([0.0, 0.0, 1.0])) @ (c - T_g[:3, 3])
    return float(spec.object.mass * GRAVITY_M_S2 * abs(lever))


def build_model(spec: SceneSpec, grasp: Transform, *, object_pose: Transform | None = None,
                timestep: float = 0.002, torsional_friction: float | None = None,
                sphere_points: tuple[tuple[float, float] | None, tuple[float, float] | None] | None = None):
    """(MjModel, μ_t) of the stability test: object, table and gripper at `object_pose @ grasp`.

    `sphere_points` None: the pad boxes touch (squeezing on the table); else the soft
    contact spheres touch, at these (x, z) points of the pad faces (see `_mjcf.gripper_body`).
    """
    import mujoco  # noqa: PLC0415

    T_obj = check_transform(spec.object.start if object_pose is None else object_pose, "object_pose")
    grasp = check_transform(grasp, "grasp")
    force = float(spec.gripper.force)
    mu = float(spec.object.friction)
    mu_t = (spec.gripper.max_holding_torque / (2.0 * force) if torsional_friction is None
            else float(torsional_friction))
    if not (mu_t >= 0 and math.isfinite(mu_t)):
        raise InvalidArgumentError("torsional_friction", "must be a finite non-negative length (m)", value=mu_t)
    meshes: list[str] = []
    obj = _mjcf.object_body(spec.object.parts, T_obj, mu, meshes)
    table = _mjcf.table_geom(spec.table, mu)
    grip, actuators = _mjcf.gripper_body(
        T_obj @ grasp, friction=mu, torsional=mu_t, half_opening=HALF_OPENING_M, pad_size=PAD_SIZE_M,
        pad_center_x=PAD_CENTER_X_M,
        pad_radius=PAD_RADIUS_M, finger_mass=FINGER_MASS_KG, finger_damping=FINGER_DAMPING, force=force,
        solref=PAD_SOLREF, solimp=PAD_SOLIMP, sphere_points=sphere_points)
    xml = _mjcf.document(table + obj + grip, mesh_assets=meshes, actuators=actuators, timestep=timestep)
    return mujoco.MjModel.from_xml_string(xml), mu_t


def _pose(data, body_id: int) -> Transform:
    T = np.eye(4)
    T[:3, :3] = data.xmat[body_id].reshape(3, 3)
    T[:3, 3] = data.xpos[body_id]
    return T


def _pad_contacts(model, data, obj_body: int, pads: tuple[int, int]) -> tuple[bool, bool]:
    touch = [False, False]
    for i in range(data.ncon):
        c = data.contact[i]
        g1, g2 = int(c.geom1), int(c.geom2)
        for k, pad in enumerate(pads):
            other = g2 if g1 == pad else g1 if g2 == pad else -1
            if other >= 0 and model.geom_bodyid[other] == obj_body and c.dist < 1e-4:
                touch[k] = True
    return touch[0], touch[1]


def _finger_face_pose(model, data, k: int) -> Transform:
    body = _mujoco_id(model, "body", f"{_mjcf.FINGER_JOINTS[k]}_link")
    return _pose(data, body)


def _mujoco_id(model, kind: str, name: str) -> int:
    import mujoco  # noqa: PLC0415

    obj = {"body": mujoco.mjtObj.mjOBJ_BODY, "geom": mujoco.mjtObj.mjOBJ_GEOM}[kind]
    return int(mujoco.mj_name2id(model, obj, name))


def _find_patches(model, data, palm: int) -> tuple[PadPatch | None, PadPatch | None]:
    """Each pad's contact patch on the object where the pad boxes now squeeze it."""
    import mujoco  # noqa: PLC0415

    mujoco.mj_forward(model, data)
    grid, group = _face_grid(), _object_group()
    closing = _pose(data, palm)[:3, 1]
    found = [contact_patch(model, data, _finger_face_pose(model, data, k), -side * closing, grid, geomgroup=group,
                           max_depth_m=PATCH_REACH_M) for k, side in enumerate((1.0, -1.0))]
    return found[0], found[1]


def _width_between_pads(model, data, palm: int) -> float:
    """Opening (m) the pads need to clear the object inside their footprints, twice the
    farther side's extent from the grasp origin (fingers close symmetrically)."""
    grid = _face_grid()
    group = _object_group()
    T = _pose(data, palm)
    far = 0.5  # rays from half a metre out find the outermost surface on each side
    extent = 0.0
    for side in (1.0, -1.0):
        face = T.copy()
        face[:3, 3] = T[:3, 3] + side * far * T[:3, 1]
        patch = contact_patch(model, data, face, -side * T[:3, 1], grid, geomgroup=group, max_depth_m=far)
        if patch is not None:
            extent = max(extent, far - patch.depth_m)
    return 2.0 * extent


def _face_grid():
    return face_grid((PAD_CENTER_X_M - 0.5 * PAD_SIZE_M[0], PAD_CENTER_X_M + 0.5 * PAD_SIZE_M[0]),
                     (-0.5 * PAD_SIZE_M[2], 0.5 * PAD_SIZE_M[2]))


def _object_group() -> np.ndarray:
    group = np.zeros(6, dtype=np.uint8)
    group[_mjcf.OBJECT_GROUP] = 1
    return group


def _hand_over(data, new_model):
    """New MjData for `new_model` (same joints) continuing `data`'s state."""
    import mujoco  # noqa: PLC0415

    new = mujoco.MjData(new_model)
    new.time = data.time
    new.qpos[:] = data.qpos
    new.qvel[:] = data.qvel
    new.ctrl[:] = data.ctrl
    new.qacc_warmstart[:] = data.qacc_warmstart
    mujoco.mj_forward(new_model, new)
    return new


def _contact_torque(model, data, obj: int, palm: int, patches) -> float:
    """m·g·|(a × ẑ)·(c − p)| with p midway between the patch centroids (world, now)."""
    points = []
    for k, patch in enumerate(patches):
        if patch is not None:
            face = _finger_face_pose(model, data, k)
            points.append(face[:3, :3] @ np.array([patch.centroid[0], 0.0, patch.centroid[1]]) + face[:3, 3])
    if not points:
        return float("nan")
    p = np.mean(points, axis=0)
    a = _pose(data, palm)[:3, 1]
    lever = np.cross(a, np.array([0.0, 0.0, 1.0])) @ (data.xipos[obj] - p)
    return float(model.body_subtreemass[obj] * GRAVITY_M_S2 * abs(lever))


def stability(spec: SceneSpec, grasp: Transform, *, object_pose: Transform | None = None, duration_s: float = 5.0,
              settle_s: float = 0.5, timestep: float = 0.002, seed: int = 0,
              torsional_friction: float | None = None) -> StabilityResult:
    """The paper's stability test of `grasp` (grasp frame in the object frame).

    The gripper is fixed at world pose `object_pose @ grasp` (default object pose:
    `spec.object.start`, resting on the table). See the module docstring for the
    sequence, the contact model and the holding limit. `seed` is accepted for API
    symmetry: the simulation has no randomness (MuJoCo is deterministic on one machine).
    """
    import mujoco  # noqa: PLC0415

    for name, value in (("duration_s", duration_s), ("settle_s", settle_s), ("timestep", timestep)):
        if not (math.isfinite(value) and value >= 0) or (name != "settle_s" and value <= 0):
            raise InvalidArgumentError(name, "must be a positive finite number of seconds", value=value)
    del seed
    model, mu_t = build_model(spec, grasp, object_pose=object_pose, timestep=timestep,
                              torsional_friction=torsional_friction)
    data = mujoco.MjData(model)
    obj = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, _mjcf.OBJECT_BODY)
    palm = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, _mjcf.PALM_BODY)
    table = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, _mjcf.TABLE_GEOM)
    pads = tuple(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in _mjcf.PAD_GEOMS)
    force = float(spec.gripper.force)
    mujoco.mj_forward(model, data)
    width = _width_between_pads(model, data, palm)
    if width > 2 * HALF_OPENING_M:
        raise InvalidArgumentError("grasp", f"the object is {100 * width:.1f} cm wide between the pads, which open "
                                   f"to {200 * HALF_OPENING_M:.0f} cm", value=np.asarray(grasp).tolist())

    def steps(seconds: float) -> int:
        return int(round(seconds / timestep))

    data.ctrl[:] = -min(5.0, force)  # hold the fingers open against their limits
    for _ in range(steps(settle_s)):
        mujoco.mj_step(model, data)
    n_close = max(1, steps(CLOSE_S))
    for k in range(n_close):
        data.ctrl[:] = force * (k + 1) / n_close
        mujoco.mj_step(model, data)
    for _ in range(steps(HOLD_S)):
        mujoco.mj_step(model, data)

    # the grip passes from the pad boxes to the soft contacts, each on its pad's patch
    patches = _find_patches(model, data, palm)
    model, _ = build_model(spec, grasp, object_pose=object_pose, timestep=timestep,
                           torsional_friction=torsional_friction,
                           sphere_points=tuple(None if pt is None else pt.centroid for pt in patches))
    data = _hand_over(data, model)  # same bodies, joints and geoms: the ids stay valid
    for _ in range(steps(HOLD_S)):
        mujoco.mj_step(model, data)
    model.geom_contype[table] = 0
    model.geom_conaffinity[table] = 0
    mujoco.mj_forward(model, data)
    n_pads0 = sum(_pad_contacts(model, data, obj, pads))
    contact_tau = _contact_torque(model, data, obj, palm, patches)
    T_rel0 = invert(_pose(data, palm)) @ _pose(data, obj)
    com_local = data.xipos[obj] - data.xpos[obj]
    com_local = data.xmat[obj].reshape(3, 3).T @ com_local
    grip_local = invert(T_rel0)[:3, 3]  # the object point at the grasp origin, object frame
    trace, max_slip, drop, com_disp, com_drop = [(0.0, 0.0)], 0.0, 0.0, 0.0, 0.0
    n = steps(duration_s)
    every = max(1, steps(0.01))
    for k in range(1, n + 1):
        mujoco.mj_step(model, data)
        if k % every and k != n:
            continue
        T_palm = _pose(data, palm)
        T_rel = invert(T_palm) @ _pose(data, obj)
        trace.append((k * timestep, rotation_angle(T_rel0[:3, :3].T @ T_rel[:3, :3])))
        d = T_palm[:3, :3] @ (T_rel[:3, :3] @ grip_local + T_rel[:3, 3])  # grasp point, was at 0
        max_slip = max(max_slip, float(np.linalg.norm(d)))
        drop = max(drop, float(-d[2]))
        dc = T_palm[:3, :3] @ ((T_rel[:3, :3] - T_rel0[:3, :3]) @ com_local + T_rel[:3, 3] - T_rel0[:3, 3])
        com_disp = max(com_disp, float(np.linalg.norm(dc)))
        com_drop = max(com_drop, float(-dc[2]))
    delta_r = trace[-1][1]
    touching = _pad_contacts(model, data, obj, pads)
    fell = (not any(touching)) or drop > FALL_DROP_M
    # a grasp that lets the object fall holds nothing: it scores 0, like no grasp at all
    # (otherwise an object falling straight, without turning in the hand, would read ΔR ≈ 0)
    stab = 0.0 if fell else (STABILITY_CAP if delta_r < 1.0 / STABILITY_CAP else 1.0 / delta_r)
    return StabilityResult(
        delta_r=float(delta_r), stability=float(stab), fell=bool(fell), max_slip_m=max_slip, drop_m=drop,
        com_displacement_m=com_disp, com_drop_m=com_drop,
        final_relative_pose=T_rel, gravity_torque=gravity_torque(spec, grasp, object_pose),
        holding_torque=2.0 * mu_t * force, torsional_friction=mu_t, pad_contacts_at_release=n_pads0,
        contact_torque=contact_tau, pad_patches=patches,
        angle_trace=np.array(trace))
