"""The paper's grasp-stability test in MuJoCo: grasp, pull the table away, watch the object turn.

Sequence (all simulated, deterministic for a given input):

1. `settle_s` with the object resting on the table and the fingers held open;
2. `CLOSE_S` ramping each finger's force from 0 to `spec.gripper.force`, then `HOLD_S`
   at full force (the object, still on the table, centres itself between the pads);
3. the table's contacts are switched off (the moment "the table is removed") and the
   object hangs in the fixed gripper for `duration_s`.

ΔR is the rotation angle (rad) of the object relative to the palm between the table's
removal and the end; stability = 1 / ΔR, capped at `STABILITY_CAP` (ΔR below 1e-3 rad),
and 0 when the object falls out of the grasp.

Contact model. Each finger touches the object through one sphere (radius
`PAD_RADIUS_M`, apex on the pad face, on the closing axis): a soft-finger point
contact with condim 4, i.e. sliding friction μ = `spec.object.friction` in two
tangential directions plus torsional friction about the contact normal. MuJoCo's
torsional coefficient μ_t has units of length: a contact transmits up to μ_t·f_n of
moment about its normal (elliptic cone, exactly so with no tangential load). For a
real pad pressed on a flat face with a uniform circular contact patch of radius r,
integrating the sliding friction over the patch gives μ_t = (2/3)·μ·r.

The two pads carry gravity's moment about the closing axis, so the simulated holding
limit is

    τ_hold = 2 · μ_t · F            (F = spec.gripper.force per pad)

less a few per cent for the tangential load (each pad also carries m·g/2 against
μ·F). By default μ_t = max_holding_torque / (2·F), which makes τ_hold equal the
scene's `gripper.max_holding_torque` — the simulator then judges the grasps the way
FORMATS.md's τ = m·g·d ≤ max_holding_torque does, but from dynamics (with the object's
real inertia, the tangential load and MuJoCo's soft contacts) rather than from the
formula. For the shared scenes (max_holding_torque ≈ m·g·2 cm, F = 100 N, μ = 0.6) this
is μ_t ≈ 0.4–1.1 mm, an equivalent patch radius r = 3·μ_t/(2·μ) ≈ 1–3 mm: the small
contact patch of hard fingertips. Pass `torsional_friction` to use your own μ_t.

Why not flat box pads: MuJoCo's box–box collider puts up to four contact points at the
corners of the overlap, and their *sliding* friction (≈ μ·F·r per pad, r ≈ 1–3 cm)
holds about 2 N·m: measured, the hammer held by box pads carries τ = 1.5 N·m (6.6× its
limit) and only turns at 2.7 N·m, the cereal box holds 4× its limit — every grasp of the
scenes would count as stable.
The 2.6 cm × 6 cm pad boxes of the Fetch are kept as (contact-free) visuals and finger mass.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InvalidArgumentError
from ..geometry import Transform, invert, rotation_angle
from ..specs import SceneSpec
from . import _mjcf

STABILITY_CAP = 1e3
"""stability = min(1/ΔR, STABILITY_CAP): ΔR below 1 mrad counts as not turning at all."""
CLOSE_S = 0.3
"""Time (s) over which the grip force ramps from 0 to `spec.gripper.force`."""
HOLD_S = 0.2
"""Time (s) at full grip force before the table is removed."""
HALF_OPENING_M = 0.05
"""Each pad opens 5 cm from the grasp frame (Fetch: 10 cm between pads)."""
PAD_SIZE_M = (0.06, 0.01, 0.026)
"""Visual pad box: length along the fingers (x), thickness, height (z) — as the Fetch's."""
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
    return float(spec.object.mass * 9.81 * abs(lever))


def build_model(spec: SceneSpec, grasp: Transform, *, object_pose: Transform | None = None,
                timestep: float = 0.002, torsional_friction: float | None = None):
    """(MjModel, μ_t) of the stability test: object, table and gripper at `object_pose @ grasp`."""
    import mujoco  # noqa: PLC0415

    T_obj = np.asarray(spec.object.start if object_pose is None else object_pose, dtype=float)
    grasp = np.asarray(grasp, dtype=float)
    if T_obj.shape != (4, 4) or grasp.shape != (4, 4):
        raise InvalidArgumentError("grasp", "grasp and object_pose must be 4x4 transforms")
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
        pad_radius=PAD_RADIUS_M, finger_mass=FINGER_MASS_KG, finger_damping=FINGER_DAMPING, force=force,
        solref=PAD_SOLREF, solimp=PAD_SOLIMP)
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
    from ..foliation.constraints import object_width_along  # noqa: PLC0415

    width = object_width_along(spec.object.parts, np.asarray(grasp, dtype=float))
    if width > 2 * HALF_OPENING_M:
        raise InvalidArgumentError("grasp", f"the object is {100 * width:.1f} cm wide between the pads, which open "
                                   f"to {200 * HALF_OPENING_M:.0f} cm", value=np.asarray(grasp).tolist())
    model, mu_t = build_model(spec, grasp, object_pose=object_pose, timestep=timestep,
                              torsional_friction=torsional_friction)
    data = mujoco.MjData(model)
    obj = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, _mjcf.OBJECT_BODY)
    palm = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, _mjcf.PALM_BODY)
    table = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, _mjcf.TABLE_GEOM)
    pads = tuple(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in _mjcf.PAD_GEOMS)
    force = float(spec.gripper.force)
    mujoco.mj_forward(model, data)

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

    model.geom_contype[table] = 0
    model.geom_conaffinity[table] = 0
    mujoco.mj_forward(model, data)
    n_pads0 = sum(_pad_contacts(model, data, obj, pads))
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
        angle_trace=np.array(trace))
