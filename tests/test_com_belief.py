"""The closed loop's centre of mass over several looks.

An oracle-like predictor draws fresh noise on every call: the loop fuses its looks in the
object frame (the object is rigid), and a plan in hand keeps its lift grasp unless the new
look puts it over the holding limit by more than the estimate's own uncertainty; a plan
infeasible for such an estimate is retried after another look. A predictor without a σ
(the geometric one) is judged by its point estimate, as before."""

from __future__ import annotations

import math

import numpy as np
import pytest

from regrasp.analysis import AnalysisSettings
from regrasp.com_belief import BelievedComPredictor, ComBelief, fuses_across_looks
from regrasp.com_uncertainty import ComUncertaintySettings, lever_slack_m
from regrasp.errors import InvalidArgumentError
from regrasp.check import check_plan
from regrasp.execution import RigidSimulation, RunStatus, _lifts_still_hold, _LookEstimates, run
from regrasp.grasps import GRAVITY_M_S2, holding_torques
from regrasp.io import load_scene
from regrasp.perception import OracleComPredictor, PointCloud, TableCompletionComPredictor, true_center_of_mass
from regrasp.planner import RegraspSettings
from regrasp.scene import Scene
from regrasp.trajectory import Segment

from conftest import shared_path
from test_execution import _turned

SIGMA = 0.005
ORACLE = RegraspSettings(analysis=AnalysisSettings(com="oracle", oracle_sigma_m=SIGMA))


def test_the_belief_is_the_mean_of_its_looks_with_sigma_over_root_n():
    belief = ComBelief(0.006)
    belief.add(np.array([0.01, 0.0, 0.02]))
    assert belief.sigma_m == pytest.approx(0.006)
    for com in ([0.03, 0.0, 0.02], [0.02, 0.03, 0.02], [0.02, -0.03, 0.02]):
        belief.add(np.array(com))
    assert belief.looks == 4
    assert np.allclose(belief.estimate, [0.02, 0.0, 0.02])
    assert belief.sigma_m == pytest.approx(0.003)


def test_bad_beliefs_are_refused():
    with pytest.raises(InvalidArgumentError, match="sigma_m"):
        ComBelief(-0.001)
    with pytest.raises(InvalidArgumentError, match="looks"):
        _ = ComBelief(0.005).estimate
    with pytest.raises(InvalidArgumentError, match="com_object"):
        ComBelief(0.005).add(np.array([0.0, np.nan, 0.0]))
    with pytest.raises(InvalidArgumentError, match="object_pose"):
        BelievedComPredictor(np.zeros(3), 0.005)(PointCloud(np.zeros((1, 3))), None)


def test_only_predictors_with_independent_errors_are_fused():
    assert fuses_across_looks(OracleComPredictor(np.zeros(3), rng=np.random.default_rng(0)))
    assert not fuses_across_looks(TableCompletionComPredictor())
    assert not fuses_across_looks(lambda cloud, plane: np.zeros(3))


def test_the_loops_oracle_estimate_shrinks_toward_the_truth_as_the_rigid_object_moves():
    spec = load_scene(shared_path("scenes", "rearrange-hammer-far.json"))
    robot = RigidSimulation(spec, seed=0)
    truth = true_center_of_mass(spec.object)
    estimates = _LookEstimates(spec, robot, ORACLE, None, seed=2)
    view = robot.observe(Scene.from_spec(spec).q_init)
    errors = []
    for k in range(16):
        moved = _turned(spec.object.start, 0.3 * k, (0.01 * k, -0.005 * k))
        robot._pose = moved                              # the object slid there, and was seen where it is
        pose = moved.copy()
        predictor = estimates.at(view, pose)
        assert estimates.at(view, pose) is predictor     # a look's check and its re-plan share one estimate
        assert predictor.sigma_m == pytest.approx(SIGMA / math.sqrt(k + 1))
        world = predictor(PointCloud(view.points, None, view.camera, pose), None)
        com = (world - pose[:3, 3]) @ pose[:3, :3]       # back in the object frame
        errors.append(float(np.linalg.norm(com[:2] - truth[:2])))
    # one look errs by about 1.25 sigma horizontally; sixteen fused, a quarter of that
    assert errors[-1] < 0.6 * SIGMA
    assert np.mean(errors[-4:]) < np.mean(errors[:4])


def test_the_geometric_predictor_is_handed_over_unfused():
    spec = load_scene(shared_path("scenes", "rearrange-hammer-far.json"))
    robot = RigidSimulation(spec, seed=0)
    view = robot.observe(Scene.from_spec(spec).q_init)
    assert _LookEstimates(spec, robot, RegraspSettings(), None, seed=0).at(view, spec.object.start) is None
    own = TableCompletionComPredictor()
    assert _LookEstimates(spec, robot, RegraspSettings(), own, seed=0).at(view, spec.object.start) is own


def test_the_loops_oracle_needs_a_simulated_robot():
    spec = load_scene(shared_path("scenes", "direct-can.json"))

    class Blind:
        def observe(self, q): ...

        def execute(self, segment): ...

    with pytest.raises(InvalidArgumentError, match="oracle"):
        _LookEstimates(spec, Blind(), ORACLE, None, seed=0)


class _Moved:
    """A predictor that puts the COM `shift` (object frame) from the truth, with or without
    a σ: the new look's estimate of a plan in hand."""

    def __init__(self, com_object: np.ndarray, sigma_m: float | None) -> None:
        self.com_object = com_object
        self.sigma_m = sigma_m

    def __call__(self, cloud, plane):
        pose = cloud.object_pose
        return pose[:3, :3] @ self.com_object + pose[:3, 3]


