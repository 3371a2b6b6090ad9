"""Issue 12: every kind of bad input an independent fuzzer found escaping is refused where
it enters, with the library's own error naming the field, the value and what is allowed.

One table per entry point (files, the array boundary, URDFs, the command line); each
row is one kind from the issue. The silently wrong answers are checked on the answer:
a huge time limit solves, a tiny max_step is refused rather than producing far-apart
waypoints.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from conftest import shared_path
from regrasp import _lazyprm
from regrasp.collision import CollisionChecker
from regrasp.errors import InvalidArgumentError, RegraspError, RobotModelError, SceneError
from regrasp.io import load_query, load_scene, parse_query
from regrasp.kinematics import frame_pose, grasp_pose, solve_ik
from regrasp.motion import MotionPlanner, PlannerSettings, check_path
import regrasp
from regrasp.robots import load_robot
from regrasp.scene import Scene
from regrasp.specs import Box, Part, RobotSpec
from regrasp.trajectory import PathStatus

SRC = Path(regrasp.__file__).resolve().parents[1]
"""Where the regrasp under test lives (`src/` or site-packages): the CLI child imports the same one."""


def _query(name: str = "unconstrained") -> dict:
    return json.loads(shared_path("queries", "peer", f"{name}.json").read_text())


def _pointer(fn: Callable[[], Any]) -> str:
    with pytest.raises(SceneError) as info:
        fn()
    return info.value.pointer


# --------------------------------------------------------------------------- core: silently wrong answers


@pytest.mark.parametrize("limit", [1e10, 1e300, math.inf, 10**400], ids=["1e10", "1e300", "inf", "10**400"])
def test_a_huge_time_limit_is_a_long_limit_not_a_timeout(limit: float) -> None:
    """1e10 s once overflowed the core's nanosecond deadline and answered `timeout` in 1 ms."""
    planner = MotionPlanner(Scene.from_query(load_query(shared_path("queries", "peer", "unconstrained.json"))))
    query = load_query(shared_path("queries", "peer", "unconstrained.json"))
    world = planner.fresh_checker().world
    robot = planner.scene.robot
    prm = _lazyprm.LazyPRM(world, robot.lower, robot.upper, PlannerSettings())
    q0, q1 = planner.scene.joint_vector(query.start), planner.scene.joint_vector(query.goal)
    core = prm.plan(q0, q1, limit, 0)
    assert core.status is PathStatus.SOLVED
    assert check_path(planner.scene, core.path, checker=planner.fresh_checker()) == []
    result = planner.plan(query.start, query.goal, time_limit_s=limit, seed=0)
    assert result.solved


@pytest.mark.parametrize(("field", "value"), [
    ("max_step", 1e-12), ("max_step", 0.0), ("resolution_m", 1e-300), ("interp_step", 1e-300),
    ("escape_step_m", 1e-300), ("batch", 2**31), ("k_neighbors", 2**31), ("tree_rounds", 2**31 - 1),
    ("max_newton", 2**31 - 1), ("batch", 1.5), ("k_neighbors", True), ("max_step", complex(0.01, 1)),
    ("lazy_trees", 1), ("tolerance", math.nan),
])
def test_planner_settings_out_of_the_cores_range_are_refused(field: str, value: Any) -> None:
    """max_step=1e-12 once wrapped the step count and 'solved' with waypoints 0.96 rad apart."""
    with pytest.raises(InvalidArgumentError) as info:
        PlannerSettings(**{field: value})
    assert info.value.name == field and "must be" in str(info.value)


def test_the_core_refuses_settings_the_python_side_would() -> None:
    planner = MotionPlanner(Scene.from_query(load_query(shared_path("queries", "peer", "unconstrained.json"))))
    robot = planner.scene.robot
    from dataclasses import asdict  # noqa: PLC0415
    from types import SimpleNamespace  # noqa: PLC0415

    for field, value in (("max_step", 1e-12), ("batch", 2**31), ("k_neighbors", 2**63)):
        values = SimpleNamespace(**asdict(PlannerSettings()) | {field: value})
        with pytest.raises(InvalidArgumentError, match=field) as info:
            _lazyprm.LazyPRM(planner.fresh_checker().world, robot.lower, robot.upper, values)
        assert info.value.name == field
    incomplete = SimpleNamespace(**{k: v for k, v in asdict(PlannerSettings()).items() if k != "batch"})
    with pytest.raises(InvalidArgumentError, match="batch"):
        _lazyprm.LazyPRM(planner.fresh_checker().world, robot.lower, robot.upper, incomplete)


