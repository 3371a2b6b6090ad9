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

from .analysis import AnalysisSettings, GraspAnalysis, analyze
from .collision import Situation
from .deadline import Deadline, DeadlineExceeded, allowed_overrun_s
from .errors import InvalidArgumentError, KinematicsError
from .foliation.constraints import ConstraintKind, ManifoldConstraint, SupportRegion, object_pose
from .foliation.intersections import IntersectionSampler, IntersectionSettings
from .foliation.records import IntersectionSet
from .geometry import Transform
from .kinematics import cartesian_path, translation
from .motion import MotionPlanner
from .motion import PlannerSettings as MotionSettings
from .perception import ComPredictor, GraspPredictor
from .placements import SUPPORT_MARGIN_M, footprint_from_cloud, obstacle_footprints, placements_clear
from .scene import Scene
from .specs import SceneSpec
from .stages import StageClock
from .straight import object_travel_xy, plan_held_motion
from .task import (Action, ActionKind, CombinedShaping, LiftTorqueShaping, MdpSettings, SlideShaping,
                   make_task_planner)
from .trajectory import PathStatus, Plan, PlanStatus, Segment
from .visibility import occlusion

log = logging.getLogger(__name__)

PlannerName = Literal["regrasp", "direct", "mtg"]
PARTIAL_VIEW = "the camera saw only part of the object"
"""Start of the reason of a plan refused because an obstacle hid part of the object."""
SLIDE_DETOUR_SLACK_M = 0.05
"""Added (m) to a slide's start-to-end distance when its travel is compared with it."""
NO_SEQUENCE = "the task planner has no sequence left"
"""Start of the reason of a plan whose sampled foliations do not connect start and goal."""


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
        run = _Run(self, int(seed), deadline, say)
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
        log.warning("plan %s: the deadline passed during %s; returning a timeout", self.scene.name, run.activity)
        return run.finish(t0, PlanStatus.TIMEOUT, (), f"time ran out during {run.activity}: {run.open_work()}")


@dataclass(eq=False)
class _Level:
    """One rung of the sampling ladder: its intersections, task planner and progress."""

    index: int
    placements: list[Transform]
    sampler: IntersectionSampler | None = None
    inter: IntersectionSet | None = None
    task: object | None = None
    refined: dict[int, Segment] = field(default_factory=dict)
    failures_in_a_row: int = 0
    stalled: bool = False
    proof: str | None = None
    """Why no plan exists over this level's samples (a clock-independent fact)."""
    dead: str | None = None
    """Why the level has nothing more to try, though nothing was proven."""
    cursor: int = 0
    """The direct baseline: the next candidate grasp to try."""
    last_failure: str = ""
    slices: int = 0
    candidates: list | None = None
    """The direct baseline: (start item, goal item, lift, drop) to try, best first."""

    def describe(self) -> str:
        if self.inter is None:
            return f"level {self.index}: intersection sampling not finished"
        s = self.inter.stats
        if not s.pairs_planned and self.sampler is not None and not self.sampler.complete:
            return f"level {self.index} ({len(self.placements)} placements): the reach and width tests were running"
        what = f"level {self.index} ({len(self.placements)} placements, {len(self.inter.grasps)} grasps"
        plans = getattr(getattr(self.task, "stats", None), "plans", 0)
        tail = f", last failure: {self.last_failure}" if self.last_failure else ""
        sampled = "" if self.sampler is None or self.sampler.complete else \
            f", intersection sampling at {s.pairs_examined} of {s.pairs_planned} pairs"
        return f"{what}): {plans} task plans tried{tail}{sampled}"


