"""`RegraspPlanner`: the task ⇄ motion loop that turns a scene into a plan.

1. Grasp analysis (`regrasp.analysis`): sense, predict grasps and the centre of mass,
   rank grasps by torque, sample placements (near the start, where a short slide
   helps, and over the table).
2. Intersections (`regrasp.foliation.intersections`): IK, approach and lift motions for
   every reachable (grasp, placement) pair.
3. Task planning (`regrasp.task`): the MDP (or the MTG baseline) proposes a sequence of
   motion tasks; the motion planner refines them in order, one roadmap per manifold;
   a failure lowers the probabilities of the action and of similar ones, a success
   fixes the action at 1.0, and the task planner plans again — until the whole
   sequence is refined, the deadline passes, or no sequence is left.
4. Output: a `regrasp.plan/1` `Plan` (FORMATS.md).

Levels (anytime planning with clock-independent proofs). Steps 2-3 run over a ladder of
*levels*: level r samples more co-parameters than level r-1 (twice the grasps, another
`near_placements` placements, more IK restarts), each from its own generator derived
from the seed, so that a level's samples never depend on how long earlier work took. A
level is *proven empty* when its sampling was complete (not cut by the clock) and it
admits no task sequence at all: nothing reachable at the start, nothing liftable at the
goal, or no chain of actions from start to goal. The verdict is `infeasible` only when
every level of the fixed ladder (`densify_rounds` + 1 levels) is proven empty, so an
`infeasible` verdict is the same for a seed whatever the time limit. Otherwise the
planner spends its whole budget: a level whose motions keep failing (`stall_failures`
in a row) lets the next level sample more; after the ladder it keeps sampling further
levels and re-planning the open ones until a plan is found or the deadline passes
(`timeout`, whose reason lists what was still open). A solved plan returns at once,
unless `improve` asks for the rest of the budget to look for a shorter one.

Deadline: one `regrasp.deadline.Deadline` for every stage; each stage stops at its next
check. A watchdog returns a `timeout` at the deadline (plus a quarter of the allowed
overrun, `allowed_overrun_s`; the rest is left for a compiled call that holds the
interpreter lock to let go of it) even if a stage is inside a step it cannot interrupt (a pluggable
grasp predictor, say); that stage is cancelled and stops at its next check.

`planner="direct"` is the paper's baseline: the best reachable grasp at the start
placement, lifted and carried without rearrangement, even when it is low-quality (the
plan then says so in `stats.grasp_quality` and `stats.warnings`).

This module holds the settings and the entry point; each job of a run has its own module
in `regrasp.planning` (the loop, refinement, near placements, the goal check, lifts and
the direct baseline).
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np

from .analysis import AnalysisSettings
from .deadline import Deadline, allowed_overrun_s
from .errors import InvalidArgumentError
from .foliation.intersections import IntersectionSettings
from .motion import PlannerSettings as MotionSettings
from .perception import ComPredictor, GraspPredictor
from .placements import SUPPORT_MARGIN_M
from .planning.loop import Run
from .scene import Scene
from .specs import SceneSpec
from .task import MdpSettings
from .trajectory import Plan, PlanStatus

log = logging.getLogger(__name__)

PlannerName = Literal["regrasp", "direct", "mtg"]


@dataclass(frozen=True, kw_only=True)
class RegraspSettings:
    """Settings of the whole planner.

    planner: "regrasp" (the paper's MDP), "mtg" (mode transition graph baseline) or
        "direct" (no rearrangement baseline).
    mdp: the task MDP's settings; None: the defaults with the shaping
        `CombinedShaping((SlideShaping(penalty_per_rad=0.5), LiftTorqueShaping(max_holding_torque)))`, which
        discourages slides and prefers lifting with the grasp of least torque.
    near_placements: placements sampled around the start (a short slide away) per level:
        half move the predicted centre of mass toward the robot by up to `near_radius_m`,
        half anywhere within it; headings turn by up to `near_yaw_rad` (a slide may
        rotate the object, which can bring a grasp near the centre of mass into reach).
    far_placements: placements kept from the table-wide sample.
    motion_time_limit_s: time limit of one motion query (s).
    object_model: "perceived" (the object's shape as perception modelled it from the
        cloud: what a robot has) or "oracle" (the scene's true parts: for benchmarks that
        measure what not knowing the shape costs; needs a scene with parts).
    densify_rounds: levels after the first in the fixed ladder (see the module
        docstring): each samples twice the grasps of the one before, `near_placements`
        more placements and `ik_restarts_step` more IK restarts. `infeasible` needs every
        one of them proven empty.
    ik_restarts_step: IK restarts added per level.
    stall_failures: failed motion queries in a row after which a level lets the next
        level (more samples) run; the stalled level is taken up again later.
    first_slice_pairs: the pairs the first slice of a level's intersection sampling
        examines before the task loop tries what is sampled so far; each later slice
        examines twice as many as the one before. The sampling resumes exactly where it
        stopped, and slices end at pair counts, not at times: the same seed gives the
        same plan.
    improve: after a plan is found, use the rest of the budget on further levels and keep
        the plan with the fewest segments (then the shortest slides). Off: return the
        first plan at once.
    support_margin_m: a slide keeps the predicted centre of mass over the table top inset
        by this much (m), at every state, and near placements keep it there too; the
        default covers the geometric predictor's error (`placements.SUPPORT_MARGIN_M`).
        A COM predictor that reports its σ replaces it with a margin from that σ
        (`AnalysisSettings.com_uncertainty`, `regrasp.com_uncertainty`).
    max_slide_detour: a slide is a push across the table: one whose object travels more
        than this many times (its start-to-end distance + 5 cm) in the table plane is
        refused as a failed motion, and the task planner tries another way (the arm
        could only get there by dragging the object around).
    """

    planner: PlannerName = "regrasp"
    analysis: AnalysisSettings = field(default_factory=AnalysisSettings)
    intersections: IntersectionSettings = field(default_factory=lambda: IntersectionSettings(max_grasps=32))
    motion: MotionSettings = field(default_factory=MotionSettings)
    mdp: MdpSettings | None = None
    near_placements: int = 12
    near_radius_m: float = 0.25
    near_yaw_rad: float = math.pi
    far_placements: int = 4
    motion_time_limit_s: float = 10.0
    densify_rounds: int = 2
    ik_restarts_step: int = 2
    stall_failures: int = 6
    first_slice_pairs: int = 64
    improve: bool = False
    object_model: Literal["perceived", "oracle"] = "perceived"
    support_margin_m: float = SUPPORT_MARGIN_M
    max_slide_detour: float = 3.0

    def perception(self) -> AnalysisSettings:
        """`analysis` with its placements' COM margin set to `support_margin_m`: one margin,
        so that no placement keeps the predicted COM nearer an edge than a slide may."""
        st = self.analysis
        if st.placements.com_margin_m == self.support_margin_m:
            return st
        return replace(st, placements=replace(st.placements, com_margin_m=self.support_margin_m))

    def __post_init__(self) -> None:
        if self.object_model not in ("perceived", "oracle"):
            raise InvalidArgumentError("object_model", "must be 'perceived' or 'oracle'", value=self.object_model)
        if self.planner not in ("regrasp", "direct", "mtg"):
            raise InvalidArgumentError("planner", "must be 'regrasp', 'direct' or 'mtg'", value=self.planner)
        for name in ("near_placements", "far_placements", "densify_rounds", "ik_restarts_step"):
            if int(getattr(self, name)) < 0:
                raise InvalidArgumentError(name, "must be >= 0", value=getattr(self, name))
        if int(self.stall_failures) < 1:
            raise InvalidArgumentError("stall_failures", "must be >= 1", value=self.stall_failures)
        if int(self.first_slice_pairs) < 1:
            raise InvalidArgumentError("first_slice_pairs", "must be >= 1", value=self.first_slice_pairs)
        for name in ("near_radius_m", "motion_time_limit_s", "max_slide_detour"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise InvalidArgumentError(name, "must be a positive number", value=v)
        if not (isinstance(self.support_margin_m, (int, float)) and math.isfinite(self.support_margin_m)
                and self.support_margin_m >= 0):
            raise InvalidArgumentError("support_margin_m", "must be a non-negative length (m)",
                                       value=self.support_margin_m)


ProgressCallback = Callable[[str], None]
WATCHDOG_SHARE = 0.25
"""The share of the allowed overrun the watchdog waits past the deadline for a stage to stop by itself."""


class RegraspPlanner:
    """Plans a scene end to end. One planner per scene; `plan()` may be called again."""

    def __init__(self, scene: Scene | SceneSpec, *, grasp_predictor: GraspPredictor | None = None,
                 com_predictor: ComPredictor | None = None, settings: RegraspSettings = RegraspSettings()) -> None:
        self.scene = scene if isinstance(scene, Scene) else Scene.from_spec(scene)
        if self.scene.object is None or self.scene.spec is None:
            raise InvalidArgumentError("scene", "a regrasp plan needs a scene file with an object")
        self.grasp_predictor = grasp_predictor
        self.com_predictor = com_predictor
        self.settings = settings

    # ------------------------------------------------------------------ the loop
    def plan(self, *, seed: int = 0, time_limit_s: float = 60.0, progress: ProgressCallback | None = None) -> Plan:
        """A `Plan`: solved, infeasible (with the reason) or timeout. Deterministic for a seed.

        The time limit covers every stage; the plan returns by `time_limit_s` plus a quarter
        of `allowed_overrun_s(time_limit_s)` whatever a stage is doing then (and the time a
        compiled call in progress takes to release the interpreter lock).
        """
        if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
            raise InvalidArgumentError("seed", "must be a non-negative integer", value=seed)
        if not (isinstance(time_limit_s, (int, float)) and math.isfinite(time_limit_s) and time_limit_s > 0):
            raise InvalidArgumentError("time_limit_s", "must be a positive number of seconds", value=time_limit_s)
        t0 = time.perf_counter()
        deadline = Deadline(t0 + time_limit_s)
        say = progress or (lambda msg: log.info("%s", msg))
        run = Run(self, int(seed), deadline, say)
        outcome: dict[str, object] = {}

        def work() -> None:
            try:
                outcome["plan"] = run.execute(t0)
            except BaseException as exc:  # handed to the caller's thread below
                outcome["error"] = exc

        worker = threading.Thread(target=work, name=f"regrasp-plan-{self.scene.name}", daemon=True)
        worker.start()
        try:
            worker.join(max(0.0, deadline.at - time.perf_counter()) + WATCHDOG_SHARE * allowed_overrun_s(time_limit_s))
        finally:
            if worker.is_alive():
                deadline.cancel()  # the stage stops at its next check; its result is dropped
        if "error" in outcome:
            raise outcome["error"]  # type: ignore[misc]
        if "plan" in outcome:
            return outcome["plan"]  # type: ignore[return-value]
        if run.best is not None:  # improve: a plan was found before the stage that ran over
            log.info("plan %s: the deadline passed during %s; returning the best plan found", self.scene.name,
                     run.activity)
            return run.finish(t0, PlanStatus.SOLVED, run.best.segments, None, run.last_task())
        log.warning("plan %s: the deadline passed during %s; returning a timeout", self.scene.name, run.activity)
        return run.finish(t0, PlanStatus.TIMEOUT, (), f"time ran out during {run.activity}: {run.open_work()}")