@pytest.fixture(scope="module")
def query_scene() -> Scene:
    return Scene.from_query(load_query(shared_path("queries", "peer", "unconstrained.json")))


def _checker(scene: Scene) -> CollisionChecker:
    checker = scene.make_checker()
    checker.set_object((Part(shape=Box(size=(0.05, 0.05, 0.1)), mass=0.1, pose=np.eye(4)),))
    return checker


COMPLEX_CALLS: list[tuple[str, Callable[[Scene, np.ndarray], Any]]] = [
    ("is_valid", lambda s, q: _checker(s).is_valid(q)),
    ("contacts", lambda s, q: _checker(s).contacts(q)),
    ("is_valid_batch", lambda s, q: _checker(s).is_valid_batch(q[None, :])),
    ("is_path_valid", lambda s, q: _checker(s).is_path_valid([q, q])),
    ("is_edge_valid", lambda s, q: _checker(s).is_edge_valid(q, q)),
    ("place_object", lambda s, q: _checker(s).place_object(np.eye(4) + 1e-3j)),
    ("attach_object", lambda s, q: _checker(s).attach_object(np.eye(4) + 1e-3j)),
    ("frame_pose", lambda s, q: frame_pose(s.robot, s.make_data(), q)),
    ("core plan", lambda s, q: _lazyprm.LazyPRM(_checker(s).world, s.robot.lower, s.robot.upper,
                                                               PlannerSettings()).plan(q, q.real, 1.0, 0)),
    ("core lower", lambda s, q: _lazyprm.LazyPRM(_checker(s).world, s.robot.lower + 0j, s.robot.upper,
                                                                PlannerSettings())),
]


@pytest.mark.parametrize(("name", "call"), COMPLEX_CALLS, ids=[c[0] for c in COMPLEX_CALLS])
def test_complex_arrays_are_refused_not_truncated(query_scene: Scene, name: str,
                                                  call: Callable[[Scene, np.ndarray], Any]) -> None:
    """numpy would keep the real part silently; a complex joint vector is a caller's bug."""
    q = query_scene.q_init.astype(complex) + 1e-3j
    with pytest.raises(InvalidArgumentError, match="real numbers|complex"):
        call(query_scene, q)


def test_is_path_valid_checks_every_waypoint_before_answering(query_scene: Scene) -> None:
    """Found by bench_fuzz: a path whose first waypoint collides answered False before its
    later NaN waypoints were looked at."""
    checker = _checker(query_scene)
    colliding = query_scene.q_init.copy()
    colliding[2] = query_scene.robot.upper[2]  # any q: the NaN must be refused whatever the first answer
    with pytest.raises(InvalidArgumentError, match="^path: "):
        checker.is_path_valid([colliding, np.full(query_scene.robot.nq, np.nan)])


@pytest.mark.parametrize("bad", [np.array(["0.1"] * 8), np.ones(8, dtype=bool), [None] * 8, "01234567"])
def test_strings_booleans_and_objects_are_not_joint_vectors(query_scene: Scene, bad: Any) -> None:
    with pytest.raises(InvalidArgumentError, match="^q: "):
        _checker(query_scene).is_valid(bad)


def test_solve_ik_refuses_a_sheared_target(query_scene: Scene) -> None:
    """A shear once came back with 'solutions' for a pose no rigid grasp frame can take."""
    target = grasp_pose(query_scene.robot, query_scene.make_data(), query_scene.q_init)
    for bad in (target @ np.diag([1.0, 1.3, 1.0, 1.0]), target + np.r_[0, 0, 0, 0.1][:, None] @ np.r_[1, 0, 0, 0][None],
                target * np.r_[1, 1, 1, 0.0][:, None] + 0.0):
        bad = np.array(bad)
        with pytest.raises(InvalidArgumentError, match="^target: "):
            solve_ik(query_scene.robot, query_scene.make_data(), bad, rng=np.random.default_rng(0))
    flipped = target.copy()
    flipped[:3, 0] *= -1  # a reflection: orthonormal, det -1
    with pytest.raises(InvalidArgumentError, match="det"):
        solve_ik(query_scene.robot, query_scene.make_data(), flipped, rng=np.random.default_rng(0))


