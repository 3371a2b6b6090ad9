"""Registration of a new view against the last model: the all-round yaw search, its yaw
margin, and the reference built once per model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from regrasp.execution import RigidSimulation, _model, _offset
from regrasp.io import load_scene
from regrasp.perception import table_plane_from_spec
from regrasp.perception.registration import _reference_of, register_all_round, register_planar, register_shift

from conftest import shared_path
from test_execution import ORACLE, _turned


def _looks(scene: str):
    """The scene's simulated robot, its start configuration, the object's start pose and
    the model built from the first view."""
    spec = load_scene(shared_path("scenes", scene))
    robot = RigidSimulation(spec, seed=0)
    q = robot.scene.q_init.copy()
    start = spec.object.start.copy()
    model = _model(spec, robot.observe(q), start, table_plane_from_spec(spec.table), ORACLE)
    return robot, q, start, model


@pytest.mark.slow
def test_the_all_round_search_finds_a_turn_beyond_the_near_search_and_says_the_view_tells_the_yaw():
    """The hammer turned 40° from where it was expected: the near search (starts within 16°)
    keeps a wrong yaw; the all-round search finds it, and its margin says the view told it."""
    robot, q, start, model = _looks("rearrange-hammer-far.json")
    truth = _turned(start, math.radians(40.0), (0.01, -0.01))
    robot._pose = truth
    view = robot.observe(q)
    near = register_planar(model, view.points, start)
    assert _offset(near.pose, truth)[1] > math.radians(5.0)
    fit = register_all_round(model, view.points, start)
    shift, turn = _offset(fit.pose, truth)
    assert shift < 0.005 and turn < math.radians(3.0), (shift, math.degrees(turn))
    assert fit.inlier_fraction > near.inlier_fraction and fit.yaw_margin > 0.1


@pytest.mark.slow
def test_a_view_that_fits_every_yaw_alike_has_no_yaw_margin_and_keeps_the_near_fit():
    """A can looks the same at every yaw: the all-round search must not trade the near fit
    for another yaw, and its margin must say the view does not tell the yaw."""
    from regrasp.execution import YAW_SURE_MARGIN

    robot, q, start, model = _looks("direct-can.json")
    truth = _turned(start, 0.0, (0.01, 0.005))
    robot._pose = truth
    view = robot.observe(q)
    fit = register_all_round(model, view.points, start)
    assert fit.yaw_margin < YAW_SURE_MARGIN
    assert _offset(fit.pose, truth)[0] < 0.003
    near = register_planar(model, view.points, start)
    assert np.allclose(fit.pose, near.pose)


def test_the_reference_is_built_once_per_model_and_a_fit_is_the_same_with_it():
    robot, q, start, model = _looks("direct-can.json")
    assert _reference_of(model) is _reference_of(model)
    view = robot.observe(q)
    first = register_shift(model, view.points, start)
    again = register_shift(model, view.points, start)
    assert np.array_equal(first.pose, again.pose) and first.inlier_fraction == again.inlier_fraction
    assert first.yaw_margin is None


@pytest.mark.slow
def test_a_landing_look_after_a_turn_the_hand_saw_is_registered_near_the_predicted_landing():
    """The look where an object landed, after the look in the hand saw it turned (within
    the few degrees that look tells), settles on the truth from the predicted landing."""
    from regrasp.execution import _landing_near

    robot, q, start, model = _looks("rearrange-hammer-far.json")
    truth = _turned(start, math.radians(30.0), (0.01, 0.0))
    robot._pose = truth
    view = robot.observe(q)
    for error_deg in (-5.0, 5.0):
        landing = _turned(truth, math.radians(error_deg), (0.0, 0.0))
        landing[:2, 3] = truth[:2, 3]
        shift, turn = _offset(_landing_near(model, view, landing), truth)
        assert shift < 0.005 and turn < math.radians(2.0), (error_deg, shift, math.degrees(turn))
