"""The compiled grasp point tests (`_lazyprm.boxes_clear`, `pads_seat`, `pad_contacts`) against
their definitions written out plainly over every (grasp, point) pair.

The antipodal predictor and the contact torques call them on tens of thousands of grasps; a
grid that skipped a point or a bound off by one cell would change which grasps survive.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from regrasp import _lazyprm
from regrasp.errors import InvalidArgumentError
from regrasp.grasps import pad_contact_points
from regrasp.perception import pads_seat
from regrasp.perception.predictors import GripperGeometry

GEOM = GripperGeometry()


def _poses(rng: np.random.Generator, k: int, spread_m: float) -> np.ndarray:
    poses = np.tile(np.eye(4), (k, 1, 1))
    poses[:, :3, :3] = Rotation.random(k, random_state=rng.integers(2**31)).as_matrix()
    poses[:, :3, 3] = rng.uniform(-spread_m, spread_m, (k, 3))
    return poses


def _local(points: np.ndarray, pose: np.ndarray) -> np.ndarray:
    return (points - pose[:3, 3]) @ pose[:3, :3]


def _clear_by_definition(points, rot, origin, centres, half) -> np.ndarray:
    free = np.ones(len(rot), dtype=bool)
    for k in range(len(rot)):
        for c, h in zip(centres, half):
            local = (points - (origin[k] + rot[k] @ c)) @ rot[k]
            if np.any(np.all(np.abs(local) < h, axis=1)):
                free[k] = False
    return free


def _seat_by_definition(poses, pts, nrm, friction, compliance) -> np.ndarray:
    cos_cone = math.cos(math.atan(friction))
    x_lo, x_hi = GEOM.finger_tip_x_m - GEOM.finger_length_m, GEOM.finger_tip_x_m
    out = np.ones(len(poses), dtype=bool)
    for k, pose in enumerate(poses):
        local = _local(pts, pose)
        inside = ((local[:, 0] >= x_lo) & (local[:, 0] <= x_hi) & (np.abs(local[:, 2]) <= 0.5 * GEOM.finger_height_m)
                  & (np.abs(local[:, 1]) <= 0.5 * GEOM.max_opening_m))
        if not inside.any():
            continue
        contacts, normals = [], []
        for sign in (1.0, -1.0):
            y = sign * local[inside, 1]
            touch = y >= y.max() - compliance
            contacts.append(local[inside][touch].mean(axis=0))
            n = pose[:3, :3].T @ nrm[inside][touch].sum(axis=0)
            normals.append(n / np.linalg.norm(n) if np.linalg.norm(n) > 0 else np.full(3, np.nan))
        line = contacts[0] - contacts[1]
        if not (np.linalg.norm(line) > 0 and np.isfinite(normals).all()):
            continue
        u = line / np.linalg.norm(line)
        out[k] = bool(u @ normals[0] >= cos_cone and -u @ normals[1] >= cos_cone)
    return out


def _contacts_by_definition(poses, pts, band) -> np.ndarray:
    x_lo, x_hi = GEOM.finger_tip_x_m - GEOM.finger_length_m, GEOM.finger_tip_x_m
    out = np.full((len(poses), 3), np.nan)
    for k, pose in enumerate(poses):
        local = _local(pts, pose)
        inside = (local[:, 0] >= x_lo) & (local[:, 0] <= x_hi) & (np.abs(local[:, 2]) <= 0.5 * GEOM.finger_height_m)
        if not inside.any():
            continue
        centroids = []
        for sign in (1.0, -1.0):
            y = sign * local[inside, 1]
            centroids.append(local[inside][y >= y.max() - band][:, [0, 2]].mean(axis=0))
        x, z = 0.5 * (centroids[0] + centroids[1])
        out[k] = pose[:3, :3] @ np.array([x, 0.0, z]) + pose[:3, 3]
    return out


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_boxes_clear_matches_the_definition(seed):
    rng = np.random.default_rng(seed)
    points = rng.normal(0.0, 0.06, (1500, 3))
    poses = _poses(rng, 300, 0.15)
    centres, half = GEOM.boxes()
    expected = _clear_by_definition(points, poses[:, :3, :3], poses[:, :3, 3], centres, half)
    assert 0 < expected.sum() < len(expected)  # both outcomes are exercised
    for hull in (np.zeros((0, 3)), points[np.argsort(np.linalg.norm(points, axis=1))[-400:]] * 10.0):
        free = np.ones(len(poses), dtype=bool)
        _lazyprm.boxes_clear(points, hull, poses[:, :3, :3], poses[:, :3, 3], centres, half, 0.01, free)
        assert free.tolist() == expected.tolist()


def test_boxes_clear_skips_candidates_already_rejected():
    centres, half = GEOM.boxes()
    points = np.array([[10.0, 10.0, 10.0]])
    free = np.array([False, True])
    rot, origin = np.tile(np.eye(3), (2, 1, 1)), np.zeros((2, 3))
    _lazyprm.boxes_clear(points, np.zeros((0, 3)), rot, origin, centres, half, 0.01, free)
    assert free.tolist() == [False, True]


def test_boxes_clear_refuses_a_free_mask_of_the_wrong_kind():
    centres, half = GEOM.boxes()
    with pytest.raises(InvalidArgumentError, match="free"):
        _lazyprm.boxes_clear(np.zeros((1, 3)), np.zeros((0, 3)), np.eye(3)[None], np.zeros((1, 3)), centres, half,
                             0.01, np.ones(1, dtype=np.int8))


def _box_surface(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Points and outward normals on a 6 x 4 x 8 cm box, with a little jitter on the normals."""
    half = np.array([0.03, 0.02, 0.04])
    face = rng.integers(0, 6, n)
    axis, side = face % 3, np.where(face < 3, 1.0, -1.0)
    pts = rng.uniform(-half, half, (n, 3))
    pts[np.arange(n), axis] = side * half[axis]
    nrm = np.zeros((n, 3))
    nrm[np.arange(n), axis] = side
    nrm += rng.normal(0.0, 0.05, (n, 3))
    return pts, nrm / np.linalg.norm(nrm, axis=1, keepdims=True)