@pytest.mark.parametrize("frame", ["", "nope", 3, b"gripper_link"])
def test_frame_pose_refuses_unknown_and_empty_frames(query_scene: Scene, frame: Any) -> None:
    """frame="" once returned the end-effector pose: only None means the default."""
    with pytest.raises(InvalidArgumentError, match="^frame: no frame named"):
        frame_pose(query_scene.robot, query_scene.make_data(), query_scene.q_init, frame=frame)
    assert frame_pose(query_scene.robot, query_scene.make_data(), query_scene.q_init, frame=None).shape == (4, 4)


@pytest.mark.parametrize("grasp", [np.eye(3), np.eye(4)[:3], np.full((4, 4), np.nan), np.diag([2.0, 1, 1, 1])])
def test_attach_object_refuses_what_is_not_a_rigid_4x4(query_scene: Scene, grasp: np.ndarray) -> None:
    """A 3x3 grasp once raised a bare IndexError."""
    with pytest.raises(InvalidArgumentError, match="^grasp: "):
        _checker(query_scene).attach_object(grasp)


@pytest.mark.parametrize("seed", [2**64, 2**70, -1, 1.0, True])
def test_seeds_outside_64_bits_are_refused_by_name(query_scene: Scene, seed: Any) -> None:
    """A seed of 2**64 once raised OverflowError from the core."""
    planner = MotionPlanner(query_scene)
    with pytest.raises(InvalidArgumentError, match="^seed: "):
        planner.plan(query_scene.q_init, query_scene.q_init, seed=seed)
    prm = _lazyprm.LazyPRM(_checker(query_scene).world, query_scene.robot.lower, query_scene.robot.upper,
                           PlannerSettings())
    with pytest.raises(InvalidArgumentError, match="^seed: "):
        prm.plan(query_scene.q_init, query_scene.q_init, 1.0, seed)
    assert planner.plan(query_scene.q_init, query_scene.q_init, seed=2**64 - 1, time_limit_s=5).solved


def test_core_indices_and_integers_name_their_argument(query_scene: Scene) -> None:
    world = _checker(query_scene).world
    with pytest.raises(IndexError, match="^body: "):
        world.set_object_attached(2**63, np.eye(4))
    with pytest.raises(IndexError, match="^geom: "):
        world.set_finger(2**40, True)
    with pytest.raises(InvalidArgumentError, match="^resolution_m: "):
        world.is_edge_valid(query_scene.q_init, query_scene.robot.upper, 1e-300, check_ends=False)
    with pytest.raises(InvalidArgumentError, match="^resolution_m: "):
        world.is_edge_valid(query_scene.q_init, query_scene.q_init, 10**400)


# --------------------------------------------------------------------------- files


def test_a_query_naming_an_unknown_joint_is_refused_at_its_pointer() -> None:
    doc = _query()
    doc["start"] = {"no_such_joint": 0.1}
    assert _pointer(lambda: parse_query(doc)) == "/start/no_such_joint"
    doc = _query()
    doc["robot"]["planning_joints"] = doc["robot"].get("planning_joints", ["torso_lift_joint"])[:-1] + ["nope"]
    assert _pointer(lambda: parse_query(doc)).startswith("/robot/planning_joints/")


def test_a_full_vector_must_match_the_default_planning_joints() -> None:
    """A 9-value start once loaded when planning_joints was omitted."""
    doc = _query()
    doc["robot"].pop("planning_joints", None)
    doc["start"] = [0.1] * 9
    assert _pointer(lambda: parse_query(doc)) == "/start"


TETRA_OBJ = "v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0 0 0.1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n"


