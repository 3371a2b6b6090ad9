"""The compiled core's sphere covers (`_core/spheres.hpp`): every link's cover contains its
collision geometry (hull vertices, sampled surface and volume points), for the Fetch and the
Panda, primitives and a held object's mesh too; a node's ball holds its children's pieces;
and the covers never change a verdict: states they call free are free to Coal.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from conftest import uniform_configs
from regrasp import _lazyprm
from regrasp.collision import CollisionChecker, ReferenceChecker, coal_geometry_arrays
from regrasp.errors import IndexOutOfRangeError, InvalidArgumentError
from regrasp.geometry import make_transform
from regrasp.robots import RobotModel
from regrasp.specs import Box, Cylinder, Obstacle, Part, Sphere, TableSpec, TriangleMesh


def _leaves(cover: np.ndarray) -> np.ndarray:
    return cover[cover[:, 4] < 0]


def _uncovered(cover: np.ndarray, points: np.ndarray) -> float:
    """How far (m) the worst point lies outside every leaf ball (<= 0: all covered)."""
    leaves = _leaves(cover)
    gap = np.full(len(points), np.inf)
    for chunk in range(0, len(leaves), 64):
        part = leaves[chunk:chunk + 64]
        d = np.linalg.norm(points[:, None, :] - part[None, :, :3], axis=2) - part[None, :, 3]
        gap = np.minimum(gap, d.min(axis=1))
    return float(gap.max())


def _surface_and_volume_samples(vertices: np.ndarray, triangles: np.ndarray, rng, n: int = 3000) -> np.ndarray:
    """Points on the mesh's triangles and inside its convex hull (random convex combinations)."""
    tri = vertices[triangles[rng.integers(0, len(triangles), n)]]
    w = rng.dirichlet(np.ones(3), n)
    surface = np.einsum("nk,nkd->nd", w, tri)
    hull = vertices[ConvexHull(vertices).vertices]
    inside = rng.dirichlet(np.ones(len(hull)) * 0.3, n) @ hull
    return np.concatenate([surface, inside])


def _check_robot_covers(robot: RobotModel) -> None:
    world = CollisionChecker(robot, None, ()).world
    rng = np.random.default_rng(7)
    covered = 0
    for i, obj in enumerate(robot.collision_model.geometryObjects):
        kind, params, tris = coal_geometry_arrays(obj.geometry)
        cover = world.sphere_cover(_lazyprm.ROBOT, i)
        if kind != _lazyprm.MESH:
            assert len(cover) > 0, f"primitive link {robot.geometry_link(i)} has no cover"
            continue
        vertices = np.asarray(params, dtype=float)
        spread = np.linalg.eigvalsh(np.cov((vertices - vertices.mean(axis=0)).T))
        if not spread[0] > 1e-10 * spread[2]:
            assert len(cover) == 0  # a flat mesh: checked by Coal alone
            continue
        assert len(cover) > 0, f"link {robot.geometry_link(i)} has no cover"
        covered += 1
        hull_vertices = vertices[ConvexHull(vertices).vertices]
        assert _uncovered(cover, hull_vertices) <= 0.0, robot.geometry_link(i)
        assert _uncovered(cover, _surface_and_volume_samples(vertices, tris, rng)) <= 0.0, robot.geometry_link(i)
        _check_tree(cover)
    assert covered >= 5


def _check_tree(cover: np.ndarray) -> None:
    """Row 0 is the root, every other node has one parent that comes before it, and the
    radii are positive."""
    n = len(cover)
    seen = np.zeros(n, dtype=int)
    for k, (_, _, _, _, left, right) in enumerate(cover):
        for child in {int(left), int(right)} - {-1}:
            assert k < child < n
            seen[child] += 1
    assert seen[0] == 0 and np.all(seen[1:] == 1)  # a tree: every node but the root has one parent
    assert np.all(cover[:, 3] > 0)


def test_fetch_covers_contain_every_link(fetch: RobotModel) -> None:
    _check_robot_covers(fetch)


def test_panda_covers_contain_every_link(panda: RobotModel) -> None:
    _check_robot_covers(panda)


@pytest.mark.parametrize("shape", [Box(size=(0.4, 0.05, 0.2)), Cylinder(radius=0.03, length=0.3), Sphere(radius=0.05)],
                         ids=["box", "cylinder", "sphere"])
