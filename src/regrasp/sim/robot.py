"""`PhysicsSimulation`: the closed loop's `Robot` on the whole Fetch in MuJoCo.

`regrasp.execution.run` drives a `Robot` segment by segment and looks again after
every slide. This robot executes each commanded segment in one continuing MuJoCo run
(`regrasp.sim.fetch` model, `regrasp.sim.execute` stepping):

- the segment is timed on its own (TOPP-RA within the joints' limits,
  `regrasp.timing.time_path`, rest to rest) and the arm's servos track it;
- where a segment starts holding, the fingers close with `gripper.force` on the object
  wherever it really is (pads placed on their contact patches); where holding ends, they
  open; a place is guarded (`regrasp.sim.execute`): the fingers open where the object
  first touches the table; nothing else moves the object: slides drag it against the
  table's friction;
- after a release the object is let settle, so the camera sees it at rest;
- `observe(q)` renders the head camera on the true parts at the object's simulated pose
  (`regrasp.analysis.observe`), so a slip shows up in the next view.

`true_object_pose()`, `dropped()` and `in_hand_tilt_rad()` (the paper's ΔR: the
largest rotation of the object in the hand during lift, transfer and place, counted
from where it sat as each lift began) are read from the simulation. `executed` keeps
every segment as timed and run, stamped with the simulation's clock (`replay_plan`), and `trace_t` /
`trace_object` sample the object's real pose every `execute.RECORD_EVERY_S`.
"""

from __future__ import annotations

import logging
from dataclasses import replace

import numpy as np

from ..errors import InvalidArgumentError
from ..geometry import Transform, invert, rotation_angle
from ..scene import Scene
from ..specs import ObjectObservation, SceneSpec
from ..trajectory import Plan, PlanStatus, Segment
from .execute import DROP_SLIP_M, OFF_TABLE_ACTIONS, PhysicsRun
from .fetch import build_fetch_model

log = logging.getLogger(__name__)

__all__ = ["GRIP_SETTLE_S", "MAX_START_JUMP", "PhysicsSimulation", "RELEASE_SETTLE_S"]

MAX_START_JUMP = 0.02
"""Largest difference (rad, or m for the torso) between a segment's first waypoint and the
arm's current command that `execute` accepts."""
GRIP_SETTLE_S = 0.2
"""With `gripper_force_n`, the arm holds still this long after the squeeze is lowered to it."""

RELEASE_SETTLE_S = 0.5
"""After a release segment the arm holds still this long, so the object comes to rest
before the camera looks (and before `true_object_pose` reports where it lies)."""