def _stl_facets(*triangles: tuple) -> bytes:
    body = "".join("facet normal 0 0 1\nouter loop\n" + "".join(f"vertex {x} {y} {z}\n" for x, y, z in t)
                   + "endloop\nendfacet\n" for t in triangles)
    return f"solid m\n{body}endsolid m\n".encode()


BAD_MESHES: list[tuple[str, str, bytes | str]] = [
    ("degenerate STL (a line)", "line.stl", _stl_facets(((0, 0, 0), (0.1, 0, 0), (0.2, 0, 0)))),
    ("one-point OBJ", "point.obj", "v 0 0 0\nf 1 1 1\n"),
    ("coordinates of 1e300", "huge.stl", _stl_facets(((0, 0, 0), (1e300, 0, 0), (0, 1e300, 0)))),
    ("coordinates of 1e5 m", "big.obj", TETRA_OBJ.replace("0.1", "1e5")),
    ("empty STL", "empty.stl", b"solid x\nendsolid x\n"),
    ("not a mesh at all", "junk.ply", b"ply\nthis is not a ply file\n"),
]


@pytest.mark.parametrize(("label", "name", "content"), BAD_MESHES, ids=[m[0] for m in BAD_MESHES])
def test_a_degenerate_mesh_is_refused_at_its_pointer(tmp_path: Path, label: str, name: str,
                                                     content: bytes | str) -> None:
    """These once failed only at the core's vertices check, when a checker was built."""
    path = tmp_path / name
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    doc = json.loads(shared_path("scenes", "direct-can.json").read_text())
    doc.setdefault("obstacles", []).append({"name": "rock", "shape": "mesh", "file": str(path),
                                            "pose": {"xyz": [2.0, 2.0, 0.0], "rpy": [0, 0, 0]}})
    (tmp_path / "scene.json").write_text(json.dumps(doc))
    with pytest.raises(SceneError) as info:
        load_scene(tmp_path / "scene.json")
    assert info.value.pointer == f"/obstacles/{len(doc['obstacles']) - 1}/file"
    assert name in str(info.value)


def test_a_good_mesh_loads(tmp_path: Path) -> None:
    (tmp_path / "tetra.obj").write_text(TETRA_OBJ)
    doc = json.loads(shared_path("scenes", "direct-can.json").read_text())
    doc.setdefault("obstacles", []).append({"name": "rock", "shape": "mesh", "file": "tetra.obj",
                                            "pose": {"xyz": [2.0, 2.0, 0.0], "rpy": [0, 0, 0]}})
    (tmp_path / "scene.json").write_text(json.dumps(doc))
    spec = load_scene(tmp_path / "scene.json")
    checker = Scene.from_spec(spec).make_checker()
    assert checker.is_valid(Scene.from_spec(spec).q_init)


# --------------------------------------------------------------------------- URDFs


def _urdf(link_geometry: str = '<box size="0.1 0.1 0.1"/>', axis: str = "0 0 1", lower: str = "-1",
          upper: str = "1", extra: str = "") -> str:
    return f"""<robot name="arm">
  <link name="base"><collision><geometry><box size="0.2 0.2 0.1"/></geometry></collision></link>
  <link name="arm_link"><collision><origin xyz="0.3 0 0"/><geometry>{link_geometry}</geometry></collision></link>
  <link name="tool0"/>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="arm_link"/>
    <origin xyz="0 0 0.1"/><axis xyz="{axis}"/><limit lower="{lower}" upper="{upper}" effort="1" velocity="1"/></joint>
  <joint name="tool" type="fixed"><parent link="arm_link"/><child link="tool0"/><origin xyz="0.6 0 0"/></joint>
  {extra}
</robot>"""


BAD_URDFS: list[tuple[str, str, str]] = [
    ("box of size inf", _urdf('<box size="inf 0.1 0.1"/>'), "link 'arm_link'"),
    ("zero-size box", _urdf('<box size="0 0.1 0.1"/>'), "link 'arm_link'"),
    ("negative cylinder", _urdf('<cylinder radius="-0.05" length="0.2"/>'), "link 'arm_link'"),
    ("NaN sphere", _urdf('<sphere radius="nan"/>'), "link 'arm_link'"),
    ("zero joint axis", _urdf(axis="0 0 0"), "joint 'shoulder'"),
    ("lower above upper", _urdf(lower="1", upper="-1"), "joint 'shoulder'"),
    ("unparsable limit", _urdf(upper="one"), "joint 'shoulder'"),
    ("not XML", "<robot name='arm'><link", "not valid XML"),
]


