"""A COM predictor's reported σ: the support margin it sets, the quality disc it makes the
grasps hold over, and that a predictor without σ changes nothing."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from regrasp.analysis import AnalysisSettings, analyze
from regrasp.com_uncertainty import (ComUncertaintySettings, lever_slack_m, reported_sigma, robust_high_quality,
                                     robust_radius, support_margin)
from regrasp.errors import InvalidArgumentError
from regrasp.foliation.constraints import SupportRegion, object_pose
from regrasp.grasps import GRAVITY_M_S2, holding_torques
from regrasp.perception import TableCompletionComPredictor
from regrasp.placements import SUPPORT_MARGIN_M
from regrasp.planner import RegraspPlanner, RegraspSettings
from regrasp.scene import Scene
from regrasp.trajectory import PlanStatus

from conftest import shared_path

HAMMER = shared_path("scenes", "rearrange-hammer-far.json")


@dataclass(frozen=True)
class _Estimate:
    horizontal_sigma_m: float


class SigmaPredictor:
    """The geometric predictor's answer, reported with a chosen σ (m)."""

    def __init__(self, sigma_m: float) -> None:
        self.inner = TableCompletionComPredictor()
        self.last_estimate = _Estimate(sigma_m)

    def __call__(self, cloud, plane):
        return self.inner(cloud, plane)


def _grasps(n: int, rng: np.random.Generator) -> np.ndarray:
    """n grasp frames with random orientations and origins within 5 cm."""
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    R = np.stack([np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
                  np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
                  np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1)], 1)
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, :3] = R
    T[:, :3, 3] = rng.uniform(-0.05, 0.05, size=(n, 3))
    return T


@pytest.mark.parametrize("field, value", [("quality_k", -1.0), ("margin_k", math.nan), ("motion_m", math.inf),
                                          ("margin_max_m", -0.1), ("min_high_quality", 0),
                                          ("min_high_quality", 2.5), ("use_sigma", "yes"), ("quality_k", True)])
def test_bad_settings_are_refused_by_name(field: str, value: object) -> None:
    with pytest.raises(InvalidArgumentError, match=field):
        ComUncertaintySettings(**{field: value})


def test_margin_cap_below_the_motion_allowance_is_refused() -> None:
    with pytest.raises(InvalidArgumentError, match="margin_max_m"):
        ComUncertaintySettings(motion_m=0.05, margin_max_m=0.02)


def test_analysis_refuses_a_foreign_uncertainty_setting() -> None:
    with pytest.raises(InvalidArgumentError, match="com_uncertainty"):
        AnalysisSettings(com_uncertainty={"quality_k": 2.0})  # type: ignore[arg-type]


@pytest.mark.parametrize("sigma", [-0.01, math.nan, "wide"])
def test_a_bad_reported_sigma_is_refused(sigma: object) -> None:
    with pytest.raises(InvalidArgumentError, match="horizontal_sigma_m"):
        reported_sigma(SigmaPredictor(sigma))  # type: ignore[arg-type]


def test_predictors_without_an_estimate_report_no_sigma() -> None:
    assert reported_sigma(TableCompletionComPredictor()) is None
    assert reported_sigma(lambda cloud, plane: np.zeros(3)) is None
    assert reported_sigma(SigmaPredictor(0.02)) == pytest.approx(0.02)


def test_support_margin_follows_sigma() -> None:
    st = ComUncertaintySettings()
    assert support_margin(None, 0.09, st) == 0.09
    assert support_margin(0.04, 0.09, ComUncertaintySettings(use_sigma=False)) == 0.09
    assert support_margin(0.002, 0.09, st) == pytest.approx(st.margin_k * 0.002 + st.motion_m)
    wide = support_margin(0.04, 0.09, st)
    assert wide > 0.09 and wide == pytest.approx(st.margin_k * 0.04 + st.motion_m)
    assert support_margin(1.0, 0.09, st) == st.margin_max_m


def test_lever_slack_is_the_worst_case_over_the_disc() -> None:
    """A COM moved by the slack in the worst horizontal direction puts the torque exactly
    at the limit, and no point of the disc puts it over."""
    rng = np.random.default_rng(3)
    poses = _grasps(40, rng)
    com, mass, limit = np.array([0.01, -0.02, 0.03]), 0.8, 0.2
    tau = holding_torques(poses, com, mass)
    slack = lever_slack_m(poses, tau, mass, limit)
    angles = np.linspace(0.0, 2 * np.pi, 720, endpoint=False)
    for k in np.nonzero(np.isfinite(slack) & (slack > 0))[0]:
        disc = com + slack[k] * np.column_stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)])
        worst = max(float(holding_torques(poses[k][None], c, mass)[0]) for c in disc)
        assert worst <= limit + 1e-9
        assert worst >= limit - 1e-4


def test_vertical_closing_axis_tolerates_any_shift() -> None:
    pose = np.eye(4)
    pose[:3, :3] = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])  # closing axis (y) along world z
    assert lever_slack_m(pose[None], np.array([0.0]), 1.0, 0.1)[0] == np.inf
    assert lever_slack_m(pose[None], np.array([0.2]), 1.0, 0.1)[0] == -np.inf


