"""State that outlives one call: the caches the library keeps between calls, and the one
gravity constant. Each cache must answer for exactly the thing it was filled for (never an
object that happens to reuse a dead one's address), must not keep what it describes alive
forever, and must be bounded or owned by an explicit object."""

from __future__ import annotations

import dataclasses
import gc
import json
import threading
import weakref
from pathlib import Path

import numpy as np
import pytest

from conftest import shared_path
from regrasp import collision
from regrasp.errors import InvalidArgumentError
from regrasp.geometry import pose_from_xyz_rpy
from regrasp.grasps import GRAVITY_M_S2, holding_torques
from regrasp.io import load_query, load_scene
from regrasp.motion import MotionPlanner
from regrasp.perception import true_center_of_mass
from regrasp.robots import SEPARATION_CACHE, SEPARATION_CACHE_FILE, SeparationCache, build_panda
from regrasp.scene import Scene
from regrasp.specs import Box, Part


# ------------------------------------------------------------------ robot geometry arrays


def test_robot_geometry_arrays_are_computed_once_per_robot(fetch) -> None:
    first = collision._robot_arrays(fetch)
    assert collision._robot_arrays(fetch) is first
    assert len(first) == len(fetch.collision_model.geometryObjects)


def test_a_dropped_robot_is_not_kept_alive_by_its_checkers_cache() -> None:
    robot = build_panda()
    collision.CollisionChecker(robot, None, ())
    assert robot in collision._ROBOT_ARRAYS
    alive = weakref.ref(robot)
    del robot
    gc.collect()
    assert alive() is None, "the geometry cache (or a checker) still holds the robot"


# ------------------------------------------------------------------ separation proofs


def test_the_shipped_separation_proofs_are_read_once_and_immutable() -> None:
    cache = SeparationCache(SEPARATION_CACHE_FILE)
    doc = json.loads(SEPARATION_CACHE_FILE.read_text())
    assert len(cache) == len(doc)
    key, pairs = next((k, v) for k, v in doc.items() if v)
    entry = cache.get(key)
    assert entry == {frozenset(p) for p in pairs}
    assert isinstance(entry, frozenset) and all(isinstance(p, frozenset) for p in entry)
    assert cache.get("not-a-model-hash") is None


def test_a_new_proof_is_kept_in_its_own_cache_only(tmp_path: Path) -> None:
    file = tmp_path / "pairs.json"
    file.write_text(json.dumps({"a": [["l1", "l2"]]}))
    cache = SeparationCache(file)
    cache.put("b", [("l3", "l4"), ("l5", "l6")])
    assert cache.get("b") == {frozenset(("l3", "l4")), frozenset(("l5", "l6"))}
    assert cache.get("a") == {frozenset(("l1", "l2"))}
    assert json.loads(file.read_text()) == {"a": [["l1", "l2"]]}, "the file is never written"
    assert SEPARATION_CACHE.get("b") is None, "another cache's proofs never leak into the process-wide one"


def test_an_unreadable_separation_file_means_no_proofs(tmp_path: Path) -> None:
    broken = tmp_path / "broken.json"
    broken.write_text("{not json")
    assert len(SeparationCache(broken)) == 0
    assert len(SeparationCache(tmp_path / "missing.json")) == 0
    assert len(SeparationCache(None)) == 0


def test_concurrent_puts_are_all_kept() -> None:
    cache = SeparationCache(None)

    def fill(start: int) -> None:
        for i in range(start, start + 200):
            cache.put(f"k{i}", [(f"a{i}", f"b{i}")])

    threads = [threading.Thread(target=fill, args=(200 * t,)) for t in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(cache) == 800
    assert cache.get("k799") == {frozenset(("a799", "b799"))}


# ------------------------------------------------------------------ roadmaps per manifold


def _slide_planner(**kw) -> tuple[MotionPlanner, object]:
    query = load_query(shared_path("queries", "peer", "slide.json"))
    return MotionPlanner(Scene.from_query(query), **kw), query


def test_an_equal_held_object_reuses_the_roadmap_and_a_different_one_does_not() -> None:
    planner, query = _slide_planner()
    c = query.constraint
    planner.plan(query.start, query.start, constraint=c, time_limit_s=5.0, seed=0)
    assert planner.manifold_count == 1
    twin = dataclasses.replace(c, object=dataclasses.replace(c.object))  # new objects, same values
    assert twin.object is not c.object
    planner.plan(query.start, query.start, constraint=twin, time_limit_s=5.0, seed=0)
    assert planner.manifold_count == 1, "an equal held object must share the manifold's roadmap"
    (part,) = c.object.parts
    smaller = dataclasses.replace(c.object, parts=(Part(shape=Box(size=(0.04, 0.04, 0.06)), mass=part.mass,
                                                         pose=part.pose),))
    planner.plan(query.start, query.start, constraint=dataclasses.replace(c, object=smaller),
                 time_limit_s=5.0, seed=0)
    assert planner.manifold_count == 2, "a held object of another shape is another manifold"


def test_the_least_recently_used_roadmap_is_evicted_past_the_bound() -> None:
    planner, query = _slide_planner(max_roadmaps=2)
    q = query.start

    def free(opening: float):
        return planner.plan(q, q, gripper_opening_m=opening, time_limit_s=5.0, seed=0)

    free(0.02)
    free(0.04)
    free(0.02)                      # touch: 0.04 is now the least recently used
    free(0.06)                      # a third manifold evicts 0.04
    assert planner.manifold_count == 2
    assert free(0.02).stats.roadmap_reused
    assert free(0.06).stats.roadmap_reused
    assert not free(0.04).stats.roadmap_reused, "the evicted roadmap is rebuilt"
    assert planner.manifold_count == 2


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "8"])
def test_a_bad_roadmap_bound_is_refused(bad) -> None:
    query = load_query(shared_path("queries", "peer", "unconstrained.json"))
    with pytest.raises(InvalidArgumentError, match="max_roadmaps"):
        MotionPlanner(Scene.from_query(query), max_roadmaps=bad)


# ------------------------------------------------------------------ one gravity


def test_the_simulator_and_the_grasp_quality_use_one_gravity() -> None:
    pytest.importorskip("mujoco", reason="the simulator needs MuJoCo (regrasp[sim])")
    from regrasp.sim import build_model, gravity_torque

    spec = load_scene(shared_path("scenes", "direct-cereal.json"))
    grasp = pose_from_xyz_rpy([0.05, 0.0, 0.24], [0.0, np.pi / 2, 0.0])
    model, _ = build_model(spec, grasp)
    np.testing.assert_allclose(model.opt.gravity, [0.0, 0.0, -GRAVITY_M_S2])
    expected = holding_torques(grasp[None], true_center_of_mass(spec.object), spec.object.mass,
                               object_pose=spec.object.start)[0]
    assert gravity_torque(spec, grasp) == pytest.approx(expected, rel=1e-12)
