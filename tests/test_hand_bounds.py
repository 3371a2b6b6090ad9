"""The hand check's box-against-box bound (`pruning._boxes_apart`): it may only skip pairs
that cannot collide, since skipped pairs are never given to coal."""

from __future__ import annotations

import coal
import numpy as np
from scipy.spatial.transform import Rotation

from regrasp.foliation.pruning import _boxes_apart, _solid, coal_shape
from regrasp.specs import Box, TriangleMesh


def _box(size):
    return _solid(coal.Box(*size), np.eye(4), Box(size=tuple(size)))


def _poses(rng, n, spread):
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, :3] = Rotation.random(n, random_state=int(rng.integers(2**31))).as_matrix()
    T[:, :3, 3] = rng.uniform(-spread, spread, (n, 3))
    return T


def test_boxes_said_apart_never_collide_and_most_far_pairs_are_caught():
    rng = np.random.default_rng(0)
    a, b = _box((0.12, 0.03, 0.08)), _box((0.2, 0.1, 0.05))
    Tb = _poses(rng, 1, 0.0)[0]
    Ta = _poses(rng, 3000, 0.25)
    apart = _boxes_apart(a, Ta, b, Tb)
    request, result = coal.CollisionRequest(), coal.CollisionResult()
    hits = np.zeros(len(Ta), dtype=bool)
    for n, T in enumerate(Ta):
        result.clear()
        hits[n] = coal.collide(a.geometry, coal.Transform3s(T[:3, :3], T[:3, 3]), b.geometry,
                               coal.Transform3s(Tb[:3, :3], Tb[:3, 3]), request, result)
    assert hits.any() and apart.any()
    assert not (apart & hits).any()
    # boxes are their own bounds: the separating-axis test is exact for them up to its padding
    assert (apart | hits).mean() > 0.99


def test_an_offset_mesh_bound_is_its_local_box():
    vertices = np.array([[x, y, z] for x in (0.1, 0.2) for y in (0.0, 0.05) for z in (-0.01, 0.01)])
    faces = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                      [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    mesh = _solid(coal_shape(TriangleMesh(vertices=vertices, faces=faces)), np.eye(4))
    np.testing.assert_allclose(mesh.box_centre, [0.15, 0.025, 0.0])
    np.testing.assert_allclose(mesh.box_half, [0.05, 0.025, 0.01])
    other = _box((0.02, 0.02, 0.02))
    near, far = np.eye(4), np.eye(4)
    near[:3, 3] = [0.15, 0.025, 0.0]   # inside the mesh's box
    far[:3, 3] = [0.0, 0.025, 0.0]     # clear of it
    assert _boxes_apart(other, np.stack([near, far]), mesh, np.eye(4)).tolist() == [False, True]