def test_robust_quality_keeps_the_grasps_nearest_the_com() -> None:
    """A level grasp whose closing axis is horizontal has lever |d| to the COM: the disc keeps
    exactly those with |d| + r within the limit's lever, and shrinks to keep the minimum."""
    d = np.linspace(-0.03, 0.03, 61)
    poses = np.tile(np.eye(4), (len(d), 1, 1))
    poses[:, 0, 3] = d                                    # closing axis y: the lever is along x
    mass, limit = 1.0, 1.0 * GRAVITY_M_S2 * 0.02          # a 2 cm lever limit
    tau = holding_torques(poses, np.zeros(3), mass)
    nominal = tau <= limit
    st = ComUncertaintySettings(quality_k=1.0, min_high_quality=3)
    high, r = robust_high_quality(poses, tau, nominal, mass, limit, 0.0105, st)
    assert r == pytest.approx(0.0105)
    assert np.array_equal(high, np.abs(d) <= 0.0095 + 1e-9)
    high, r = robust_high_quality(poses, tau, nominal, mass, limit, 0.05, st)  # the disc would leave none
    assert high.sum() == 3 and np.all(np.abs(d[high]) <= 0.001 + 1e-9) and r == pytest.approx(0.019)
    assert robust_radius(np.array([0.01]), np.array([True]), None, st) == 0.0
    same, r0 = robust_high_quality(poses, tau, nominal, mass, limit, None, st)
    assert r0 == 0.0 and np.array_equal(same, nominal)


@pytest.fixture(scope="module")
def hammer_analyses() -> dict:
    scene = Scene.load(HAMMER)
    out = {}
    for label, predictor, cu in (("default", None, ComUncertaintySettings()),
                                 ("off", None, ComUncertaintySettings(use_sigma=False)),
                                 ("sure", SigmaPredictor(0.002), ComUncertaintySettings()),
                                 ("unsure", SigmaPredictor(0.03), ComUncertaintySettings())):
        out[label] = analyze(scene, np.random.default_rng(0), com_predictor=predictor,
                             settings=AnalysisSettings(com_uncertainty=cu))
    return out


def test_a_predictor_without_sigma_changes_nothing(hammer_analyses: dict) -> None:
    a, b = hammer_analyses["default"], hammer_analyses["off"]
    assert a.com_sigma_m is None and a.com_disc_radius_m == 0.0 and a.support_margin_m == SUPPORT_MARGIN_M
    assert np.array_equal(a.high_quality, b.high_quality)
    assert len(a.placements) == len(b.placements)
    assert all(np.array_equal(p, q) for p, q in zip(a.placements, b.placements))


def test_a_large_sigma_widens_the_margin_and_thins_the_high_quality_grasps(hammer_analyses: dict) -> None:
    base, sure, unsure = hammer_analyses["default"], hammer_analyses["sure"], hammer_analyses["unsure"]
    assert np.array_equal(sure.com_object, base.com_object)       # the same point estimate
    assert unsure.support_margin_m > SUPPORT_MARGIN_M > sure.support_margin_m
    assert unsure.com_disc_radius_m > sure.com_disc_radius_m > 0
    assert unsure.high_quality.sum() < sure.high_quality.sum() <= base.high_quality.sum()
    assert not np.any(unsure.high_quality & ~base.high_quality)  # robust quality only removes grasps
    table = Scene.load(HAMMER).spec.table
    half = 0.5 * np.asarray(table.size[:2])
    R = np.asarray(table.pose)[:3, :3]
    sampled = unsure.placements[2:]  # start and goal come first, as given
    assert sampled
    for pose in sampled:  # sampled placements keep the wider margin
        c = pose[:3, :3] @ unsure.com_object + pose[:3, 3]
        local = R[:2, :2].T @ (c[:2] - np.asarray(table.pose)[:2, 3])
        assert np.all(np.abs(local) <= half - unsure.support_margin_m + 1e-9)


def test_the_planners_slides_keep_the_sigma_margin() -> None:
    """With the learned predictor (σ ≈ 3.8 cm on this hammer) the plan's slides keep the
    predicted COM inside the table top inset by the σ margin, not the fixed 9 cm."""
    scene = Scene.load(HAMMER)
    settings = RegraspSettings(analysis=AnalysisSettings(com="learned"))
    plan = RegraspPlanner(scene, settings=settings).plan(seed=0, time_limit_s=120.0)
    assert plan.status is PlanStatus.SOLVED, plan.reason
    st, cu = plan.stats, ComUncertaintySettings()
    margin = st["support_margin_m"]
    assert margin == pytest.approx(min(cu.margin_k * st["com_sigma_m"] + cu.motion_m, cu.margin_max_m), abs=1e-4)
    assert margin > SUPPORT_MARGIN_M and st["com_disc_radius_m"] > 0
    region = SupportRegion.on_table(scene.spec.table, st["com_estimate"], margin)
    data = scene.make_data()
    slides = [s for s in plan.segments if s.action == "slide"]
    assert slides  # this plan slides the hammer before the lift
    for seg in slides:
        assert min(region.slack(object_pose(scene.robot, data, q, seg.grasp)) for q in seg.path) >= -1e-6
