"""Drive the simulated Fetch along a timed plan and watch what the object really does.

`simulate_plan(spec, plan)` starts the robot at the plan's first waypoint with the
fingers open and the object resting at `object.start`, then, segment by segment:

- tracks the segment's waypoints at their `time_from_start` (`regrasp.timing`): the
  servos get the piecewise-linear position between waypoints and its velocity;
- where `holding` turns true (after an approach) the pads' contact patches are found
  on the object (`pads.contact_patch`, rays from each open pad face toward the object),
  each pad's contact sphere is put on its patch's centre with the friction the patch
  gives, and the fingers squeeze with `gripper.force` (`CLOSE_S` ramp, `HOLD_S` hold);
- where `holding` turns false (before a release) the fingers open (`OPEN_S`);
- a place is guarded: the moment the held object touches the table the arm holds still,
  the fingers open there, and the arm goes on along the place with the hand open. A
  rigid place would drive the hand on to the planned height; an object that hangs even
  slightly lower in the hand than planned (turned a little on the way: the far end of a
  28 cm hammer handle sits 1 cm lower at 0.04 rad) then meets the table first and is
  pried round in the grip (0.43 rad measured on rearrange-hammer-far);
- the gripper phases take extra time, during which the arm holds still.

Nothing moves the object but the physics: the table's friction while it slides, the
pads while it is held, gravity throughout. The result reports where it came to rest,
how far that is from the goal, whether it was dropped, and how much it turned in the
hand while off the table (the paper's ΔR, measured from the start of the lift).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InvalidArgumentError
from ..foliation.manifolds import ActionKind
from ..geometry import Transform, invert, rotation_angle, wrap_angle, yaw_of
from ..robots import FETCH_FINGER_TRAVEL_M
from ..specs import SceneSpec
from ..trajectory import Plan, PlanStatus
from . import _mjcf
from .fetch import FINGER_BITS, LINK_BITS, PAD_FACE_Y_M, PAD_RADIUS_M, FetchModel, build_fetch_model
from .pads import PadPatch, contact_patch, face_grid

SETTLE_S = 0.3
"""The object settles on the table before the arm moves."""
CLOSE_S = 0.3
"""Grip force ramps from 0 to `gripper.force` over this time..."""
HOLD_S = 0.2
"""...and is held this long before the arm moves on."""
OPEN_S = 0.3
FINAL_SETTLE_S = 0.5
"""After the last segment, the object comes to rest."""
OPEN_FORCE_N = 20.0
"""Force (N, at most `gripper.force`) that holds the fingers open."""
RECORD_EVERY_S = 0.02
DROP_SLIP_M = 0.03
"""The object is dropped when the point of it that sat between the pads moves this far from
the grasp frame while held, or when it ends below the table top."""
PATCH_TOLERANCE_M = 0.001
OFF_TABLE_ACTIONS = frozenset(k for k in ActionKind if k.off_table)


@dataclass(frozen=True, kw_only=True, eq=False)
class SegmentOutcome:
    """What one segment did in the simulation."""

    index: int
    action: str
    holding: bool
    object_start: Transform
    object_end: Transform
    max_tilt_in_hand_rad: float
    """Rotation of the object relative to the gripper since the grasp closed (holding segments)."""
    max_slip_m: float
    """Largest displacement, relative to the gripper, of the object point between the pads."""
    tracking_error: np.ndarray = field(repr=False)
    """Largest |q − q_desired| of each planning joint (rad or m) during the segment."""
    pad_patches: tuple[PadPatch | None, PadPatch | None] | None = None
    """The pads' patches, when the grasp closed at the start of this segment."""


@dataclass(frozen=True, kw_only=True, eq=False)
class SimulationResult:
    """Where the object came to rest, and what happened on the way (`simulate_plan`).

    `goal_error_m` / `goal_yaw_rad` are the distance and yaw of `object_final` from the
    scene's goal; `max_tilt_in_hand_rad` is the paper's ΔR: the largest rotation of the
    object relative to the gripper during lift, transfer and place, from where it sat
    when the lift began. `dropped` says the object left the grasp while held (or fell off
    the table). `robot_scenery_contact_s` is how long any robot link touched the table or
    an obstacle. `trace_t` / `trace_object` / `trace_q` sample the run every
    `RECORD_EVERY_S` (s; world poses of the object; planning joints).
    """

    object_final: Transform
    goal_error_m: float
    goal_yaw_rad: float
    dropped: bool
    max_tilt_in_hand_rad: float
    tracking_error: np.ndarray = field(repr=False)
    """Largest |q − q_desired| of each planning joint (rad or m) over the run."""
    robot_scenery_contact_s: float
    segments: tuple[SegmentOutcome, ...]
    duration_s: float
    trace_t: np.ndarray = field(repr=False)
    trace_object: np.ndarray = field(repr=False)
    trace_q: np.ndarray = field(repr=False)

    @property
    def max_tracking_error(self) -> float:
        """Largest |q − q_desired| of any planning joint over the run (rad or m)."""
        return _max(self.tracking_error)


