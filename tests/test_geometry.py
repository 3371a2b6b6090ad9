"""regrasp.geometry: the URDF rpy convention, quaternions, round trips, rigid inverses."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from regrasp.geometry import (
    invert,
    make_transform,
    matrix_to_quat,
    matrix_to_rpy,
    pose_from_xyz_quat,
    pose_from_xyz_rpy,
    pose_to_dict,
    quat_to_matrix,
    rotation_angle,
    rpy_to_matrix,
    wrap_angle,
    yaw_of,
)

S = math.sqrt(0.5)


def _rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _is_rotation(r: np.ndarray) -> bool:
    return bool(np.allclose(r @ r.T, np.eye(3), atol=1e-12) and abs(np.linalg.det(r) - 1) < 1e-12)


angles = st.floats(-math.pi, math.pi, allow_nan=False)
unit_pitch = st.floats(-math.pi / 2, math.pi / 2, allow_nan=False)


# --------------------------------------------------------------------------- exact values


@pytest.mark.parametrize(("rpy", "expected"), [
    ([0, 0, math.pi / 2], [[0, -1, 0], [1, 0, 0], [0, 0, 1]]),
    ([math.pi / 2, 0, 0], [[1, 0, 0], [0, 0, -1], [0, 1, 0]]),
    ([0, math.pi / 2, 0], [[0, 0, 1], [0, 1, 0], [-1, 0, 0]]),   # x axis points down: a top grasp
    ([math.pi, 0, 0], [[1, 0, 0], [0, -1, 0], [0, 0, -1]]),
])
def test_rpy_exact_matrices(rpy: list[float], expected: list[list[float]]) -> None:
    np.testing.assert_allclose(rpy_to_matrix(rpy), expected, atol=1e-15)


def test_rpy_is_fixed_axes_x_then_y_then_z() -> None:
    """URDF: R = Rz(yaw) · Ry(pitch) · Rx(roll); rotations do not commute, so order shows."""
    r, p, y = 0.3, -0.7, 2.1
    np.testing.assert_allclose(rpy_to_matrix([r, p, y]), _rz(y) @ _ry(p) @ _rx(r), atol=1e-15)
    assert not np.allclose(rpy_to_matrix([r, p, y]), _rx(r) @ _ry(p) @ _rz(y))


@pytest.mark.parametrize(("quat", "rpy"), [
    ([0, 0, 0, 1], [0, 0, 0]),
    ([0, 0, S, S], [0, 0, math.pi / 2]),
    ([S, 0, 0, S], [math.pi / 2, 0, 0]),
    ([0, S, 0, S], [0, math.pi / 2, 0]),
    ([0, 0, 1, 0], [0, 0, math.pi]),
])
def test_quat_exact_values(quat: list[float], rpy: list[float]) -> None:
    np.testing.assert_allclose(quat_to_matrix(quat), rpy_to_matrix(rpy), atol=1e-15)
    np.testing.assert_allclose(quat_to_matrix(np.multiply(quat, 3.0)), rpy_to_matrix(rpy), atol=1e-15)


def test_zero_quaternion_is_refused() -> None:
    with pytest.raises(ValueError):
        quat_to_matrix([0, 0, 0, 0])


def test_matrix_to_quat_exact_and_w_non_negative() -> None:
    np.testing.assert_allclose(matrix_to_quat(rpy_to_matrix([0, 0, math.pi / 2])), [0, 0, S, S], atol=1e-15)
    np.testing.assert_allclose(matrix_to_quat(rpy_to_matrix([0, 0, -math.pi / 2])), [0, 0, -S, S], atol=1e-15)
    assert matrix_to_quat(quat_to_matrix([0.1, -0.2, 0.3, -0.9]))[3] > 0


def test_matrix_to_rpy_exact_values() -> None:
    np.testing.assert_allclose(matrix_to_rpy(rpy_to_matrix([0.1, 0.2, 0.3])), [0.1, 0.2, 0.3], atol=1e-15)
    assert matrix_to_rpy(rpy_to_matrix([0, 1.57, 0]))[1] == pytest.approx(1.57, abs=1e-15)


def test_gimbal_lock_sets_roll_to_zero_and_keeps_the_rotation() -> None:
    rot = rpy_to_matrix([0.4, math.pi / 2, 1.0])
    rpy = matrix_to_rpy(rot)
    assert rpy[0] == 0.0 and rpy[1] == pytest.approx(math.pi / 2, abs=1e-15)
    np.testing.assert_allclose(rpy_to_matrix(rpy), rot, atol=1e-15)


# --------------------------------------------------------------------------- round trips


@settings(derandomize=True, max_examples=300, deadline=None)
@given(angles, unit_pitch, angles)
def test_rpy_matrix_round_trip(r: float, p: float, y: float) -> None:
    rot = rpy_to_matrix([r, p, y])
    assert _is_rotation(rot)
    np.testing.assert_allclose(rpy_to_matrix(matrix_to_rpy(rot)), rot, rtol=0, atol=1e-11)


@settings(derandomize=True, max_examples=300, deadline=None)
@given(angles, angles, st.floats(-12, -1))
def test_rpy_round_trip_near_gimbal_lock(r: float, y: float, log_gap: float) -> None:
    """Top grasps sit at pitch ~ pi/2; writing them as rpy must not lose the rotation."""
    rot = rpy_to_matrix([r, math.pi / 2 - 10**log_gap, y])
    np.testing.assert_allclose(rpy_to_matrix(matrix_to_rpy(rot)), rot, rtol=0, atol=1e-11)


@settings(derandomize=True, max_examples=300, deadline=None)
@given(st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(lambda q: np.linalg.norm(q) > 0.1))
def test_quat_matrix_round_trip(q: list[float]) -> None:
    rot = quat_to_matrix(q)
    assert _is_rotation(rot)
    back = matrix_to_quat(rot)
    unit = np.asarray(q) / np.linalg.norm(q)
    assert back[3] >= 0
    assert min(np.abs(back - unit).max(), np.abs(back + unit).max()) < 1e-9  # q and -q: one rotation
    np.testing.assert_allclose(quat_to_matrix(back), rot, atol=1e-12)


def test_pose_to_dict_round_trip() -> None:
    t = pose_from_xyz_rpy([0.86, 0.05, 0.72], [0.1, -0.2, 2.9])
    d = pose_to_dict(t)
    assert d["xyz"] == [0.86, 0.05, 0.72]
    assert all(type(v) is float for v in d["xyz"] + d["rpy"])
    np.testing.assert_allclose(d["rpy"], [0.1, -0.2, 2.9], atol=1e-15)
    np.testing.assert_allclose(pose_from_xyz_rpy(d["xyz"], d["rpy"]), t, atol=1e-15)
    np.testing.assert_allclose(pose_from_xyz_quat(d["xyz"], matrix_to_quat(t[:3, :3])), t, atol=1e-15)


# --------------------------------------------------------------------------- transforms


def test_make_transform() -> None:
    t = make_transform([1, 2, 3], _rz(0.5))
    np.testing.assert_array_equal(t[3], [0, 0, 0, 1])
    np.testing.assert_array_equal(t[:3, 3], [1, 2, 3])
    np.testing.assert_array_equal(make_transform(), np.eye(4))


@settings(derandomize=True, max_examples=200, deadline=None)
@given(st.lists(st.floats(-5, 5), min_size=3, max_size=3), angles, unit_pitch, angles)
def test_invert(xyz: list[float], r: float, p: float, y: float) -> None:
    t = pose_from_xyz_rpy(xyz, [r, p, y])
    np.testing.assert_allclose(invert(t) @ t, np.eye(4), atol=1e-12)
    np.testing.assert_allclose(t @ invert(t), np.eye(4), atol=1e-12)
    np.testing.assert_allclose(invert(t), np.linalg.inv(t), atol=1e-12)


def test_invert_exact() -> None:
    t = pose_from_xyz_rpy([1, 0, 0], [0, 0, math.pi / 2])
    np.testing.assert_allclose(invert(t), pose_from_xyz_rpy([0, 1, 0], [0, 0, -math.pi / 2]), atol=1e-15)


def test_rotation_angle_yaw_and_wrap() -> None:
    assert rotation_angle(np.eye(3)) == 0.0
    assert rotation_angle(rpy_to_matrix([0, 0, 0.3])) == pytest.approx(0.3)
    assert rotation_angle(rpy_to_matrix([math.pi, 0, 0])) == pytest.approx(math.pi)
    assert yaw_of(pose_from_xyz_rpy([0, 0, 0], [0, 0, 2.9])) == pytest.approx(2.9)
    assert wrap_angle(math.pi) == pytest.approx(-math.pi)
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_angle(-0.25) == pytest.approx(-0.25)