class _Run:
    """One call of `RegraspPlanner.plan` (all its mutable state)."""

    def __init__(self, owner: RegraspPlanner, seed: int, deadline: Deadline, say: ProgressCallback) -> None:
        self.owner = owner
        self.scene = owner.scene
        self.settings = owner.settings
        # Independent streams: the co-parameters a level samples never depend on how many
        # motion seeds were drawn before it (which depends on the clock).
        self.seeds = np.random.SeedSequence(seed)
        perception_seq, motion_seq = self.seeds.spawn(2)
        self.perception_rng = np.random.default_rng(perception_seq)
        self.rng = np.random.default_rng(motion_seq)  # motion query seeds
        self.deadline = deadline
        self.say = say
        self.data = self.scene.make_data()
        self.motion = MotionPlanner(self.scene, self.settings.motion)  # re-made on the perceived object
        self.motion_queries = 0
        self.stats: dict = {}
        self.clock = StageClock()
        self.activity = "perception"
        self.levels: list[_Level] = []

    def remaining(self) -> float:
        return self.deadline.remaining()

    def level_rng(self, index: int) -> np.random.Generator:
        """The generator of level `index`'s placements and IK (a function of the seed alone)."""
        return np.random.default_rng(np.random.SeedSequence(self.seeds.entropy, spawn_key=(1000 + index,)))

    def open_work(self) -> str:
        """What was still open: one phrase per level not proven empty."""
        parts = [lv.describe() for lv in self.levels if lv.proof is None]
        return "; ".join(parts) if parts else "no grasp or placement examined yet"

    # ---- stages
    def execute(self, t0: float) -> Plan:
        obj = self.scene.object
        try:
            with self.clock("perception"):
                analysis = analyze(self.scene, self.perception_rng, settings=self.settings.perception(),
                                   grasp_predictor=self.owner.grasp_predictor, com_predictor=self.owner.com_predictor,
                                   deadline=self.deadline)
        except DeadlineExceeded as exc:
            return self.finish(t0, PlanStatus.TIMEOUT, (), f"time ran out during {exc.stage}, before any "
                               "grasp or placement was examined")
        self.stats.update(com_estimate=[float(v) for v in analysis.com_object], mass=float(obj.mass),
                          grasps=int(len(analysis.grasps.poses)), high_quality_grasps=int(analysis.high_quality.sum()),
                          perception_time_s={k: round(v, 4) for k, v in analysis.timings_s.items()})
        self.say(f"grasp analysis: {len(analysis.grasps.poses)} grasps, {int(analysis.high_quality.sum())} high-quality")
        # A view that an obstacle cut short predicts nothing that can lift the object.
        hidden = occlusion(self.scene.spec, analysis.object_model, analysis.camera_pose)
        if hidden.partial:
            self.stats["occlusion"] = {"hidden_border_m": round(hidden.hidden_length_m, 4),
                                       "occluders": list(hidden.occluders),
                                       "reveal_direction_xy": [round(float(v), 4) for v in hidden.direction_xy]}
            return self.finish(t0, PlanStatus.INFEASIBLE, (), f"{PARTIAL_VIEW}: {hidden.describe()}; grasps and the "
                               "centre of mass predicted from what is visible cannot be trusted to lift it. Slide it "
                               "into view and look again (regrasp execute does)")
        # From here on the planner knows the object only as perception modelled it
        # (or, for a benchmark's comparison, as the scene's parts say it is).
        if self.settings.object_model == "perceived":
            self.scene = self.scene.with_object(analysis.object_model.spec)
        elif not obj.parts:
            raise InvalidArgumentError("object_model", "'oracle' plans on the true parts, and this scene gives only "
                                       "an observation", value=self.settings.object_model)
        self.motion = MotionPlanner(self.scene, self.settings.motion)
        if len(analysis.grasps.poses) == 0:
            opening = self.scene.robot.gripper.max_opening_m if self.scene.robot.gripper else float("nan")
            return self.finish(t0, PlanStatus.INFEASIBLE, (), "the grasp predictor found no grasp on the object "
                               f"(nothing fits the gripper's {opening * 100:.1f} cm opening with friction "
                               f"{obj.friction})")
        self.activity = "the goal check"
        blocked = self.goal_obstructions()
        if blocked:
            return self.finish(t0, PlanStatus.INFEASIBLE, (), "the goal placement overlaps "
                               f"{', '.join(sorted(blocked))}: the object cannot rest there")
        return self.search(t0, analysis)

    # ---- the ladder of levels
    def search(self, t0: float, analysis: GraspAnalysis) -> Plan:
        """Build and work the levels until a plan, a proof over the whole ladder, or the deadline."""
        ladder = self.settings.densify_rounds + 1
        best: Plan | None = None
        while not self.deadline.expired():
            runnable = [lv for lv in self.levels if lv.task is not None and lv.proof is None and lv.dead is None
                        and not lv.stalled]
            if runnable:
                level = max(runnable, key=lambda lv: lv.index)  # the newest level first
                plan = self.step(t0, level)
                if plan is not None:
                    if not self.settings.improve:
                        return plan
                    best = self.better(best, plan)
                    level.dead = "solved"
                continue
            unfinished = [lv for lv in self.levels if not lv.sampler.complete]
            if unfinished:  # what is sampled so far gave no plan: sample on
                self.sample(analysis, unfinished[0])
                continue
            if len(self.levels) >= ladder and all(lv.proof is not None for lv in self.levels[:ladder]):
                return self.finish(t0, PlanStatus.INFEASIBLE, (), self.infeasible_reason(ladder))
            self.new_level(analysis)
        if best is not None:  # improve: the best plan found, timed at its return
            return self.finish(t0, PlanStatus.SOLVED, best.segments, None, self.last_task())
        return self.finish(t0, PlanStatus.TIMEOUT, (), "no complete plan within the time limit; still open: "
                           f"{self.open_work()}", self.last_task())

    def new_level(self, analysis: GraspAnalysis) -> None:
        """The next level: more placements and grasps, its own generator; its first sampling slice."""
        index = len(self.levels)
        with self.clock("intersections"):
            level = _Level(index, self.level_placements(analysis, index))
        settings = self.level_settings(index)
        prior = self.levels[-1].inter if self.levels else None  # complete: levels are built one after another
        if index:
            self.say(f"level {index}: sampling {settings.max_grasps} grasps over {len(level.placements)} placements")
        with self.clock("intersections"):
            level.sampler = IntersectionSampler(self.scene, analysis.grasps.poses, analysis.high_quality,
                                                analysis.effective_torques, level.placements,
                                                rng=self.level_rng(index), settings=settings, prior=prior)
        self.levels.append(level)
        self.sample(analysis, level)

    def infeasible_reason(self, ladder: int) -> str:
        proofs = list(dict.fromkeys(lv.proof for lv in self.levels[:ladder]))
        last = self.levels[ladder - 1]
        return (f"{'; '.join(proofs)} (every one of {ladder} sampling levels examined in full, the last with "
                f"{len(last.inter.grasps)} grasps and {len(last.placements)} placements)")

    def last_task(self):
        tasks = [lv.task for lv in self.levels if lv.task is not None and lv.task != "direct"]
        return tasks[-1] if tasks else None

    def level_placements(self, analysis: GraspAnalysis, index: int) -> list[Transform]:
        """Level 0: start, goal, near placements, far ones; each later level adds near ones."""
        rng = self.level_rng(index)
        if self.settings.planner == "direct":  # no rearrangement: only the start and the goal matter
            return [self.scene.spec.object.start, self.scene.spec.object.goal]
        if index == 0:
            spec = self.scene.spec
            far = list(analysis.placements[2:2 + self.settings.far_placements])
            return [spec.object.start, spec.object.goal] + self.near_placements(analysis, rng) + far
        return self.levels[index - 1].placements + self.near_placements(analysis, rng)

    def level_settings(self, index: int) -> IntersectionSettings:
        """A fixed effort per level (the ladder's last level's effort for the levels after it)."""
        base, st = self.settings.intersections, self.settings
        e = min(index, st.densify_rounds)
        return replace(base, max_grasps=base.max_grasps * 2 ** e, ik_restarts=base.ik_restarts + st.ik_restarts_step * e,
                       time_limit_s=math.inf, stop_without_start_or_goal=st.planner != "direct")

    def sample(self, analysis: GraspAnalysis, level: _Level) -> None:
        """One slice of the level's sampling; then its proof (complete and no plan possible)
        or its task planner over what is sampled so far."""
        self.activity = f"intersection sampling (level {level.index})"
        with self.clock("intersections"):
            inter = level.sampler.advance(self.deadline,
                                          pairs=self.settings.first_slice_pairs * 2 ** min(level.slices, 20))
        level.slices += 1
        level.inter, level.task, level.refined, level.candidates = inter, None, {}, None
        for lv in self.levels:  # every open level gets another turn with the new samples
            lv.stalled, lv.failures_in_a_row = False, 0
        level.dead = None
        s = inter.stats
        complete = level.sampler.complete
        self.stats["intersections"] = {"placements": len(level.placements), "pairs_tried": s.pairs_tried,
                                       "reachable": len(inter.items), "ik_attempts": s.ik_attempts,
                                       "time_s": round(s.time_s, 3), "budget_exhausted": s.budget_exhausted,
                                       "complete": complete, "reused": s.pairs_reused, "rounds": level.index + 1}
        self.say(f"intersections (level {level.index}): {len(inter.items)} reachable pairs over "
                 f"{len(level.placements)} placements" + ("" if complete else
                                                          f", {s.pairs_examined} of {s.pairs_planned} pairs so far"))
        if self.deadline.expired():
            return
        direct = self.settings.planner == "direct"
        if s.stopped_early:  # complete: the sampler stops early only when it has examined start and goal
            level.proof = f"direct: {s.stopped_early}" if direct else s.stopped_early
            return
        if direct:
            level.candidates = self.direct_candidates(inter)
            if level.candidates:
                level.task = "direct"
            elif complete:
                level.proof = ("direct: no grasp is reachable at the start placement"
                               if not any(i.placement_id == inter.start_placement for i in inter.items) else
                               "direct: no reachable grasp at the start can be lifted there and set down at the goal")
            return
        if not any(i.liftable and i.placement_id == inter.goal_placement for i in inter.items):
            if complete:
                level.proof = "no high-quality grasp is reachable and liftable at the goal placement"
            return
        self.activity = f"building the task MDP (level {level.index})"
        kind = "mtg" if self.settings.planner == "mtg" else "mdp"
        mdp_settings = self.settings.mdp or MdpSettings(shaping=CombinedShaping(
            (SlideShaping(penalty_per_rad=0.5), LiftTorqueShaping(max_holding_torque=self.scene.gripper.max_holding_torque))))
        with self.clock("task_planning"):
            task = make_task_planner(inter, self.scene.q_init, planner=kind, mdp_settings=mdp_settings)
            first = task.next_sequence()
        self.stats["mdp"] = {"states": task.mdp.n_states, "actions": task.mdp.n_actions}
        if not first.solved and not first.actions:
            # structural, before any motion was tried: over complete samples, a proof
            if complete:
                level.proof = f"{NO_SEQUENCE}: {first.reason}"
            return
        level.task = task

    @staticmethod
    def better(best: Plan | None, plan: Plan) -> Plan:
        """The plan with fewer segments, then shorter slides (joint-space path length)."""
        def key(p: Plan) -> tuple[int, float]:
            slides = sum(float(np.abs(np.diff(s.path, axis=0)).sum()) for s in p.segments if s.action == "slide")
            return len(p.segments), slides
        return plan if best is None or key(plan) < key(best) else best

    # ---- working one level
    def step(self, t0: float, level: _Level) -> Plan | None:
        """Work `level` until a plan (returned), it stalls, it is dead, or the deadline."""
        if self.settings.planner == "direct":
            return self.step_direct(t0, level)
        task, inter = level.task, level.inter
        self.activity = f"the task and motion loop (level {level.index})"
        while not self.deadline.expired():
            with self.clock("task_planning"):
                sequence = task.next_sequence()
            if not sequence.actions or not sequence.solved:
                # only after motion failures: not a proof (which failures were seen depends on the clock)
                level.dead = f"no sequence left after motion failures ({sequence.reason})"
                return None
            self.say(f"task plan {task.stats.plans} (level {level.index}): {' '.join(sequence.kinds)}")
            complete = True
            for action in sequence.actions:
                if action.id in level.refined:
                    continue
                if self.deadline.expired():
                    return None
                self.activity = f"a {action.kind.value} motion query (level {level.index})"
                with self.clock("motion"):
                    segment, impossible = self.refine(task.mdp, inter, action)
                if segment is None:
                    with self.clock("task_planning"):
                        task.report(action, False, impossible=impossible)
                    level.last_failure = f"{action.kind.value} {action.id}"
                    self.say(f"  {action.kind.value} {action.id} failed{' (impossible)' if impossible else ''}: "
                             "re-planning")
                    level.failures_in_a_row += 1
                    complete = False
                    break
                with self.clock("task_planning"):
                    task.report(action, True)
                level.failures_in_a_row = 0
                level.refined[action.id] = segment
            if complete:
                with self.clock("motion"):
                    ending = self.place_and_release(task.mdp, inter, sequence.actions[-1])
                segments = [level.refined[a.id] for a in sequence.actions] + ending
                self.stats["level"] = level.index
                return self.finish(t0, PlanStatus.SOLVED, tuple(segments), None, task)
            if level.failures_in_a_row >= self.settings.stall_failures:
                level.stalled = True
                return None
        return None
    def goal_obstructions(self) -> set[str]:
        """Obstacles the object would intersect at its goal (exact geometry; the table is allowed)."""
        checker = self.motion._fresh_checker()
        obj = self.scene.object
        checker.set_object(obj.parts, obj.name)
        checker.place_object(obj.goal)
        checker.set_situation(Situation.GRASPING)  # fingers may touch the object; only object-env matters here
        return {c.second for c in checker.contacts(self.scene.q_init) if c.kind == "object-env"}

    def near_placements(self, analysis: GraspAnalysis, rng: np.random.Generator) -> list[Transform]:
        """Up to `near_placements` clear placements a short slide from the start, drawn from `rng`."""
        spec = self.scene.spec
        start = spec.object.start
        footprint = footprint_from_cloud(analysis.object_cloud, analysis.table_plane)
        obstacles = obstacle_footprints(spec.obstacles)
        st = self.settings
        n = st.near_placements
        if not n:
            return []
        # half slide the predicted centre of mass toward the robot's shoulder (where
        # grasps near it become reachable), half anywhere nearby
        com_world = start[:3, :3] @ analysis.com_object + start[:3, 3]
        base = self.scene.robot_base_xy()
        toward = base - com_world[:2]
        toward /= max(np.linalg.norm(toward), 1e-9)
        k = max(4 * n, 32)
        candidates = []
        for i in range(k):
            T = start.copy()
            if i % 2 == 0:
                d = st.near_radius_m * rng.uniform(0.15, 1.0)
                side = rng.normal(0.0, 0.25) * d
                shift = d * toward + side * np.array([-toward[1], toward[0]])
                yaw = rng.normal(0.0, 0.5 * st.near_yaw_rad)
            else:
                r = st.near_radius_m * math.sqrt(rng.uniform(0.05, 1.0))
                a = rng.uniform(-math.pi, math.pi)
                shift = r * np.array([math.cos(a), math.sin(a)])
                yaw = rng.uniform(-st.near_yaw_rad, st.near_yaw_rad)
            # rotate about the predicted COM, then shift: the slide moves the COM by `shift`
            R = _rz(yaw)
            T[:3, :3] = R @ start[:3, :3]
            com_new = com_world[:2] + shift
            T[:2, 3] = com_new - (R[:2, :2] @ (com_world[:2] - start[:2, 3]))
            candidates.append(T)
        ok = placements_clear(np.array(candidates), footprint, spec.table, obstacles, com_object=analysis.com_object,
                              com_margin_m=st.support_margin_m)
        return [c for c, keep in zip(candidates, ok) if keep][:n]

    def refine(self, mdp, inter: IntersectionSet, action: Action) -> tuple[Segment | None, bool]:
        """The plan segment of one action (a stored intersection motion or a motion query),
        or None and whether the failure is certain to repeat (an invalid start or goal)."""
        grasp = inter.grasps[action.grasp_id]
        start_q = mdp.states[action.start].q
        goal_q = mdp.states[action.goal].q
        placement = inter.placements[action.from_placement]
        item = inter.at(action.grasp_id, action.from_placement)
        limit = min(self.settings.motion_time_limit_s, max(self.remaining(), 1e-3))
        seed = int(self.rng.integers(2**31))
        if action.kind is ActionKind.APPROACH:
            return Segment(mode="regrasp", action="approach", holding=False, path=item.approach,
                           object_pose=placement, grasp=grasp), False
        if action.kind is ActionKind.RELEASE:
            return Segment(mode="regrasp", action="release", holding=False, path=item.approach[::-1].copy(),
                           object_pose=placement, grasp=grasp), False
        if action.kind is ActionKind.LIFT:
            return Segment(mode="transfer", action="lift", holding=True, path=item.lift, object_pose=None,
                           grasp=grasp), False
        self.motion_queries += 1
        if action.kind is ActionKind.TRANSIT:
            result = self.motion.plan(start_q, goal_q, object_pose=placement, situation=Situation.FREE,
                                      time_limit_s=limit, seed=seed)
            mode, name, holding = "regrasp", "transit", False
        elif action.kind is ActionKind.SLIDE:
            # the table carries the object: the predicted COM stays over its top (inset)
            c = ManifoldConstraint.at(ConstraintKind.SLIDE, self.scene.robot, self.data, start_q, grasp,
                                      support=self.slide_support())
            result = plan_held_motion(self.motion, start_q, goal_q, c, held_object=self.scene.object,
                                      situation=Situation.HOLDING_ON_TABLE, time_limit_s=limit, seed=seed)
            mode, name, holding = "slide", "slide", True
        elif action.kind is ActionKind.TRANSFER:
            c = ManifoldConstraint.at(ConstraintKind.UPRIGHT, self.scene.robot, self.data, start_q, grasp)
            result = plan_held_motion(self.motion, start_q, goal_q, c, held_object=self.scene.object,
                                      situation=Situation.HOLDING_LIFTED, time_limit_s=limit, seed=seed)
            mode, name, holding = "transfer", "transfer", True
        else:  # pragma: no cover - ActionKind has no other member
            raise InvalidArgumentError("action", f"unknown action kind {action.kind}")
        if not result.solved:
            log.debug("%s %d: %s (%s)", name, action.id, result.status.value, result.reason)
            return None, result.status in (PathStatus.INVALID_START, PathStatus.INVALID_GOAL)
        if name == "slide" and self.slide_detour(result.path, grasp) > self.settings.max_slide_detour:
            log.debug("slide %d: the object would travel %.2f times its distance (+5 cm): refused", action.id,
                      self.slide_detour(result.path, grasp))
            return None, False
        return Segment(mode=mode, action=name, holding=holding, path=result.path,
                       object_pose=None if holding else placement, grasp=grasp if holding else None), False

    def slide_detour(self, path: np.ndarray, grasp: Transform) -> float:
        """The object's travel in the table plane over (its start-to-end distance + 5 cm)."""
        poses = np.array([object_pose(self.scene.robot, self.data, q, grasp) for q in path])
        ends = float(np.linalg.norm(poses[-1, :2, 3] - poses[0, :2, 3]))
        return object_travel_xy(poses) / (ends + SLIDE_DETOUR_SLACK_M)

    def slide_support(self) -> SupportRegion:
        """The support rule of every slide: the table top inset by `support_margin_m`, for
        the centre of mass the grasp analysis predicted (`stats.com_estimate`)."""
        return SupportRegion.on_table(self.scene.table, self.stats["com_estimate"],
                                      self.settings.support_margin_m)

    def place_and_release(self, mdp, inter: IntersectionSet, last: Action) -> list[Segment]:
        """After the last transfer (or a lift at the goal): straight down, then let go."""
        g, goal = last.grasp_id, inter.goal_placement
        item = inter.at(g, goal)
        grasp = inter.grasps[g]
        return [Segment(mode="transfer", action="place", holding=True, path=item.lift[::-1].copy(),
                        object_pose=None, grasp=grasp),
                Segment(mode="regrasp", action="release", holding=False, path=item.approach[::-1].copy(),
                        object_pose=inter.placements[goal], grasp=grasp)]

    # ---- the direct baseline
    def direct_candidates(self, inter: IntersectionSet) -> list[tuple]:
        """(start item, goal item, lift, drop) per grasp reachable at both, best first (high-quality,
        then least torque): a fixed list for a level's samples."""
        at_start = [i for i in inter.items if i.placement_id == inter.start_placement]
        at_start.sort(key=lambda i: (not inter.high_quality[i.grasp_id], float(inter.torques[i.grasp_id])))
        out = []
        for item in at_start:
            goal_item = inter.at(item.grasp_id, inter.goal_placement)
            if goal_item is None:
                continue
            grasp = inter.grasps[item.grasp_id]
            lift = item.lift if item.lift is not None else self._lift(item.q_grasp, grasp)
            drop = goal_item.lift if goal_item.lift is not None else self._lift(goal_item.q_grasp, grasp)
            if lift is not None and drop is not None:
                out.append((item, goal_item, lift, drop))
        return out

    def step_direct(self, t0: float, level: _Level) -> Plan | None:
        """One pass over the level's candidates: transit to the grasp, carry to the goal."""
        inter = level.inter
        obj = self.scene.object
        self.activity = f"a direct motion query (level {level.index})"
        while level.cursor < len(level.candidates):
            if self.deadline.expired():
                return None
            item, goal_item, lift, drop = level.candidates[level.cursor]
            level.cursor += 1
            grasp = inter.grasps[item.grasp_id]
            self.motion_queries += 1
            with self.clock("motion"):
                transit = self.motion.plan(self.scene.q_init, item.q_pregrasp,
                                           object_pose=inter.placements[inter.start_placement],
                                           situation=Situation.FREE, time_limit_s=self.query_limit(),
                                           seed=int(self.rng.integers(2**31)))
            if not transit.solved:
                level.last_failure = f"transit to grasp {item.grasp_id}"
                continue
            if self.deadline.expired():
                return None
            c = ManifoldConstraint.at(ConstraintKind.UPRIGHT, self.scene.robot, self.data, lift[-1], grasp)
            self.motion_queries += 1
            with self.clock("motion"):
                carry = self.motion.plan(lift[-1], drop[-1], constraint=c, held_object=obj,
                                         situation=Situation.HOLDING_LIFTED, time_limit_s=self.query_limit(),
                                         seed=int(self.rng.integers(2**31)))
            if not carry.solved:
                level.last_failure = f"carry with grasp {item.grasp_id}"
                continue
            start_pose = inter.placements[inter.start_placement]
            segments = (
                Segment(mode="regrasp", action="transit", holding=False, path=transit.path, object_pose=start_pose, grasp=None),
                Segment(mode="regrasp", action="approach", holding=False, path=item.approach, object_pose=start_pose, grasp=grasp),
                Segment(mode="transfer", action="lift", holding=True, path=lift, object_pose=None, grasp=grasp),
                Segment(mode="transfer", action="transfer", holding=True, path=carry.path, object_pose=None, grasp=grasp),
                Segment(mode="transfer", action="place", holding=True, path=drop[::-1].copy(), object_pose=None, grasp=grasp),
                Segment(mode="regrasp", action="release", holding=False, path=goal_item.approach[::-1].copy(),
                        object_pose=inter.placements[inter.goal_placement], grasp=grasp),
            )
            quality = "high" if inter.high_quality[item.grasp_id] else "low"
            self.stats["grasp_quality"] = quality
            self.stats["grasp_torque_nm"] = round(float(inter.torques[item.grasp_id]), 6)
            if quality == "low":
                self.stats["warnings"] = [
                    f"direct: lifted with a low-quality grasp (torque {float(inter.torques[item.grasp_id]):.4f} N·m "
                    f"> limit {self.scene.gripper.max_holding_torque} N·m): the object will swing in the gripper"]
            return self.finish(t0, PlanStatus.SOLVED, segments, None)
        level.cursor = 0  # every candidate failed once: try them again later with new seeds
        level.stalled = True
        return None

    def query_limit(self) -> float:
        return min(self.settings.motion_time_limit_s, max(self.remaining(), 1e-3))

    def _lift(self, q_grasp: np.ndarray, grasp: Transform) -> np.ndarray | None:
        """A straight-up Cartesian lift for a grasp the intersections did not lift (low-quality)."""
        try:
            path = cartesian_path(self.scene.robot, self.data, q_grasp, translation(dz=self.settings.intersections.lift_height_m))
        except KinematicsError:
            return None
        checker = self.motion._fresh_checker()
        checker.set_object(self.scene.object.parts, self.scene.object.name)
        checker.attach_object(grasp)
        from .foliation.constraints import object_width_along  # noqa: PLC0415

        checker.set_gripper_opening(min(object_width_along(self.scene.object.parts, grasp),
                                        self.scene.robot.gripper.max_opening_m if self.scene.robot.gripper else 1.0))
        checker.set_situation(Situation.HOLDING_LIFTED)
        return path if checker.is_path_valid(path[1:]) else None

    # ---- output
    def finish(self, t0: float, status: PlanStatus, segments: tuple[Segment, ...], reason: str | None,
               task=None) -> Plan:
        stats = dict(self.stats)
        stats["planning_time_s"] = round(time.perf_counter() - t0, 4)
        stats["stage_time_s"] = self.clock.breakdown(time.perf_counter() - t0)
        stats["motion_queries"] = self.motion_queries
        stats["task_replans"] = 0 if task is None else int(task.replans)
        stats["planner"] = self.settings.planner
        if status is not PlanStatus.SOLVED:
            segments = ()
        log.info("plan %s: %s in %.2f s%s", self.scene.name, status.value, stats["planning_time_s"],
                 f" ({reason})" if reason else "")
        return Plan(scene=self.scene.name, status=status, joint_names=self.scene.robot.planning_joints,
                    segments=segments, stats=stats, reason=reason)


def _rz(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
