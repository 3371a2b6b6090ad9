"""Closed-loop execution: observe, plan, move, and after every slide look again.

The paper's robot re-perceives after each slide: friction, slip and a first view that
showed only part of the object all change what the best next move is. `run` drives any
`Robot` (a real one, or `RigidSimulation`) through that loop:

1. observe: a segmented cloud of the object and the camera pose;
2. plan: `RegraspPlanner` on a scene that holds only that observation (never the parts);
3. execute the plan's segments in order; after a slide and its release,
4. observe again, register the new view against the last model (`register_planar`) to
   learn where the object really is, and plan again from there (robot where it
   stopped, object where it was seen), until the object is placed, the planner gives
   up, or `max_replans` is spent;
5. after every lift, look at the object in the hand (closing fingers can turn it), and
   after the plan's last release look where it landed: if it lies outside the goal's
   tolerance, plan again from there.

The result is a `RunReport` (FORMATS.md `regrasp.run/1`): `executed` is every segment
commanded, in order, as one `regrasp.plan/1` document a checker can verify whole.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any, Protocol, runtime_checkable

import numpy as np

from .errors import InvalidArgumentError
from .foliation.manifolds import ActionKind
from .geometry import Transform, invert, rotation_angle, wrap_angle, yaw_of
from .kinematics import grasp_pose
from .perception.object_model import build_object_model
from .perception import ComPredictor, GraspPredictor, PointCloud, table_plane_from_spec
from .planner import RegraspPlanner, RegraspSettings
from .perception.registration import register_all_round, register_planar, register_shift, turned_about
from .scene import Scene
from .specs import ObjectObservation, SceneSpec
from .trajectory import Plan, PlanStatus, Segment

log = logging.getLogger(__name__)

__all__ = ["Robot", "RunReport", "RunStatus", "RigidSimulation", "run", "GOAL_TOLERANCE_M", "GOAL_TOLERANCE_RAD"]

GOAL_TOLERANCE_M = 0.01
"""An object within this distance (m) of `object.goal` has been placed (FORMATS.md)."""
GOAL_TOLERANCE_RAD = math.radians(3.0)
"""... and within this yaw (rad)."""
ACCEPT_M = 0.005
"""A re-observed pose within this distance (m) of the plan's is taken as the plan's: the
estimate's own error (about 3 mm) is not a slip, and the plan's bookkeeping allows 5 mm."""
ACCEPT_RAD = math.radians(2.0)
"""... and within this angle (rad)."""
MIN_VIEW_POINTS = 50
"""Fewest object points a look in the hand or at the goal registers (fewer: not judged)."""
WIDE_SEARCH_BELOW = 0.9
"""A look on the table whose registration puts fewer of its points on the model than this
share was fitted near a pose the object no longer has (a slip that turned it further than
the registration's starts reach): it is registered again from starts all the way round."""
WIDE_SEARCH_YAWS_RAD: tuple[float, ...] = tuple(math.radians(d) for d in range(30, 360, 30))
"""Turns (about the view's centre) of the expected pose that the wide search starts from."""
WIDE_SEARCH_POINTS = 300
"""About this many of the view's points take part in the wide search's starts (each start
is a whole registration); the best is then refined on the whole view."""
WIDE_TIE_FRACTION = 0.01
"""A wide-search fit must explain this much more of the view to replace the near one."""
YAW_SURE_MARGIN = 0.03
"""A look in the hand tells the object's yaw when its fit puts at least this much more of
the view on the model than any turn 45° or more from it (`PlanarFit.yaw_margin`); a level
grasp then keeps that yaw to where the object lands."""
LEVEL_CLOSING_Z = 0.2
"""A grasp whose closing axis (world) has at most this vertical component holds the
object on a level line: a slip between its pads turns the object about that line or
moves it in the pads' plane, and neither changes the yaw it is set down with."""


class RunStatus:
    """`regrasp.run/1` status values."""

    PLACED = "placed"
    DROPPED = "dropped"
    MISSED = "missed"
    NO_PLAN = "no_plan"
    ERROR = "error"


@runtime_checkable
class Robot(Protocol):
    """What the loop drives. `observe` returns what the camera sees now; `execute` runs
    one commanded segment to its end (raise `RegraspError` if it cannot).

    A simulator may also offer `true_object_pose()` and `in_hand_tilt_rad()`, which the
    report then uses (a real robot cannot know them; the report falls back to the last
    observation's estimate and leaves the tilt out).
    """

    def observe(self, q: np.ndarray) -> ObjectObservation: ...

    def execute(self, segment: Segment) -> None: ...


@dataclass(frozen=True, kw_only=True, eq=False)
class RunReport:
    """A `regrasp.run/1` document: what happened when a scene was executed."""

    scene: str
    status: str
    physics: bool
    observations: int
    replans: int
    executed: Plan
    object_final: Transform | None
    goal_error: dict[str, float] | None
    max_tilt_in_hand_rad: float | None
    dropped: bool
    reason: str | None = None
    plans: tuple[Plan, ...] = ()
    stats: dict[str, Any] = field(default_factory=dict)


def run(spec: SceneSpec, robot: Robot, *, settings: RegraspSettings = RegraspSettings(),
        grasp_predictor: GraspPredictor | None = None, com_predictor: ComPredictor | None = None,
        seed: int = 0, time_limit_s: float = 120.0, max_replans: int = 4,
        progress: Callable[[str], None] | None = None) -> RunReport:
    """Observe, plan, execute and re-plan after every slide, on `robot`.

    `time_limit_s` bounds all planning together (the plans and the looks' registrations;
    not the robot's motions or its camera, `_RobotTime`); each plan gets what is left. The
    same seed gives the same run (for a deterministic robot).
    """
    if not isinstance(robot, Robot):
        raise InvalidArgumentError("robot", "must have observe(q) and execute(segment) methods",
                                   value=type(robot).__name__)
    if not isinstance(max_replans, int) or isinstance(max_replans, bool) or not 0 <= max_replans <= 100:
        raise InvalidArgumentError("max_replans", "must be an integer in [0, 100]", value=max_replans)
    if not (isinstance(time_limit_s, (int, float)) and math.isfinite(time_limit_s) and time_limit_s > 0):
        raise InvalidArgumentError("time_limit_s", "must be a positive number of seconds", value=time_limit_s)
    say = progress or (lambda msg: log.info("%s", msg))
    timed = _RobotTime(robot)
    started = time.perf_counter()

    def planning_left() -> float:
        """Seconds of the planning budget left: the wall time since the start less the robot's."""
        return time_limit_s - (time.perf_counter() - started - timed.spent_s)
    scene = Scene.from_spec(spec)
    data = scene.make_data()
    plane = table_plane_from_spec(spec.table)
    names = scene.robot.planning_joints
    q = scene.q_init.copy()
    pose = spec.object.start.copy()            # the goal's frame, as the robot believes it lies
    view = _observation(timed, q)
    observations = 1
    executed: list[Segment] = []
    plans: list[Plan] = []
    jumps: list[int] = []                      # executed segments whose object_pose a look moved off the plan
    last_lift_com: list[float] | None = None
    queue: list[Segment] = []                  # what is left of the plan being executed
    reaches_goal = False                       # whether that plan ends at the goal (a reveal does not)
    delivered = False                          # a plan set the object down at its goal (a look may have missed it)
    landing: Transform | None = None           # where the object will land, as the look in the hand saw it
    held_as_planned = False                    # the last look in the hand saw the object on its planned grasp
    hand_tells_yaw = False                     # ... and its view told the object's yaw (`YAW_SURE_MARGIN`)

    reference: tuple[ObjectObservation, Transform, object] | None = None
    estimates = _LookEstimates(spec, robot, settings, com_predictor, seed)

    def reference_model():
        """The object model of the last view, which new views register against: built once per
        (view, pose), not once per look (a lift, a release and a slide may all look at it)."""
        nonlocal reference
        if reference is None or reference[0] is not view or reference[1] is not pose:
            reference = (view, pose, _model(spec, view, pose, plane, settings))
        return reference[2]

    def finish(status: str | None, reason: str | None) -> RunReport:
        return _report(spec, robot, status, executed, plans, observations, pose, last_lift_com, reason, names, jumps)

    while True:
        if not queue:
            if reaches_goal:
                return finish(None, None)
            if len(plans) > max_replans:
                return finish(None if delivered else RunStatus.NO_PLAN, f"still not placed after {max_replans} re-plans")
            remaining = planning_left()
            if remaining <= 0:
                return finish(None if delivered else RunStatus.NO_PLAN,
                              "the run's time limit was spent before the object was placed")
            attempt = len(plans)
            current = _believed_scene(spec, scene, q, pose, view)
            com = estimates.at(view, pose)
            planner = RegraspPlanner(current, grasp_predictor=grasp_predictor, com_predictor=com, settings=settings)
            plan = planner.plan(seed=seed + attempt, time_limit_s=remaining)
            reaches_goal = plan.status is PlanStatus.SOLVED
            hidden = plan.stats.get("occlusion")
            if plan.status is PlanStatus.INFEASIBLE and hidden:
                say(f"plan {attempt + 1}: the view is partial ({', '.join(hidden['occluders'])} in the way): "
                    "planning a slide that shows the rest")
                from .reveal import plan_reveal  # noqa: PLC0415 - reveal imports the planner

                plan = plan_reveal(current, np.asarray(hidden["reveal_direction_xy"]), settings=settings,
                                   grasp_predictor=grasp_predictor, com_predictor=com, seed=seed + attempt,
                                   time_limit_s=max(1e-3, planning_left()))
            plans.append(plan)
            say(f"plan {attempt + 1}: {plan.status.value}" + (f" ({plan.reason})" if plan.reason else ""))
            if (plan.status is PlanStatus.INFEASIBLE and not hidden and estimates.fused
                    and len(plans) <= max_replans and planning_left() > 0):
                # a fused estimate gets surer with every look: a plan infeasible for an
                # unlucky estimate (one 3-sigma draw) may be feasible for the next one
                say(f"plan {attempt + 1} is infeasible for a COM estimate of {1000 * estimates.sigma_m:.1f} mm "
                    "sigma: looking again to refine it")
                view = _observation(timed, q)
                observations += 1
                continue
            if plan.status is not PlanStatus.SOLVED:
                return finish(None if delivered else RunStatus.NO_PLAN, plan.reason or plan.status.value)
            if any(seg.action == ActionKind.LIFT for seg in plan.segments):
                last_lift_com = list(plan.stats.get("com_estimate", []))
            queue = list(plan.segments)
        segment = queue.pop(0)
        previous = executed[-1].action if executed else None
        timed.execute(segment)
        q = segment.path[-1].copy()
        if segment.action == ActionKind.LIFT and previous == ActionKind.APPROACH:
            # look at the object in the hand: closing fingers can turn it (flat pads that did
            # not meet its faces flush), and the rest of the plan carries it as planned
            executed.append(segment)
            hand = grasp_pose(scene.robot, data, q)
            held = hand @ invert(segment.grasp)
            in_hand = _observation(timed, q)
            observations += 1
            fit = _register_in_hand(reference_model(), in_hand, held)
            seen = None if fit is None else fit.pose
            shift, turn = _offset(seen, held) if seen is not None else (0.0, 0.0)
            held_as_planned = seen is not None and shift <= ACCEPT_M and turn <= ACCEPT_RAD
            hand_tells_yaw = fit is not None and (fit.yaw_margin or 0.0) >= YAW_SURE_MARGIN
            if shift > ACCEPT_M or turn > ACCEPT_RAD:
                landing = _landing(scene, data, hand, seen, queue)
                say(f"the object sits {shift * 1000:.1f} mm / {math.degrees(turn):.1f} deg off the planned grasp in "
                    "the hand" + ("" if landing is None else ": it will be looked at where it lands"))
            continue
        if segment.action == ActionKind.RELEASE and previous == ActionKind.PLACE and not queue and reaches_goal:
            # look where the plan left the object: it may have moved in the hand on the way
            model = reference_model()
            last = _observation(timed, q)
            observations += 1
            level = _level_grasp(segment.object_pose, segment.grasp)
            if level and held_as_planned:
                fit = _landing_shift(model, last, segment.object_pose)
            elif level and landing is not None and hand_tells_yaw:
                fit = _landing_near(model, last, landing)
            else:
                fit = _landing_fit(model, last, segment.object_pose, landing)
            miss = _offset(fit, segment.object_pose) if fit is not None else (0.0, 0.0)
            landing, held_as_planned, hand_tells_yaw = None, False, False
            if miss[0] <= GOAL_TOLERANCE_M and miss[1] <= GOAL_TOLERANCE_RAD:
                executed.append(segment)
                continue
            say(f"the object was placed {miss[0] * 1000:.1f} mm / {math.degrees(miss[1]):.1f} deg from its goal: "
                "planning again from where it lies")
            jumps.append(len(executed))
            executed.append(replace(segment, object_pose=fit))
            view, pose, reaches_goal, delivered = last, fit, False, True
            continue
        if not (segment.action == ActionKind.RELEASE and previous == ActionKind.SLIDE):
            executed.append(segment)
            continue
        # look where the slide left the object
        expected = segment.object_pose
        model = reference_model()
        view = _observation(timed, q)
        observations += 1
        fit = _register_on_table(model, view, expected).pose
        shift, turn = _offset(fit, expected)
        on_plan = shift <= ACCEPT_M and turn <= ACCEPT_RAD
        pose = expected.copy() if on_plan else fit
        if not on_plan:
            jumps.append(len(executed))
            say(f"after the slide the object is {shift * 1000:.1f} mm / {math.degrees(turn):.1f} deg from the plan")
        executed.append(replace(segment, object_pose=pose))
        if queue and not (on_plan and _lifts_still_hold(spec, scene, q, pose, view, queue, settings,
                                                        estimates.at(view, pose))):
            queue = []
            reaches_goal = False


def _model(spec: SceneSpec, view: ObjectObservation, pose: Transform, plane, settings: RegraspSettings):
    """The object model of the last view, which a new view is registered against."""
    return build_object_model(_cloud(view, pose), plane, pose, name=spec.object.name, mass_kg=spec.object.mass,
                              friction=spec.object.friction, settings=settings.analysis.object_model)


def _register(model, view: ObjectObservation, initial: Transform, *, on_table: bool = False):
    """The registration (`PlanarFit`) of the object in `view` (`_register_on_table` for a
    look at it resting), or None when the camera sees too little of it to tell (it fell out
    of view)."""
    if len(view.points) < MIN_VIEW_POINTS:
        return None
    return _register_on_table(model, view, initial) if on_table else register_planar(model, view.points, initial)


def _register_in_hand(model, view: ObjectObservation, held: Transform):
    """The registration (`PlanarFit`, with its `yaw_margin`) of the look at the object in
    the hand, searched all the way round in yaw (`register_all_round`), or None when the
    camera sees too little of it.

    Why all round: closing pads that meet a face at an angle turn the object until it
    sits flush, by as much as that angle, while the near search keeps a yaw within about
    16° of the planned grasp; and what the look sees here is carried to where the object
    lands (`_landing`)."""
    if len(view.points) < MIN_VIEW_POINTS:
        return None
    return register_all_round(model, view.points, held)


def _register_on_table(model, view: ObjectObservation, expected: Transform):
    """The registration (`PlanarFit`) of a look at the object resting on the table, from
    `expected`; when that fit leaves much of the view off the model, also from `expected`
    turned all the way round about the view's centre, keeping the fit that explains the
    most of the view (the near one unless another explains clearly more).

    Why: the registration searches near `expected` (within about 16°). A caliper that
    slipped in the hand during a slide lay 140° from where the plan put it
    (benchmarks/results/table1 seed 2); the near fit was 10 cm off, the re-plan grasped
    the caliper where it was not, and the gripper closed across 12 cm of it."""
    fit = register_planar(model, view.points, expected)
    if fit.inlier_fraction >= WIDE_SEARCH_BELOW:
        return fit
    centre = view.points[:, :2].mean(axis=0)
    sparse = view.points[::max(1, len(view.points) // WIDE_SEARCH_POINTS)]  # the search on a sparse view...
    coarse = []
    for yaw in WIDE_SEARCH_YAWS_RAD:
        coarse.append(register_planar(model, sparse, turned_about(expected, centre, yaw)))
    other = register_planar(model, view.points, max(coarse, key=lambda f: f.inlier_fraction).pose)  # ...refined
    if other.inlier_fraction <= fit.inlier_fraction + WIDE_TIE_FRACTION:
        return fit
    log.info("a wide search re-registered the look: %.0f%% of the view on the model instead of %.0f%%",
             100 * other.inlier_fraction, 100 * fit.inlier_fraction)
    return other


def _landing_fit(model, view: ObjectObservation, planned: Transform, landing: Transform | None) -> Transform | None:
    """Where the look after the plan's last release sees the object: registered from the
    plan's pose and from where the look in the hand said it would land. The landing fit
    wins only when it explains clearly more of the view (a look in the air is rougher
    than one on the table): a can fits at every yaw, and the look in the hand, which
    cannot see a can's yaw either, had it turned 6.5° (random-can, seed 0), so the fit of
    least RMS "saw" the can placed off its goal and the loop spent the run re-planning."""
    near = _register(model, view, planned, on_table=True)
    other = None if landing is None else _register(model, view, landing, on_table=True)
    if near is None or (other is not None and other.inlier_fraction > near.inlier_fraction + WIDE_TIE_FRACTION):
        near = other
    return None if near is None else near.pose


def _landing_near(model, view: ObjectObservation, landing: Transform) -> Transform | None:
    """Where the look after the plan's last release sees an object that a level closing
    line held and the look in the hand saw turned on its grasp, telling the yaw
    (`YAW_SURE_MARGIN`): registered near where that look said it would land, and nowhere
    else (no start at the plan's pose, no wide search).

    Why: the hand kept the yaw it was seen with, to within what that look could tell
    (about 5° for a dispenser: a round body, a small nozzle), and the search near it
    settles on the view's own yaw. The look on the table alone cannot tell it: a model
    from one earlier view fits a view from another side best at the wrong yaw (a
    dispenser the pads had turned 31°: 88 % of the view on the model 64° and 131° from
    the truth, 85 % at it; random-dispenser seed 1, Table I, placed 1.09 rad off its goal
    after four re-plans)."""
    fit = _register(model, view, landing)
    return None if fit is None else fit.pose


def _level_grasp(pose: Transform, grasp: Transform | None) -> bool:
    """Whether `grasp` on the object at `pose` closes along a level line (`LEVEL_CLOSING_Z`)."""
    return grasp is not None and abs(float((pose[:3, :3] @ grasp[:3, 1])[2])) <= LEVEL_CLOSING_Z


def _landing_shift(model, view: ObjectObservation, planned: Transform) -> Transform | None:
    """Where the look after the plan's last release sees an object that the look in the
    hand saw on its planned grasp, held on a level closing line: at the plan's yaw (the
    hand fixed it: `LEVEL_CLOSING_Z`), shifted to where the view lies.

    Why not the camera's yaw: the model is one earlier view, and a fit leans toward
    showing the model's seen side to the camera. A dispenser (a round body, a small
    nozzle) set down on its goal fitted 16° off near the plan's pose and 103° off in the
    wide search (random-dispenser seed 2, Table I); a can, whose yaw no view can tell,
    fitted 6.3° off (random-can seed 0). Both times the loop re-planned a placed object,
    and the re-plan turned it off its goal by what the look had misread."""
    if len(view.points) < MIN_VIEW_POINTS:
        return None
    return register_shift(model, view.points, planned).pose


def _landing(scene: Scene, data, hand: Transform, seen: Transform, rest: list[Segment]) -> Transform | None:
    """Where the rest of the plan will set the object down, carrying it as it was seen in
    the hand (`seen`, with the hand at `hand`); None when the rest does not place it."""
    place = next((s for s in rest if s.action == ActionKind.PLACE), None)
    if place is None:
        return None
    return grasp_pose(scene.robot, data, place.path[-1]) @ invert(hand) @ seen


def _offset(fit: Transform, expected: Transform) -> tuple[float, float]:
    """How far (m, in the table plane) and how much (rad) a registered pose lies from the expected one."""
    return float(np.linalg.norm(fit[:2, 3] - expected[:2, 3])), rotation_angle(expected[:3, :3].T @ fit[:3, :3])


def _lifts_still_hold(spec: SceneSpec, scene: Scene, q: np.ndarray, pose: Transform, view: ObjectObservation,
                      rest: list[Segment], settings: RegraspSettings, com_predictor: ComPredictor | None) -> bool:
    """Whether the rest of the plan still holds after the new look: the object is where
    the plan put it (the caller checks) and every grasp it will lift with is still
    high-quality for the centre of mass predicted from the new view, or over the limit by
    less than that prediction's own uncertainty (`_lift_allowance_m`).

    Why the allowance: the plan chose its grasp with the last look's estimate; a new
    estimate whose noise moves it a little (the oracle's σ) must not overturn that plan,
    only one that puts the grasp over the limit with confidence. Without a known σ (the
    geometric predictor) the allowance is 0 and the test is the point estimate's."""
    from .analysis import default_com_predictor  # noqa: PLC0415
    from .com_uncertainty import lever_slack_m  # noqa: PLC0415
    from .grasps import holding_torques, is_high_quality  # noqa: PLC0415

    lifts = [seg.grasp for seg in rest if seg.action == ActionKind.LIFT]
    if not lifts:
        return True
    believed = scene.with_object(_believed_scene(spec, scene, q, pose, view).object)  # no second robot build
    predictor = com_predictor or default_com_predictor(believed, settings.analysis, np.random.default_rng(0))
    com_world = np.asarray(predictor(_cloud(view, pose), table_plane_from_spec(spec.table)), dtype=float)
    com = (com_world - pose[:3, 3]) @ pose[:3, :3]
    torques = holding_torques(np.array(lifts), com, spec.object.mass)
    limit = spec.gripper.max_holding_torque
    if bool(is_high_quality(torques, limit).all()):
        return True
    allowance = _lift_allowance_m(predictor, settings)
    slack = lever_slack_m(np.array(lifts), torques, spec.object.mass, limit)
    kept = allowance > 0 and bool((slack >= -allowance).all())
    log.info("a lift grasp is over the holding limit for the new look's COM by %.1f mm of lever: %s (the "
             "estimate's allowance is %.1f mm)", -1000 * float(slack.min()), "kept" if kept else "re-planning",
             1000 * allowance)
    return kept


def _lift_allowance_m(com_predictor: ComPredictor, settings: RegraspSettings) -> float:
    """How far (m) a new look's COM may move a planned lift grasp past the holding limit,
    as lever, before the plan is dropped: `quality_k` times the estimate's horizontal σ
    (the σ a predictor reports, or a fused estimate's), 0 when it has none or σ is
    switched off (`ComUncertaintySettings.use_sigma`)."""
    from .com_belief import BelievedComPredictor  # noqa: PLC0415
    from .com_uncertainty import reported_sigma  # noqa: PLC0415

    uncertainty = settings.analysis.com_uncertainty
    sigma = reported_sigma(com_predictor)
    if sigma is None and isinstance(com_predictor, BelievedComPredictor):
        sigma = com_predictor.sigma_m
    if sigma is None or not uncertainty.use_sigma:
        return 0.0
    return float(uncertainty.quality_k * sigma)


class _LookEstimates:
    """The COM predictor the loop plans and checks each look with.

    A predictor whose error is drawn anew on each call (the oracle, or one that says
    `independent_errors`) is asked once per look and its answers are fused in the object
    frame (`regrasp.com_belief`): the plan and the check of a look use the mean of every
    look so far. Any other predictor (None: the settings' default, the geometric one) is
    handed over as it is, as before."""

    def __init__(self, spec: SceneSpec, robot: Robot, settings: RegraspSettings,
                 com_predictor: ComPredictor | None, seed: int) -> None:
        from .com_belief import ComBelief, fuses_across_looks  # noqa: PLC0415

        self._spec, self._robot, self._given = spec, robot, com_predictor
        self._oracle = com_predictor is None and settings.analysis.com == "oracle"
        if self._oracle and (not callable(getattr(robot, "true_object_pose", None)) or not spec.object.parts):
            raise InvalidArgumentError("com", "'oracle' needs a simulated robot and a scene with the object's parts",
                                       value=settings.analysis.com)
        self._oracle_sigma_m = settings.analysis.oracle_sigma_m
        self._rng = np.random.default_rng(seed)    # the oracle's draws, one per look
        fused = self._oracle or fuses_across_looks(com_predictor)
        sigma = self._oracle_sigma_m if self._oracle else getattr(com_predictor, "sigma_m", 0.0)
        self._belief = ComBelief(float(sigma)) if fused else None
        self._last: tuple[ObjectObservation, Transform, ComPredictor] | None = None

    @property
    def fused(self) -> bool:
        """Whether the estimates are fused (another look makes them surer)."""
        return self._belief is not None

    @property
    def sigma_m(self) -> float | None:
        """The fused estimate's per-axis σ (m); None when not fused or before the first look."""
        return None if self._belief is None or self._belief.looks == 0 else self._belief.sigma_m

    def at(self, view: ObjectObservation, pose: Transform) -> ComPredictor | None:
        """The predictor for the look `view` of the object believed at `pose` (the same
        one for a look's check and its re-plan)."""
        if self._belief is None:
            return self._given
        if self._last is not None and self._last[0] is view and self._last[1] is pose:
            return self._last[2]
        from .com_belief import BelievedComPredictor  # noqa: PLC0415

        frame = _resting_frame(self._spec, pose)
        plane = table_plane_from_spec(self._spec.table)
        cloud = _cloud(view, frame)
        estimate = (self._oracle_at_truth() if self._oracle else self._given)(cloud, plane)
        self._belief.add((np.asarray(estimate, dtype=float) - frame[:3, 3]) @ frame[:3, :3])
        predictor = BelievedComPredictor(self._belief.estimate, self._belief.sigma_m)
        log.info("COM of look %d (object frame): %s, sigma %.1f mm", self._belief.looks,
                 np.round(predictor.com_object, 4).tolist(), 1000 * predictor.sigma_m)
        self._last = (view, pose, predictor)
        return predictor

    def _oracle_at_truth(self) -> ComPredictor:
        """The oracle for this look: the truth where the object really is now (only a
        simulator knows it), with the run's noise stream."""
        from .perception import OracleComPredictor, true_center_of_mass  # noqa: PLC0415

        truth = np.asarray(self._robot.true_object_pose(), dtype=float)
        com_world = truth[:3, :3] @ true_center_of_mass(self._spec.object) + truth[:3, 3]
        return OracleComPredictor(com_world, self._oracle_sigma_m, rng=self._rng)


class _RobotTime:
    """The loop's robot, timed: the seconds its motions and its camera take (`spent_s`)
    are the robot's, not the planner's, and do not count against the run's planning budget.

    Why: a plan executed in physics takes longer on the clock than it does to plan (a
    MuJoCo run of the whole Fetch at a loaded machine's pace), and counting it cut short
    runs whose planning had used a fraction of its budget; the baseline, which plans once
    and then executes, never paid it."""

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        self.spent_s = 0.0

    def observe(self, q: np.ndarray) -> ObjectObservation:
        return self._timed(self.robot.observe, q)

    def execute(self, segment: Segment) -> None:
        self._timed(self.robot.execute, segment)

    def _timed(self, call, argument):
        start = time.perf_counter()
        try:
            return call(argument)
        finally:
            self.spent_s += time.perf_counter() - start


def _observation(robot: Robot | _RobotTime, q: np.ndarray) -> ObjectObservation:
    view = robot.observe(q.copy())
    if not isinstance(view, ObjectObservation):
        raise InvalidArgumentError("robot.observe", "must return an ObjectObservation (points and camera pose)",
                                   value=type(view).__name__)
    return view


def _cloud(view: ObjectObservation, pose: Transform) -> PointCloud:
    return PointCloud(view.points, None, view.camera, pose)


def _believed_scene(spec: SceneSpec, scene: Scene, q: np.ndarray, pose: Transform,
                    view: ObjectObservation) -> SceneSpec:
    """The scene as the robot knows it now: itself at `q`, the object seen in `view` at
    `pose` (the goal's frame), its true parts left out."""
    q_map = dict(zip(scene.robot.planning_joints, (float(v) for v in q)))
    robot = replace(spec.robot, q_init={**dict(spec.robot.q_init or {}), **q_map})
    obj = replace(spec.object, parts=(), observation=view, mass_kg=spec.object.mass,
                  start=_resting_frame(spec, pose))
    return replace(spec, robot=robot, object=obj)


def _resting_frame(spec: SceneSpec, pose: Transform) -> Transform:
    """The object frame the planner is given for an object believed at `pose`: resting on the table top."""
    rest = pose.copy()
    rest[2, 3] = spec.object.start[2, 3]
    return rest


def _report(spec: SceneSpec, robot: Robot, status: str | None, executed: list[Segment], plans: list[Plan],
            observations: int, believed: Transform, com: list[float] | None, reason: str | None,
            joint_names: tuple[str, ...], jumps: list[int]) -> RunReport:
    truth = getattr(robot, "true_object_pose", None)
    final = np.asarray(truth(), dtype=float) if callable(truth) else believed
    tilt_fn = getattr(robot, "in_hand_tilt_rad", None)
    tilt = float(tilt_fn()) if callable(tilt_fn) else None
    dropped_fn = getattr(robot, "dropped", None)
    dropped = bool(dropped_fn()) if callable(dropped_fn) else False
    goal = spec.object.goal
    # FORMATS: the distance and the yaw from the goal; a round object that rolled about its
    # own axis on the way down lies at the goal all the same
    error = {"xyz_m": round(float(np.linalg.norm(final[:3, 3] - goal[:3, 3])), 6),
             "yaw_rad": round(abs(wrap_angle(yaw_of(final) - yaw_of(goal))), 6)}
    if status is None:
        placed = error["xyz_m"] <= GOAL_TOLERANCE_M and error["yaw_rad"] <= GOAL_TOLERANCE_RAD
        status = RunStatus.DROPPED if dropped else (RunStatus.PLACED if placed else RunStatus.MISSED)
    stats: dict[str, Any] = {
        "planning_time_s": round(sum(float(p.stats.get("planning_time_s", 0.0)) for p in plans), 4),
        "task_replans": sum(int(p.stats.get("task_replans", 0)) for p in plans),
        "motion_queries": sum(int(p.stats.get("motion_queries", 0)) for p in plans),
        "mass": float(spec.object.mass)}
    if com is not None:
        stats["com_estimate"] = com
    if jumps:
        stats["observed_jumps"] = list(jumps)
    # every commanded segment, whatever became of the run; an unsolved run's document
    # takes the last plan's verdict and says why
    solved = status in (RunStatus.PLACED, RunStatus.MISSED, RunStatus.DROPPED) and bool(executed)
    verdict = PlanStatus.SOLVED if solved else (plans[-1].status if plans and plans[-1].status is not PlanStatus.SOLVED
                                                 else PlanStatus.TIMEOUT)
    plan = Plan(scene=spec.name, status=verdict, joint_names=joint_names, segments=tuple(executed), stats=stats,
                reason=None if solved else reason)
    return RunReport(scene=spec.name, status=status, physics=bool(getattr(robot, "physics", False)),
                     observations=observations, replans=max(0, len(plans) - 1), executed=plan,
                     object_final=final, goal_error=error, max_tilt_in_hand_rad=tilt, dropped=dropped,
                     reason=reason, plans=tuple(plans), stats=stats)


# ----------------------------------------------------------------------------- a simulated robot


class RigidSimulation:
    """A robot simulated without physics: the object moves rigidly with the hand while it
    is held (FORMATS.md's holding rule), stays where it is let go, and a slide may end
    with a seeded slip (`slip_m` and `slip_rad`, standard deviations in the table plane).
    The head camera is rendered on the true parts wherever the object really is.

    `physics` is False: the report's tilt in the hand is 0 by construction.
    """

    physics = False

    def __init__(self, spec: SceneSpec, *, seed: int = 0, slip_m: float = 0.0, slip_rad: float = 0.0) -> None:
        if not spec.object.parts:
            raise InvalidArgumentError("spec", "a simulation needs the object's true parts (a scene with parts)")
        for name, value in (("slip_m", slip_m), ("slip_rad", slip_rad)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and 0 <= value <= 0.2):
                raise InvalidArgumentError(name, "must be a standard deviation in [0, 0.2]", value=value)
        self.spec = spec
        self.scene = Scene.from_spec(spec)
        self._data = self.scene.make_data()
        self._rng = np.random.default_rng(seed)
        self._slip = (float(slip_m), float(slip_rad))
        self._pose = spec.object.start.copy()
        self._in_hand: Transform | None = None      # object frame in the grasp frame while held

    def true_object_pose(self) -> Transform:
        return self._pose.copy()

    def in_hand_tilt_rad(self) -> float:
        return 0.0

    def dropped(self) -> bool:
        return False

    def observe(self, q: np.ndarray) -> ObjectObservation:
        from .analysis import observe  # noqa: PLC0415

        camera, cloud, _ = observe(self.scene, self._rng, object_pose=self._pose, q=np.asarray(q, dtype=float))
        return ObjectObservation(points=cloud.points, camera=camera)

    def execute(self, segment: Segment) -> None:
        if not segment.holding:
            self._in_hand = None
            return
        if self._in_hand is None:  # the fingers close on the object wherever it really is
            self._in_hand = invert(grasp_pose(self.scene.robot, self._data, segment.path[0])) @ self._pose
        self._pose = grasp_pose(self.scene.robot, self._data, segment.path[-1]) @ self._in_hand
        if segment.action == ActionKind.SLIDE and any(self._slip):
            dx, dy = self._rng.normal(0.0, self._slip[0], 2)
            dyaw = float(self._rng.normal(0.0, self._slip[1]))
            c, s = math.cos(dyaw), math.sin(dyaw)
            slipped = self._pose.copy()
            slipped[:3, :3] = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ self._pose[:3, :3]
            slipped[0, 3] += dx
            slipped[1, 3] += dy
            self._pose = slipped
            self._in_hand = invert(grasp_pose(self.scene.robot, self._data, segment.path[-1])) @ self._pose
        if segment.action == ActionKind.PLACE:  # it comes to rest on the table top, upright
            self._pose = _resting(self._pose, self.spec.table.top_height)


def _resting(pose: Transform, top: float) -> Transform:
    yaw = math.atan2(pose[1, 0], pose[0, 0])
    c, s = math.cos(yaw), math.sin(yaw)
    out = np.eye(4)
    out[:3, :3] = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    out[:2, 3] = pose[:2, 3]
    out[2, 3] = top
    return out