class PhysicsSimulation:
    """A `regrasp.execution.Robot` whose object is moved by MuJoCo physics alone.

    `gripper_force_n` overrides `gripper.force` (N) for the fingers' squeeze once they
    have closed (they close with `gripper.force`, so a weak grip still closes in time): a
    test can weaken the grip so that a low-quality lift really turns in the hand. `seed` seeds
    the camera's depth noise; the physics itself is deterministic.

    `hold_test_s` adds the paper's stability test to the first lift: when the lift has
    been tracked, the simulation is saved, the table taken away, and the arm holds still
    `hold_test_s` seconds; ΔR is the object's rotation in the hand over that hold
    (`hold_test`). The same hold is then repeated from the same state with gravity off,
    which loads the grasp with nothing: its ΔR is the simulator's noise floor. The saved
    state is restored and the run goes on as if the test had not happened.
    """

    physics = True

    def __init__(self, spec: SceneSpec, *, seed: int = 0, gripper_force_n: float | None = None,
                 hold_test_s: float | None = None) -> None:
        if not spec.object.parts:
            raise InvalidArgumentError("spec", "a physics simulation needs the object's true parts (a scene with parts)")
        if gripper_force_n is not None:
            if not (isinstance(gripper_force_n, (int, float)) and 0 < gripper_force_n <= 1000):
                raise InvalidArgumentError("gripper_force_n", "must be a force in (0, 1000] N", value=gripper_force_n)
            if gripper_force_n > spec.gripper.force:
                raise InvalidArgumentError("gripper_force_n", f"must be at most gripper.force ({spec.gripper.force} N)",
                                           value=gripper_force_n)
        if hold_test_s is not None and not (isinstance(hold_test_s, (int, float)) and 0 < hold_test_s <= 60):
            raise InvalidArgumentError("hold_test_s", "must be a number of seconds in (0, 60]", value=hold_test_s)
        self._grip_n = None if gripper_force_n is None else float(gripper_force_n)
        from ..timing import TimingLimits  # noqa: PLC0415

        self.spec = spec
        self.scene = Scene.from_spec(spec)
        self._rng = np.random.default_rng(seed)
        self._limits = TimingLimits.for_robot(self.scene.robot)
        q0 = self.scene.q_init.copy()
        self._fm = build_fetch_model(spec, q=q0)
        start = Plan(scene=spec.name, status=PlanStatus.SOLVED, joint_names=self._fm.joint_names,
                     segments=(Segment(mode="regrasp", action="transit", holding=False, path=q0[None, :],
                                       object_pose=spec.object.start),))
        self._run = PhysicsRun(spec, start, self._fm)
        self._run.start()
        self._holding = False
        self._tilt = 0.0
        self._dropped = False
        self._clock = 0.0
        self.executed: list[Segment] = []
        self._hold_test_s = hold_test_s
        self.hold_test: dict[str, float | bool] | None = None
        """After the first lift (with `hold_test_s`): `delta_r_rad` (ΔR after the hold),
        `max_delta_r_rad` (largest during it), `noise_floor_rad` (ΔR of the gravity-free hold),
        `slip_m` (how far the grasp point moved in the hand), `dropped` (it fell)."""

    # ---- what the simulation knows

    def true_object_pose(self) -> Transform:
        return self._run.object_pose()

    def in_hand_tilt_rad(self) -> float:
        return float(self._tilt)

    def max_slip_in_hand_m(self) -> float:
        """Largest distance (m) the object point that sat between the pads moved in the hand
        while held, over the run (3 cm counts as dropped)."""
        return float(self._run.max_slip)

    def dropped(self) -> bool:
        com_z = float(self._run.data.xipos[self._fm.object_body][2])
        return bool(self._dropped or com_z < self.spec.table.top_height - 0.02)

    @property
    def trace_t(self) -> np.ndarray:
        return np.array(self._run.trace_t)

    @property
    def trace_object(self) -> np.ndarray:
        return np.array(self._run.trace_object)

    @property
    def duration_s(self) -> float:
        return float(self._run.data.time)

    def replay_plan(self, executed: Plan) -> Plan:
        """`executed` (the run report's plan) with each segment's `time_from_start` as it
        was run here (simulation time, s): a plan `regrasp view` animates in time."""
        if len(executed.segments) != len(self.executed):
            raise InvalidArgumentError("executed", "must hold the segments this robot ran, in order",
                                       value=len(executed.segments))
        segs = tuple(replace(a, time_from_start=b.time_from_start) for a, b in zip(executed.segments, self.executed))
        stats = {**executed.stats, "duration_s": round(self._clock, 6), "physics": True}
        return replace(executed, segments=segs, stats=stats)

    # ---- the paper's stability test

    def _hold_without_table(self, seconds: float) -> dict[str, float | bool]:
        """ΔR over a hold of `seconds` with the table gone, and the same hold without gravity."""
        mj, run = self._run.mj, self._run
        model, data = run.model, run.data
        saved = mj.MjData(model)
        mj.mj_copyData(saved, model, data)
        table = self._fm.table_geom
        bits = (int(model.geom_contype[table]), int(model.geom_conaffinity[table]))
        gravity = np.array(model.opt.gravity)
        out: dict[str, float | bool] = {}
        try:
            model.geom_contype[table] = model.geom_conaffinity[table] = 0
            for key, g in (("", gravity), ("floor_", np.zeros(3))):
                mj.mj_copyData(data, model, saved)
                model.opt.gravity[:] = g
                out.update({f"{key}{k}": v for k, v in self._measure_hold(seconds).items()})
        finally:
            model.geom_contype[table], model.geom_conaffinity[table] = bits
            model.opt.gravity[:] = gravity
            mj.mj_copyData(data, model, saved)
            mj.mj_forward(model, data)
        result = {"delta_r_rad": out["delta_r_rad"], "max_delta_r_rad": out["max_delta_r_rad"],
                  "slip_m": out["slip_m"], "dropped": out["dropped"], "noise_floor_rad": out["floor_delta_r_rad"],
                  "hold_s": seconds}
        log.info("hold test: ΔR %.3g rad (noise floor %.3g rad)", result["delta_r_rad"], result["noise_floor_rad"])
        return result

    def _measure_hold(self, seconds: float) -> dict[str, float | bool]:
        mj, run = self._run.mj, self._run
        model, data = run.model, run.data
        reference = run.in_hand()
        grip = invert(run.object_pose())[:3, :] @ np.append(run.gripper_pose()[:3, 3], 1.0)
        run.command(run.q_cmd, np.zeros_like(run.q_cmd))
        worst, slip = 0.0, 0.0
        every = max(1, int(round(0.01 / run.dt)))
        for k in range(int(round(seconds / run.dt))):
            mj.mj_step(model, data)
            if k % every == 0:
                rel = run.in_hand()
                worst = max(worst, rotation_angle(reference[:3, :3].T @ rel[:3, :3]))
                T_o, T_g = run.object_pose(), run.gripper_pose()
                slip = max(slip, float(np.linalg.norm(T_o[:3, :3] @ grip + T_o[:3, 3] - T_g[:3, 3])))
        final = rotation_angle(reference[:3, :3].T @ run.in_hand()[:3, :3])
        return {"delta_r_rad": float(final), "max_delta_r_rad": float(max(worst, final)), "slip_m": slip,
                "dropped": bool(slip > DROP_SLIP_M)}

    # ---- the Robot protocol

    def observe(self, q: np.ndarray) -> ObjectObservation:
        from ..analysis import observe  # noqa: PLC0415

        camera, cloud, _ = observe(self.scene, self._rng, object_pose=self.true_object_pose(),
                                   q=np.asarray(q, dtype=float))
        return ObjectObservation(points=cloud.points, camera=camera)

    def execute(self, segment: Segment) -> None:
        from ..timing import time_path  # noqa: PLC0415

        run = self._run
        path = np.asarray(segment.path, dtype=float)
        jump = float(np.max(np.abs(path[0] - run.q_cmd)))
        if jump > MAX_START_JUMP:
            raise InvalidArgumentError("segment.path", f"starts {jump:.3f} rad/m from where the arm is commanded "
                                       f"(at most {MAX_START_JUMP}): a robot cannot jump", value=path[0].tolist())
        times, _ = time_path(path, self._limits, t0=0.0)
        if segment.holding and not self._holding:
            run.close()
            if self._grip_n is not None:
                run.data.ctrl[self._fm.finger_act] = -self._grip_n
                run.hold(GRIP_SETTLE_S)
            run.grip_point = invert(run.object_pose())[:3, :] @ np.append(run.gripper_pose()[:3, 3], 1.0)
            run.tilt_reference = run.in_hand()
        elif self._holding and not segment.holding:
            if not run.let_go_early:  # a guarded place may have opened them already
                run.open()
            run.grip_point = run.tilt_reference = None
            run.let_go_early = False
        self._holding = bool(segment.holding)
        if segment.action == "lift":
            run.tilt_reference = run.in_hand()
        run.seg_error = np.zeros(len(self._fm.joint_names))
        run.seg_tilt = run.seg_slip = 0.0
        began = float(run.data.time)
        run.track(path, times, guarded=self._holding and segment.action == "place")
        if segment.action in OFF_TABLE_ACTIONS:
            self._tilt = max(self._tilt, run.seg_tilt)
        if self._holding and run.seg_slip > DROP_SLIP_M:
            self._dropped = True
        if segment.action == "release":
            run.hold(RELEASE_SETTLE_S)
        if segment.action == "lift" and self._hold_test_s and self.hold_test is None:
            self.hold_test = self._hold_without_table(float(self._hold_test_s))
        self.executed.append(replace(segment, time_from_start=times + began))
        self._clock = float(run.data.time)
        log.info("physics: %s segment, %.2f s; object at %s", segment.action, float(times[-1]),
                 np.round(run.object_pose()[:3, 3], 4).tolist())