@pytest.mark.parametrize(("label", "xml", "named"), BAD_URDFS, ids=[u[0] for u in BAD_URDFS])
def test_urdf_problems_are_errors_naming_the_link_or_joint(tmp_path: Path, label: str, xml: str,
                                                           named: str) -> None:
    """An inf box once loaded with its collision dropped (the link never collided); the
    others were refused late or by a bare exception."""
    (tmp_path / "arm.urdf").write_text(xml)
    with pytest.raises(RobotModelError, match=named):
        load_robot(RobotSpec(name="arm", urdf=tmp_path / "arm.urdf", end_effector="tool0"))
    doc = _query()
    doc["robot"] = {"name": "arm", "urdf": "arm.urdf", "end_effector": "tool0"}
    doc["start"], doc["goal"] = [0.0], [0.5]
    doc.pop("constraint", None)
    (tmp_path / "q.json").write_text(json.dumps(doc))
    with pytest.raises(SceneError, match=named) as info:
        load_query(tmp_path / "q.json")
    assert info.value.pointer == "/robot/urdf"


def test_a_good_urdf_builds_and_plans(tmp_path: Path) -> None:
    (tmp_path / "arm.urdf").write_text(_urdf())
    robot = load_robot(RobotSpec(name="arm", urdf=tmp_path / "arm.urdf", end_effector="tool0"))
    assert robot.planning_joints == ("shoulder",) and len(robot.collision_model.geometryObjects) == 2


def test_planning_joints_the_urdf_lacks_are_named(tmp_path: Path) -> None:
    """This once raised IndexError inside robots.build_custom."""
    (tmp_path / "arm.urdf").write_text(_urdf())
    with pytest.raises(RobotModelError, match="nope"):
        load_robot(RobotSpec(name="arm", urdf=tmp_path / "arm.urdf", end_effector="tool0", planning_joints=("nope",)))
    doc = _query()
    doc["robot"] = {"name": "arm", "urdf": "arm.urdf", "end_effector": "tool0", "planning_joints": ["shoulder", "nope"]}
    doc["start"], doc["goal"] = [0.0, 0.0], [0.5, 0.0]
    doc.pop("constraint", None)
    (tmp_path / "q.json").write_text(json.dumps(doc))
    assert _pointer(lambda: load_query(tmp_path / "q.json")) == "/robot/planning_joints/1"


# --------------------------------------------------------------------------- the command line


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "regrasp", *args], capture_output=True, text=True, timeout=300,
                          cwd=cwd, env={"PYTHONPATH": str(SRC), "PATH": "/usr/bin:/bin"})


def _bad_files(tmp_path: Path) -> dict[str, bytes]:
    query = _query()
    surrogate = json.dumps(query | {"name": "\ud800x"}).encode()
    scene = json.loads(shared_path("scenes", "direct-can.json").read_text())
    scene["robot"]["base"] = {"xyz": [1e300, 0, 0], "rpy": [0, 0, 0]}
    return {
        "invalid UTF-8": b'{"format": "regrasp.query/1", "name": "\xff\xfe"}',
        "UTF-16": json.dumps(query).encode("utf-16"),
        "5001-digit integer": b'{"format": "regrasp.query/1", "seed": ' + b"9" * 5001 + b"}",
        "100000-deep nesting": b"[" * 100_000 + b"]" * 100_000,
        "lone surrogate": surrogate,
        "base at 1e300": json.dumps(scene).encode(),
        "seed 2**64": json.dumps(query | {"seed": 2**64}).encode(),
        "empty file": b"",
        "a directory": b"",
    }


ISSUE_CLI_CASES = [("inspect", "invalid UTF-8"), ("inspect", "UTF-16"), ("inspect", "5001-digit integer"),
                   ("inspect", "100000-deep nesting"), ("inspect", "lone surrogate"), ("plan", "base at 1e300"),
                   ("motion", "seed 2**64"), ("check", "a directory")]