def _max(values: np.ndarray) -> float:
    return float(np.max(values)) if len(values) else 0.0


def _pose(data, body: int) -> Transform:
    T = np.eye(4)
    T[:3, :3] = data.xmat[body].reshape(3, 3)
    T[:3, 3] = data.xpos[body]
    return T


class PhysicsRun:
    """The MuJoCo state of one executed plan: `simulate_plan` runs a whole plan on it, the
    closed loop's `PhysicsSimulation` and the holding probe run theirs segment by segment."""

    def __init__(self, spec: SceneSpec, plan: Plan, fm: FetchModel) -> None:
        import mujoco  # noqa: PLC0415

        self.mj = mujoco
        self.spec, self.plan, self.fm = spec, plan, fm
        self.model = fm.model
        self.data = mujoco.MjData(self.model)
        self.dt = float(self.model.opt.timestep)
        self.trace_t: list[float] = []
        self.trace_object: list[np.ndarray] = []
        self.trace_q: list[np.ndarray] = []
        self.next_record = 0.0
        self.contact_steps = 0
        self.q_cmd = np.asarray(plan.segments[0].path[0], dtype=float)
        self.seg_error = np.zeros(len(self.q_cmd))
        scenery = {fm.table_geom, *fm.obstacle_geoms}
        robot = {g for g in range(self.model.ngeom) if self.model.geom_contype[g] in (LINK_BITS[0], FINGER_BITS[0])}
        self.scenery, self.robot_geoms = scenery, robot
        self.finger_force = min(OPEN_FORCE_N, fm.force)
        self.observe_every = max(1, int(round(0.01 / self.dt)))
        self.steps = 0
        # what the hand holds: the object in the gripper frame where ΔR counts from, and
        # the object point (object frame) that sat at the grasp origin when the grasp closed
        self.tilt_reference: Transform | None = None
        self.grip_point: np.ndarray | None = None
        self.seg_tilt = 0.0
        self.seg_slip = 0.0
        self.max_slip = 0.0
        """Largest slip (m) of the grasp point in the hand over the run (`observe_hand`)."""
        self.let_go_early = False
        """A guarded place opened the fingers where the object touched the table."""

    # ---- stepping

    def start(self) -> None:
        d = self.data
        d.qpos[self.fm.arm_qpos] = self.q_cmd
        d.qpos[self.fm.finger_qpos] = FETCH_FINGER_TRAVEL_M  # fully open
        self.command(self.q_cmd, np.zeros_like(self.q_cmd))
        d.ctrl[self.fm.finger_act] = self.finger_force
        self.mj.mj_forward(self.model, d)
        self.hold(SETTLE_S)

    def command(self, q: np.ndarray, qd: np.ndarray) -> None:
        self.q_cmd = q
        self.data.ctrl[self.fm.arm_pos] = q
        self.data.ctrl[self.fm.arm_vel] = qd * self.fm.velocity_gain

    def step(self) -> None:
        self.mj.mj_step(self.model, self.data)
        d = self.data
        np.maximum(self.seg_error, np.abs(d.qpos[self.fm.arm_qpos] - self.q_cmd), out=self.seg_error)
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = int(c.geom1), int(c.geom2)
            if (g1 in self.robot_geoms and g2 in self.scenery) or (g2 in self.robot_geoms and g1 in self.scenery):
                self.contact_steps += 1
                break
        self.steps += 1
        if self.grip_point is not None and self.steps % self.observe_every == 0:
            self.observe_hand()
        if d.time >= self.next_record:
            self.next_record += RECORD_EVERY_S
            self.trace_t.append(float(d.time))
            self.trace_object.append(self.object_pose())
            self.trace_q.append(np.array(d.qpos[self.fm.arm_qpos]))

    def observe_hand(self) -> None:
        T_g, T_o = self.gripper_pose(), self.object_pose()
        if self.tilt_reference is not None:
            rel = invert(T_g) @ T_o
            self.seg_tilt = max(self.seg_tilt, rotation_angle(self.tilt_reference[:3, :3].T @ rel[:3, :3]))
        p = T_o[:3, :3] @ self.grip_point + T_o[:3, 3]
        self.seg_slip = max(self.seg_slip, float(np.linalg.norm(p - T_g[:3, 3])))
        self.max_slip = max(self.max_slip, self.seg_slip)

    def touches_table(self) -> bool:
        """Whether the object is in contact with the table top now."""
        d, m = self.data, self.model
        table, obj = self.fm.table_geom, self.fm.object_body
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = int(c.geom1), int(c.geom2)
            if (g1 == table and m.geom_bodyid[g2] == obj) or (g2 == table and m.geom_bodyid[g1] == obj):
                return True
        return False

    def in_hand(self) -> Transform:
        """The object's pose in the gripper frame now."""
        return invert(self.gripper_pose()) @ self.object_pose()

    def hold(self, seconds: float) -> None:
        self.command(self.q_cmd, np.zeros_like(self.q_cmd))
        for _ in range(int(round(seconds / self.dt))):
            self.step()

    def object_pose(self) -> Transform:
        return _pose(self.data, self.fm.object_body)

    def gripper_pose(self) -> Transform:
        return _pose(self.data, self.fm.gripper_body)

    # ---- the gripper

    def close(self) -> tuple[PadPatch | None, PadPatch | None]:
        patches = self.place_pads()
        n = max(1, int(round(CLOSE_S / self.dt)))
        self.command(self.q_cmd, np.zeros_like(self.q_cmd))
        for k in range(n):
            self.data.ctrl[self.fm.finger_act] = -self.fm.force * (k + 1) / n
            self.step()
        self.hold(HOLD_S)
        return patches

    def open(self) -> None:
        self.data.ctrl[self.fm.finger_act] = self.finger_force
        self.hold(OPEN_S)

    def place_pads(self) -> tuple[PadPatch | None, PadPatch | None]:
        """Find each pad's patch on the object and put its contact sphere there, with the
        patch's friction: μ, μ·torsion_arm, rolling_arm (`PadPatch`).

        When both pads find a patch, both spheres go to the mean of the two centroids, on
        one line along the closing axis (the finger frames are parallel): two rigid pads
        squeezing a body press along one line, since pressure shifts within each patch
        until they do. A sphere at each patch's own centroid instead makes the squeeze a
        couple, force x offset: 100 N x 3 mm = 0.3 N·m on rearrange-hammer-far's handle, more
        than the hammer's weight puts on the grasp, and it rocked the hammer out of the grip
        during a carry."""
        from .hold import GRIPPER, PAD_CENTER_X_M, PAD_SIZE_M  # noqa: PLC0415

        self.mj.mj_forward(self.model, self.data)
        grid = face_grid((PAD_CENTER_X_M - 0.5 * PAD_SIZE_M[0], PAD_CENTER_X_M + 0.5 * PAD_SIZE_M[0]),
                         (-0.5 * GRIPPER.finger_height_m, 0.5 * GRIPPER.finger_height_m))
        group = np.zeros(6, dtype=np.uint8)
        group[_mjcf.OBJECT_GROUP] = 1
        mu = float(self.spec.object.friction)
        found = []
        for k, body in enumerate(self.fm.finger_bodies):
            T = _pose(self.data, body)
            face = T.copy()
            face[:3, 3] = T[:3, :3] @ np.array([0.0, PAD_FACE_Y_M[k], 0.0]) + T[:3, 3]
            inward = T[:3, :3] @ np.array([0.0, -1.0 if k == 0 else 1.0, 0.0])
            opening = 2.0 * float(self.data.qpos[self.fm.finger_qpos[k]]) + 0.01  # the farthest the pad can reach
            patch = contact_patch(self.model, self.data, face, inward, grid, geomgroup=group, max_depth_m=opening,
                                  tolerance_m=PATCH_TOLERANCE_M)
            found.append(patch)
        centres = [np.asarray(p.centroid, dtype=float) for p in found if p is not None]
        common = np.mean(centres, axis=0) if len(centres) == 2 else None
        for k, patch in enumerate(found):
            if patch is None:
                continue
            pad = self.fm.pads[k]
            x, z = patch.centroid if common is None else common
            y = PAD_FACE_Y_M[k] + (PAD_RADIUS_M if k == 0 else -PAD_RADIUS_M)
            self.model.geom_pos[pad] = (x, y, z)
            self.model.geom_friction[pad] = (mu, mu * patch.torsion_arm_m, patch.rolling_arm_m)
        self.mj.mj_forward(self.model, self.data)
        return found[0], found[1]

    # ---- a segment

    def track(self, path: np.ndarray, times: np.ndarray, *, guarded: bool = False) -> None:
        """Follow `path` at `times` (absolute plan times; the simulation clock runs apart).

        `guarded` (a held place): at the object's first touch of the table the arm holds
        still, the fingers open (`let_go`), and the rest of the path is followed open."""
        t0 = float(times[0])
        n = int(math.ceil((float(times[-1]) - t0) / self.dt))
        dq = np.diff(path, axis=0)
        dt = np.diff(times)
        vel = np.where(dt[:, None] > 0, dq / np.where(dt > 0, dt, 1.0)[:, None], 0.0)
        for k in range(1, n + 1):
            t = min(t0 + k * self.dt, float(times[-1]))
            i = int(np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(path) - 2)) if len(path) > 1 else 0
            if len(path) == 1:
                self.command(path[0], np.zeros(path.shape[1]))
            else:
                s = 0.0 if dt[i] <= 0 else min(1.0, (t - times[i]) / dt[i])
                self.command(path[i] + s * dq[i], vel[i])
            self.step()
            if guarded and not self.let_go_early and self.touches_table():
                self.let_go()
        self.command(np.asarray(path[-1], dtype=float), np.zeros(path.shape[1]))

    def let_go(self) -> None:
        """Open the fingers where the arm is now (it holds still meanwhile): the object is
        set down where it touched, not pushed through the grip to the planned height."""
        self.observe_hand()  # the last look at it in the hand
        self.let_go_early = True
        self.grip_point = self.tilt_reference = None
        self.open()


