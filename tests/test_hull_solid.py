"""Meshes decided on their convex hull: which meshes qualify (closed, convex, wound
outward), and that the verdict is the solid's, so that a shape wholly inside a convex mesh
is a contact while a shape in a non-convex mesh's notch stays free; and the balls inside
such meshes, which prove contacts without GJK and never change a verdict.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from regrasp import _lazyprm
from regrasp.collision import CollisionChecker
from regrasp.errors import IndexOutOfRangeError, InvalidArgumentError
from regrasp.robots import RobotModel
from test_sphere_cover import _near_contact_states, primitives_scene, verdicts_on_and_off

# A unit cube's corners and its 12 triangles, wound outward.
CUBE_VERTICES = np.array([[x, y, z] for x in (0.0, 1.0) for y in (0.0, 1.0) for z in (0.0, 1.0)])
CUBE_TRIANGLES = np.array([
    [0, 1, 3], [0, 3, 2],  # x = 0
    [4, 6, 7], [4, 7, 5],  # x = 1
    [0, 4, 5], [0, 5, 1],  # y = 0
    [2, 3, 7], [2, 7, 6],  # y = 1
    [0, 2, 6], [0, 6, 4],  # z = 0
    [1, 5, 7], [1, 7, 3],  # z = 1
])


def _l_prism() -> tuple[np.ndarray, np.ndarray]:
    """An L-shaped prism (a 2x2 square less its (1..2, 1..2) quarter, 1 tall), wound outward:
    its hull holds the missing quarter, the mesh does not."""
    outline = np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], dtype=float)  # counter-clockwise
    n = len(outline)
    vertices = np.array([[x, y, z] for z in (0.0, 1.0) for x, y in outline])
    triangles = []
    for i in range(n):  # walls: bottom ring 0..n-1, top ring n..2n-1
        j = (i + 1) % n
        triangles += [[i, j, n + j], [i, n + j, n + i]]
    caps = [[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 5]]  # the outline fanned from its corner (0, 0)
    triangles += [[c, b, a] for a, b, c in caps]  # bottom faces down
    triangles += [[n + a, n + b, n + c] for a, b, c in caps]  # top faces up
    return vertices, np.array(triangles)


@pytest.fixture(scope="module")
def fetch_world(fetch: RobotModel) -> tuple[_lazyprm.CollisionWorld, np.ndarray]:
    """The Fetch's checker world with nothing around it, and a free configuration."""
    world = CollisionChecker(fetch, None, []).world
    q = np.zeros(fetch.nq)
    assert world.is_valid(q)
    return world, q


def _decided(world: _lazyprm.CollisionWorld, vertices: np.ndarray, triangles: np.ndarray) -> bool:
    w = world.clone()
    index = w.add_geometry(_lazyprm.ENV, 0, np.eye(4), _lazyprm.MESH, vertices=vertices, triangles=triangles)
    return w.decided_on_hull(_lazyprm.ENV, index)


def test_a_closed_outward_cube_is_decided_on_its_hull(fetch_world) -> None:
    world, _ = fetch_world
    assert _decided(world, CUBE_VERTICES, CUBE_TRIANGLES)


def test_a_cube_with_unshared_vertices_is_welded_and_still_decided(fetch_world) -> None:
    """Each triangle with its own three vertices (as some STL readers give them)."""
    world, _ = fetch_world
    vertices = CUBE_VERTICES[CUBE_TRIANGLES.reshape(-1)]
    triangles = np.arange(len(vertices)).reshape(-1, 3)
    assert _decided(world, vertices, triangles)


@pytest.mark.parametrize("defect", ["open", "flipped", "inward", "dented"])
def test_meshes_that_are_not_their_hulls_surface_keep_the_mesh_test(fetch_world, defect: str) -> None:
    world, _ = fetch_world
    vertices, triangles = CUBE_VERTICES.copy(), CUBE_TRIANGLES.copy()
    if defect == "open":  # a face's two triangles missing
        triangles = triangles[2:]
    elif defect == "flipped":  # one triangle wound against the rest
        triangles[0] = triangles[0][::-1]
    elif defect == "inward":  # all wound inward: the surface faces into the solid
        triangles = triangles[:, ::-1]
    else:  # a vertex pushed in: the faces around it leave the hull's boundary
        vertices[7] = [0.9, 0.9, 0.9]
    assert not _decided(world, vertices, triangles)


def test_a_non_convex_mesh_is_not_decided(fetch_world) -> None:
    world, _ = fetch_world
    assert not _decided(world, *_l_prism())


def test_fetch_arm_links_are_decided_and_its_dented_base_is_not(fetch: RobotModel, fetch_world) -> None:
    world, _ = fetch_world
    decided = {fetch.geometry_link(i): world.decided_on_hull(_lazyprm.ROBOT, i)
               for i in range(len(fetch.collision_model.geometryObjects))}
    for link in ("shoulder_pan_link", "upperarm_roll_link", "wrist_roll_link", "gripper_link",
                 "l_gripper_finger_link", "r_gripper_finger_link"):
        assert decided[link], link
    assert not decided["base_link"]  # 0.95 of its hull's volume: a dented mesh


def test_primitives_are_not_reported_as_decided_meshes(fetch_world) -> None:
    world, _ = fetch_world
    w = world.clone()
    index = w.add_geometry(_lazyprm.ENV, 0, np.eye(4), _lazyprm.BOX, params=(0.1, 0.1, 0.1))
    assert not w.decided_on_hull(_lazyprm.ENV, index)