@pytest.mark.parametrize("seed", [0, 1])
def test_pads_seat_matches_the_definition(seed):
    rng = np.random.default_rng(seed)
    pts, nrm = _box_surface(rng, 3000)
    poses = _poses(rng, 400, 0.03)
    got = pads_seat(poses, pts, nrm, 0.6)
    expected = _seat_by_definition(poses, pts, nrm, 0.6, 0.002)
    assert 0 < expected.sum() < len(expected)
    assert got.tolist() == expected.tolist()


@pytest.mark.parametrize("seed", [0, 1])
def test_pad_contact_points_match_the_definition(seed):
    rng = np.random.default_rng(seed)
    pts, _ = _box_surface(rng, 3000)
    poses = _poses(rng, 300, 0.08)
    poses[:3] = np.eye(4)  # and some that surely touch
    got = pad_contact_points(poses, pts)
    expected = _contacts_by_definition(poses, pts, 0.01)
    assert np.isnan(expected).any() and np.isfinite(expected).any()
    assert np.array_equal(np.isnan(got), np.isnan(expected))
    np.testing.assert_allclose(got[np.isfinite(got)], expected[np.isfinite(expected)], atol=1e-12)


def test_empty_inputs_give_empty_answers():
    assert pads_seat(np.zeros((0, 4, 4)), np.zeros((5, 3)), np.tile([0.0, 0.0, 1.0], (5, 1)), 0.6).shape == (0,)
    assert pad_contact_points(np.zeros((0, 4, 4)), np.zeros((5, 3))).shape == (0, 3)
    assert np.isnan(pad_contact_points(np.eye(4)[None], np.zeros((0, 3)))).all()