@pytest.mark.parametrize(("command", "label"), ISSUE_CLI_CASES, ids=[f"{c}-{l}" for c, l in ISSUE_CLI_CASES])
def test_the_cli_answers_the_issues_files_with_one_line_and_exit_code_2(tmp_path: Path, command: str,
                                                                          label: str) -> None:
    """The real executable: no traceback, no numpy warning before the line, exit code 2."""
    content = _bad_files(tmp_path)[label]
    path = tmp_path / ("dir" if label == "a directory" else "f.json")
    if label == "a directory":
        path.mkdir()
    else:
        path.write_bytes(content)
    args = {"inspect": ["inspect", str(path)], "plan": ["plan", str(path), "-o", "p.json", "--time-limit", "5"],
            "motion": ["motion", str(path), "-o", "p.json", "--time-limit", "5"],
            "check": ["check", str(path), str(path)]}[command]
    result = _cli(*args, cwd=tmp_path)
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2, (result.returncode, result.stderr[-800:])
    assert len(lines) == 1 and "Traceback" not in result.stderr and "Warning" not in result.stderr, lines
    assert lines[0].startswith(f"regrasp {command}: error: "), lines


def test_every_command_answers_every_broken_file_in_one_line(tmp_path: Path) -> None:
    """All four file commands on all the broken files, through `cli.main` in a child."""
    from fuzzkit import run_in_child  # noqa: PLC0415

    for label, content in _bad_files(tmp_path).items():
        name = label.replace(" ", "_").replace("*", "")
        if label == "a directory":
            (tmp_path / name).mkdir()
        else:
            (tmp_path / name).write_bytes(content)
    result = run_in_child(f"""
import json
from pathlib import Path
import fuzzkit
escapes = []
for path in sorted(Path({str(tmp_path)!r}).iterdir()):
    for argv in (["inspect", str(path)], ["plan", str(path), "-o", "p.json", "--time-limit", "5"],
                 ["motion", str(path), "-o", "p.json", "--time-limit", "5"], ["check", str(path), str(path)]):
        escapes += [f"{{path.name}}:{{argv[0]}}:{{e}}" for e in fuzzkit.check_cli(argv)]
print(json.dumps({{"escapes": escapes}}))
""", cwd=tmp_path)
    assert result["escapes"] == []


def test_inspect_accepts_a_query_that_starts_with_a_bom(tmp_path: Path) -> None:
    """The loader accepts a UTF-8 BOM; inspect once decoded the file itself and refused it."""
    path = tmp_path / "bom.json"
    path.write_bytes(b"\xef\xbb\xbf" + shared_path("queries", "peer", "slide.json").read_bytes())
    result = _cli("inspect", str(path), cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("query ")


@pytest.mark.parametrize("args", [["--seed", str(2**64)], ["--seed", "-1"], ["--seed", "x"],
                                  ["--time-limit", "nan"], ["--time-limit", "-1"], ["--time-limit", "inf"]])
def test_motion_flags_out_of_range_are_one_line(tmp_path: Path, args: list[str]) -> None:
    """`regrasp motion --seed 2**64` once printed a traceback."""
    query = shared_path("queries", "peer", "unconstrained.json")
    result = _cli("motion", str(query), "-o", "p.json", *args, cwd=tmp_path)
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert "Traceback" not in result.stderr and args[0] in result.stderr


def test_motion_with_the_largest_seed_solves(tmp_path: Path) -> None:
    query = shared_path("queries", "peer", "unconstrained.json")
    result = _cli("motion", str(query), "-o", "p.json", "--seed", str(2**64 - 1), cwd=tmp_path)
    assert result.returncode == 0, result.stderr


def test_library_errors_are_regrasp_errors() -> None:
    """The classes the boundary raises are the library's own (and the builtin kinds old
    callers catch)."""
    from regrasp.errors import IndexOutOfRangeError  # noqa: PLC0415

    assert issubclass(IndexOutOfRangeError, RegraspError) and issubclass(IndexOutOfRangeError, IndexError)
    assert issubclass(InvalidArgumentError, ValueError)