def _object_around_box(world: _lazyprm.CollisionWorld, vertices: np.ndarray, triangles: np.ndarray,
                       box_centre: np.ndarray) -> _lazyprm.CollisionWorld:
    """A world with a 2 cm box obstacle at `box_centre` (object frame) and a static object made
    of the mesh, both 2 m in front of the robot, far from it."""
    w = world.clone()
    T = np.eye(4)
    T[:3, 3] = [2.0, 0.0, 0.5]
    box = T.copy()
    box[:3, 3] += box_centre
    w.add_geometry(_lazyprm.ENV, 0, box, _lazyprm.BOX, params=(0.02, 0.02, 0.02))
    w.add_geometry(_lazyprm.OBJECT, 0, np.eye(4), _lazyprm.MESH, vertices=vertices, triangles=triangles)
    w.set_object_static(T)
    return w


def test_a_box_wholly_inside_a_convex_mesh_is_a_contact(fetch_world) -> None:
    """No triangle touches the box, but the solid the cube bounds holds it."""
    world, q = fetch_world
    w = _object_around_box(world, CUBE_VERTICES * 0.2, CUBE_TRIANGLES, np.array([0.1, 0.1, 0.1]))
    assert not w.is_valid(q)
    assert [c[0] for c in w.contacts(q)] == ["object-env"]


def test_a_box_in_a_non_convex_meshs_notch_is_free(fetch_world) -> None:
    """Inside the L's hull but outside the L: the mesh, not its hull, decides."""
    world, q = fetch_world
    vertices, triangles = _l_prism()
    w = _object_around_box(world, vertices * 0.2, triangles, np.array([0.3, 0.3, 0.1]))
    assert w.is_valid(q)


# --------------------------------------------------------------------------- inner balls


def test_inner_balls_lie_inside_the_solid(fetch: RobotModel, fetch_world) -> None:
    """Every ball of every decided Fetch link is inside its mesh's hull (scipy's facets),
    and a unit cube's largest ball is nearly its inscribed one."""
    world, _ = fetch_world
    decided = [i for i in range(len(fetch.collision_model.geometryObjects))
               if world.decided_on_hull(_lazyprm.ROBOT, i)]
    assert decided
    for i in decided:
        balls = world.inner_balls(_lazyprm.ROBOT, i)
        assert 1 <= len(balls) <= 8, fetch.geometry_link(i)
        geometry = fetch.collision_model.geometryObjects[i].geometry
        hull = ConvexHull(np.asarray(geometry.vertices()))
        # each facet row (n, d) with n.x + d <= 0 inside: the ball keeps its radius inside
        depth = hull.equations[:, :3] @ balls[:, :3].T + hull.equations[:, 3:4]
        assert np.all(depth.max(axis=0) <= -balls[:, 3] + 1e-9), fetch.geometry_link(i)
    w = world.clone()
    index = w.add_geometry(_lazyprm.OBJECT, 0, np.eye(4), _lazyprm.MESH, vertices=CUBE_VERTICES,
                           triangles=CUBE_TRIANGLES)
    balls = w.inner_balls(_lazyprm.OBJECT, index)
    assert balls[0, 3] == pytest.approx(0.5, abs=1e-5)  # the middle grid point is the cube's centre
    assert np.all(balls[:, :3] - balls[:, 3:] >= -1e-12) and np.all(balls[:, :3] + balls[:, 3:] <= 1 + 1e-12)


def test_inner_balls_never_change_a_verdict(fetch: RobotModel) -> None:
    """States near contact with boxes, a cylinder and a sphere: the same verdicts with the
    inner balls' contact proof and with Coal alone, and both kinds occur."""
    checker = CollisionChecker(fetch, *primitives_scene())
    qs = _near_contact_states(fetch, 800, seed=11)
    with_balls, coal_only = verdicts_on_and_off(checker, "use_inner_balls", qs)
    assert np.array_equal(with_balls, coal_only)
    assert 100 < with_balls.sum() < len(qs) - 100


def test_inner_balls_reject_bad_arguments(fetch_world) -> None:
    world, _ = fetch_world
    with pytest.raises(InvalidArgumentError, match="where"):
        world.inner_balls(7, 0)
    with pytest.raises(IndexOutOfRangeError, match="index"):
        world.inner_balls(_lazyprm.ROBOT, 10_000)
    with pytest.raises(IndexOutOfRangeError, match="index"):
        world.decided_on_hull(_lazyprm.ENV, 0)  # no environment geometry


def test_a_non_convex_mesh_wholly_inside_a_convex_one_is_a_contact(fetch_world) -> None:
    """The L's triangles cross no triangle of the cube around it, but lie in the cube's
    solid: a decided mesh meets another mesh's triangles as the solid it bounds."""
    world, q = fetch_world
    w = world.clone()
    T = np.eye(4)
    T[:3, 3] = [2.0, 0.0, 0.5]
    w.add_geometry(_lazyprm.ENV, 0, T, _lazyprm.MESH, vertices=CUBE_VERTICES * 0.3, triangles=CUBE_TRIANGLES)
    vertices, triangles = _l_prism()
    w.add_geometry(_lazyprm.OBJECT, 0, np.eye(4), _lazyprm.MESH, vertices=vertices * 0.05 + 0.1, triangles=triangles)
    w.set_object_static(T)
    assert w.decided_on_hull(_lazyprm.ENV, 0) and not w.decided_on_hull(_lazyprm.OBJECT, 0)
    assert not w.is_valid(q)
    assert [c[0] for c in w.contacts(q)] == ["object-env"]