@pytest.fixture(scope="module")
def hammer_look():
    """rearrange-hammer-far at its start, the camera's view of it, and a lift grasp at the
    true COM that closes along the object's y (its lever runs along x)."""
    spec = load_scene(shared_path("scenes", "rearrange-hammer-far.json"))
    scene = Scene.from_spec(spec)
    view = RigidSimulation(spec, seed=0).observe(scene.q_init)
    truth = true_center_of_mass(spec.object)
    grasp = np.eye(4)
    grasp[:3, 3] = truth
    lift = Segment(mode="transfer", action="lift", holding=True, path=scene.q_init[None, :], grasp=grasp)
    return spec, scene, view, truth, lift


def _holds(look, over_m: float, sigma_m: float | None, settings: RegraspSettings = ORACLE) -> bool:
    """Whether the plan keeps its lift when the new look's COM puts the grasp `over_m` of
    lever past the holding limit."""
    spec, scene, view, truth, lift = look
    limit_lever = spec.gripper.max_holding_torque / (spec.object.mass * GRAVITY_M_S2)
    com = truth + np.array([limit_lever + over_m, 0.0, 0.0])
    torques = holding_torques(lift.grasp[None], com, spec.object.mass)
    slack = lever_slack_m(lift.grasp[None], torques, spec.object.mass, spec.gripper.max_holding_torque)
    assert slack[0] == pytest.approx(-over_m, abs=1e-6)   # the setup is what it says
    predictor = BelievedComPredictor(com, sigma_m) if sigma_m is not None else _Moved(com, None)
    return _lifts_still_hold(spec, scene, scene.q_init, spec.object.start, view, [lift], settings, predictor)


def test_a_look_whose_noise_moves_the_com_three_sigma_does_not_overturn_the_plans_lift(hammer_look):
    # the estimate moved by 3 sigma from the one the grasp was chosen with (it had 1.5 sigma
    # of slack): over the limit by 1.5 sigma, within the new estimate's own 2 sigma
    assert _holds(hammer_look, 1.5 * SIGMA, SIGMA)
    # confidently over the limit: re-plan
    assert not _holds(hammer_look, 2.5 * SIGMA, SIGMA)
    # a fused estimate is surer, so it allows less
    assert not _holds(hammer_look, 1.5 * SIGMA, SIGMA / 2)
    # within the limit: kept whatever the sigma
    assert _holds(hammer_look, -0.001, None)


def test_without_a_sigma_the_point_estimate_decides_as_before(hammer_look):
    assert not _holds(hammer_look, 0.001, None)     # the geometric predictor: no allowance
    off = RegraspSettings(analysis=AnalysisSettings(com="oracle", com_uncertainty=ComUncertaintySettings(
        use_sigma=False)))
    assert not _holds(hammer_look, 1.5 * SIGMA, SIGMA, off)


# ----------------------------------------------------------------------------- whole runs

HAMMER_OUTLIER = np.array([0.0114, -0.0129, 0.0020])
"""The oracle's estimate that re-planned rearrange-hammer-far seed 2 into no_plan (a25092a),
from the true COM in the object frame: 1.7 cm in the table plane, 3.4 sigma. With it no
high-quality grasp on the hammer's strip of handle is reachable and liftable at the goal."""


class _Scripted:
    """A predictor with independent errors whose k-th call errs by `offsets[k]` (object
    frame; the last one repeats): a scripted stand-in for unlucky oracle draws."""

    independent_errors = True
    sigma_m = SIGMA

    def __init__(self, truth: np.ndarray, offsets: list[np.ndarray]) -> None:
        self.truth, self.offsets, self.calls = truth, offsets, 0

    def __call__(self, cloud, plane):
        offset = self.offsets[min(self.calls, len(self.offsets) - 1)]
        self.calls += 1
        pose = cloud.object_pose
        return pose[:3, :3] @ (self.truth + offset) + pose[:3, 3]


def _hammer_run(offsets: list[np.ndarray]):
    spec = load_scene(shared_path("scenes", "rearrange-hammer-far.json"))
    predictor = _Scripted(true_center_of_mass(spec.object), offsets)
    report = run(spec, RigidSimulation(spec, seed=0), com_predictor=predictor, seed=0, time_limit_s=300.0)
    return spec, report, predictor


@pytest.mark.slow
def test_an_estimate_that_moves_three_sigma_after_the_slide_does_not_turn_the_run_into_no_plan():
    # every look after the first errs by the outlier: unfused, the look after the slide
    # dropped the plan's lift and the re-plan found nothing (no_plan, at 68a2c25)
    spec, report, predictor = _hammer_run([np.zeros(3), HAMMER_OUTLIER])
    assert report.status == RunStatus.PLACED, report.reason
    assert predictor.calls == 2                       # the first look, and the one after the slide
    assert check_plan(spec, report.executed).ok


@pytest.mark.slow
def test_a_first_estimate_too_unlucky_to_plan_from_is_refined_by_looking_again():
    spec, report, predictor = _hammer_run([HAMMER_OUTLIER, np.zeros(3)])
    assert report.status == RunStatus.PLACED, report.reason
    # unfused, the first plan's infeasible answer ended the run (no_plan, at 68a2c25)
    assert [p.status.value for p in report.plans[:2]] == ["infeasible", "solved"]
    assert predictor.calls >= 2
    assert check_plan(spec, report.executed).ok