def test_object_part_primitives_are_covered(fetch: RobotModel, shape) -> None:
    checker = CollisionChecker(fetch, None, ())
    checker.set_object([Part(shape=shape, pose=np.eye(4), mass=0.3)])
    cover = checker.world.sphere_cover(_lazyprm.OBJECT, 0)
    rng = np.random.default_rng(3)
    u = rng.uniform(-1.0, 1.0, (4000, 3))
    if isinstance(shape, Box):
        h = 0.5 * np.asarray(shape.size)
        pts = u * h
        pts[:2000, 0] = np.sign(pts[:2000, 0]) * h[0]  # faces and corners too
        pts = np.concatenate([pts, np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h])
    elif isinstance(shape, Cylinder):
        a = rng.uniform(0, 2 * np.pi, 4000)
        r = shape.radius * np.sqrt(rng.uniform(0, 1, 4000))
        r[:2000] = shape.radius  # the round side
        pts = np.column_stack([r * np.cos(a), r * np.sin(a), u[:, 2] * shape.length / 2])
    else:
        d = u / np.linalg.norm(u, axis=1, keepdims=True)
        pts = d * shape.radius
    assert len(cover) > 0
    assert _uncovered(cover, pts) <= 0.0


def test_held_mesh_object_is_covered(fetch: RobotModel) -> None:
    rng = np.random.default_rng(11)
    vertices = rng.normal(0.0, 1.0, (200, 3)) * np.array([0.06, 0.03, 0.1])
    tris = ConvexHull(vertices).simplices.astype(np.int32)
    checker = CollisionChecker(fetch, None, ())
    checker.set_object([Part(shape=TriangleMesh(vertices=vertices, faces=tris), pose=np.eye(4), mass=0.3)])
    cover = checker.world.sphere_cover(_lazyprm.OBJECT, 0)
    assert len(cover) > 1
    assert _uncovered(cover, _surface_and_volume_samples(vertices, tris, rng)) <= 0.0


def _near_contact_states(robot: RobotModel, n: int, seed: int) -> np.ndarray:
    """Uniform states and their small perturbations: many land within centimetres of a contact."""
    qs = uniform_configs(robot, n, seed=seed)
    rng = np.random.default_rng(seed)
    return np.concatenate([qs, qs + rng.normal(0.0, 0.03, qs.shape)])


def primitives_scene() -> tuple[TableSpec, tuple[Obstacle, ...]]:
    """A table, a post, a ball and a shelf in the Fetch's reach: one of each primitive."""
    table = TableSpec(pose=make_transform((0.8, 0.0, 0.37)), size=(0.8, 1.2, 0.05))
    obstacles = (Obstacle(name="post", shape=Cylinder(radius=0.04, length=0.8),
                          pose=make_transform((0.6, -0.3, 0.8))),
                 Obstacle(name="ball", shape=Sphere(radius=0.08), pose=make_transform((0.55, 0.3, 0.9))),
                 Obstacle(name="shelf", shape=Box(size=(0.4, 0.8, 0.03)), pose=make_transform((0.75, 0.0, 1.1))))
    return table, obstacles


def verdicts_on_and_off(checker: CollisionChecker, switch: str, qs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The batch verdicts with the world's shortcut `switch` on (its default) and off."""
    assert getattr(checker.world, switch)
    on = checker.is_valid_batch(qs)
    setattr(checker.world, switch, False)
    try:
        off = checker.is_valid_batch(qs)
    finally:
        setattr(checker.world, switch, True)
    return on, off


def test_covers_never_change_a_verdict(fetch: RobotModel) -> None:
    """States the covered world calls free are free to the brute-force Coal reference, and
    the world says the same with and without its covers."""
    table, obstacles = primitives_scene()
    checker = CollisionChecker(fetch, table, obstacles)
    qs = _near_contact_states(fetch, 600, seed=5)
    with_covers, coal_only = verdicts_on_and_off(checker, "use_sphere_covers", qs)
    assert np.array_equal(with_covers, coal_only)
    reference = ReferenceChecker(fetch, table, obstacles)
    free = np.flatnonzero(with_covers)
    assert 100 < free.size < len(qs) - 100
    assert all(reference.is_valid(qs[i], None) for i in free[:300])


def test_sphere_cover_rejects_bad_arguments(fetch: RobotModel) -> None:
    world = CollisionChecker(fetch, None, ()).world
    with pytest.raises(InvalidArgumentError, match="where"):
        world.sphere_cover(7, 0)
    with pytest.raises(IndexOutOfRangeError, match="index"):
        world.sphere_cover(_lazyprm.ROBOT, 10_000)
    with pytest.raises(IndexOutOfRangeError, match="index"):
        world.sphere_cover(_lazyprm.ENV, 0)  # no environment geometry
    with pytest.raises(InvalidArgumentError, match="index"):
        world.sphere_cover(_lazyprm.ROBOT, 1.5)