def simulate_plan(spec: SceneSpec, plan: Plan, *, fetch_model: FetchModel | None = None) -> SimulationResult:
    """Execute a timed, solved plan for `spec` in MuJoCo (module docstring) and report the outcome.

    `fetch_model` reuses a model built by `build_fetch_model` for this scene (its object
    starts at `object.start`); a model is changed by the run (pad placement), so build
    one per run.
    """
    if plan.status is not PlanStatus.SOLVED:
        raise InvalidArgumentError("plan", "only a solved plan can be executed", value=plan.status.value)
    untimed = [i for i, s in enumerate(plan.segments) if s.time_from_start is None]
    if untimed:
        raise InvalidArgumentError("plan", f"segment {untimed[0]} has no time_from_start: time the plan first "
                                   "(regrasp.timing.time_plan, or regrasp plan --timed)")
    fm = fetch_model or build_fetch_model(spec, q=plan.segments[0].path[0])
    if tuple(plan.joint_names) != fm.joint_names:
        raise InvalidArgumentError("plan.joint_names", "must equal the scene's planning joints",
                                   value=list(plan.joint_names))
    run = PhysicsRun(spec, plan, fm)
    run.start()
    outcomes: list[SegmentOutcome] = []
    holding, max_tilt, dropped = False, 0.0, False
    for i, seg in enumerate(plan.segments):
        patches = None
        if seg.holding and not holding:
            patches = run.close()
            run.grip_point = invert(run.object_pose())[:3, :] @ np.append(run.gripper_pose()[:3, 3], 1.0)
            run.tilt_reference = run.in_hand()
        elif holding and not seg.holding:
            if not run.let_go_early:
                run.open()
            run.grip_point = run.tilt_reference = None
            run.let_go_early = False
        holding = seg.holding
        if seg.action == "lift":
            run.tilt_reference = run.in_hand()  # ΔR counts from where the object sat as the lift began
        start = run.object_pose()
        run.seg_error = np.zeros(len(fm.joint_names))
        run.seg_tilt = run.seg_slip = 0.0
        run.track(np.asarray(seg.path, dtype=float), np.asarray(seg.time_from_start, dtype=float),
                  guarded=holding and seg.action == ActionKind.PLACE)
        if seg.action in OFF_TABLE_ACTIONS:
            max_tilt = max(max_tilt, run.seg_tilt)
        dropped = dropped or (holding and run.seg_slip > DROP_SLIP_M)
        outcomes.append(SegmentOutcome(index=i, action=seg.action, holding=seg.holding, object_start=start,
                                       object_end=run.object_pose(), max_tilt_in_hand_rad=run.seg_tilt,
                                       max_slip_m=run.seg_slip, tracking_error=run.seg_error.copy(),
                                       pad_patches=patches))
    run.hold(FINAL_SETTLE_S)
    final = run.object_pose()
    goal = spec.object.goal
    com_z = float(run.data.xipos[fm.object_body][2])
    dropped = dropped or com_z < spec.table.top_height - 0.02
    return SimulationResult(
        object_final=final, goal_error_m=float(np.linalg.norm(final[:3, 3] - goal[:3, 3])),
        goal_yaw_rad=abs(wrap_angle(yaw_of(final) - yaw_of(goal))), dropped=bool(dropped),
        max_tilt_in_hand_rad=float(max_tilt), tracking_error=np.max([o.tracking_error for o in outcomes], axis=0),
        robot_scenery_contact_s=run.contact_steps * run.dt, segments=tuple(outcomes), duration_s=float(run.data.time),
        trace_t=np.array(run.trace_t), trace_object=np.array(run.trace_object), trace_q=np.array(run.trace_q))


__all__ = ["SegmentOutcome", "SimulationResult", "simulate_plan"]
