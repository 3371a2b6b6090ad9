"""`perception.pads_seat`: whether the Fetch's flat pads squeeze an object without turning it.

The surfaces here are sampled exactly (no camera), so each case has its answer from the
two-force rule: the line between the two rigid-pad contacts must lie in both friction
cones. A box between flat pads at an angle α is touched at opposite pad edges, w (the
pad's width across the tilt) apart sideways; it holds still only when
α + atan(w / (h / cos α + w tan α)) ≤ atan μ, h the box's thickness.
"""

from __future__ import annotations

import math

import numpy as np

from regrasp.perception import pads_seat

STEP = 0.002


def _box(size):
    """Points and outward normals of a box resting on z = 0 (no bottom face)."""
    sx, sy, sz = size
    pts, nrm = [], []
    xs, ys = np.arange(-sx / 2, sx / 2 + 1e-9, STEP), np.arange(-sy / 2, sy / 2 + 1e-9, STEP)
    zs = np.arange(0, sz + 1e-9, STEP)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    pts.append(np.column_stack([X.ravel(), Y.ravel(), np.full(X.size, sz)]))
    nrm.append(np.tile([0, 0, 1.0], (X.size, 1)))
    for axis, half, other, n in ((0, sx / 2, ys, (1.0, 0, 0)), (1, sy / 2, xs, (0, 1.0, 0))):
        A, Z = np.meshgrid(other, zs, indexing="ij")
        for sign in (1.0, -1.0):
            p = np.zeros((A.size, 3))
            p[:, axis], p[:, 1 - axis], p[:, 2] = sign * half, A.ravel(), Z.ravel()
            pts.append(p)
            nrm.append(np.tile(sign * np.array(n), (A.size, 1)))
    return np.concatenate(pts), np.concatenate(nrm)


def _cylinder(radius, height):
    t = np.arange(0, 2 * math.pi, STEP / radius)
    zs = np.arange(0, height + 1e-9, STEP)
    T, Z = np.meshgrid(t, zs, indexing="ij")
    side = np.column_stack([radius * np.cos(T.ravel()), radius * np.sin(T.ravel()), Z.ravel()])
    return side, np.column_stack([np.cos(T.ravel()), np.sin(T.ravel()), np.zeros(T.size)])


def _top_down(yaw_rad, height):
    """Fingers pointing down, closing along the horizontal direction at `yaw_rad` from x."""
    x = np.array([0.0, 0.0, -1.0])
    y = np.array([math.cos(yaw_rad), math.sin(yaw_rad), 0.0])
    g = np.eye(4)
    g[:3, :3] = np.column_stack([x, y, np.cross(x, y)])
    g[:3, 3] = (0.0, 0.0, height)
    return g


def test_a_flush_grasp_seats_and_the_same_grasp_turned_24_degrees_does_not():
    pts, nrm = _box((0.032, 0.11, 0.036))   # a hammer's head
    grasps = np.stack([_top_down(0.0, 0.03), _top_down(math.radians(24.0), 0.03), _top_down(math.radians(1.0), 0.03)])
    assert pads_seat(grasps, pts, nrm, 0.6).tolist() == [True, False, True]


def test_friction_holds_a_thick_box_at_a_small_angle_but_not_a_slippery_one():
    pts, nrm = _box((0.07, 0.20, 0.10))
    g = _top_down(math.radians(10.0), 0.08)[None]
    # 10° + atan(2.64 / (7.11 + 0.47)) = 29° ≤ atan 0.6 = 31°, but > atan 0.2 = 11°
    assert pads_seat(g, pts, nrm, 0.6)[0]
    assert not pads_seat(g, pts, nrm, 0.2)[0]


def test_a_cylinder_seats_across_its_axis_at_any_angle():
    pts, nrm = _cylinder(0.033, 0.12)
    grasps = np.stack([_top_down(a, 0.11) for a in np.radians([0.0, 37.0, 90.0])])
    assert pads_seat(grasps, pts, nrm, 0.6).all()


def test_pads_that_touch_nothing_are_left_to_the_contact_torque():
    pts, nrm = _box((0.032, 0.11, 0.036))
    g = _top_down(0.0, 0.5)[None]  # half a metre above the object
    assert pads_seat(g, pts, nrm, 0.6).tolist() == [True]
