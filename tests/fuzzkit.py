"""Fuzz cases and their oracles for bad input (issue 12), shared by the three fuzz test
families (`test_fuzz_files.py`, `test_fuzz_arrays.py`, `test_fuzz_cli.py`) and the long
run in `benchmarks/bench_fuzz.py`.

A case is drawn with Hypothesis strategies and judged by a `check_*` function that
returns the escapes it found, each a short kind (``"foreign-exception:TypeError"``,
``"accepted-bad-input:is_valid"``, ``"wrong-answer:contacts"``...); an empty list means
the input was handled. An escape is what issue 12 defines: an exception other than the
library's own, an error that names no field, a silently wrong answer, or (on the
command line) a traceback, a second line or an exit code other than 0, 1 or 2.

The risky calls go into the compiled core, so every family runs its cases in a child
process (`run_in_child`): a crash there fails the calling test instead of killing the run.
"""

from __future__ import annotations

import contextlib
import io as _io
import json
import math
import os
import subprocess
import sys
import textwrap
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from hypothesis import strategies as st

import regrasp

HERE = Path(__file__).resolve().parent
SRC = Path(regrasp.__file__).resolve().parents[1]
"""Where the regrasp this test process imported lives (`src/` in a development tree,
site-packages when installed): a child process must import the same one."""


# --------------------------------------------------------------------------- child processes


def run_in_child(code: str, *, timeout: float = 600.0, cwd: Path | None = None) -> dict:
    """Run `code` in a fresh interpreter that sees `src/` and `tests/`; it must print one
    JSON object as its last stdout line, which is returned. A crash (signal), a hang or
    a Python error in the child raises AssertionError with its stderr."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(SRC), str(HERE)])}
    proc = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True,
                          timeout=timeout, env=env, cwd=cwd)
    if proc.returncode != 0:
        how = f"signal {-proc.returncode}" if proc.returncode < 0 else f"exit code {proc.returncode}"
        raise AssertionError(f"fuzz child failed ({how}); a crash of the compiled core ends here:\n"
                             f"{proc.stderr[-4000:]}")
    lines = [ln for ln in proc.stdout.strip().splitlines() if ln.startswith("{")]
    if not lines:
        raise AssertionError(f"fuzz child printed no result:\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")
    return json.loads(lines[-1])


# --------------------------------------------------------------------------- judging exceptions


def judge_exception(exc: BaseException) -> str | None:
    """None when `exc` is a proper refusal: the library's own error, naming where."""
    from regrasp.errors import InvalidArgumentError, RegraspError, SceneError  # noqa: PLC0415

    if not isinstance(exc, RegraspError):
        return f"foreign-exception:{type(exc).__name__}"
    if isinstance(exc, InvalidArgumentError) and not exc.name:
        return "unnamed-error"
    if isinstance(exc, SceneError) and not exc.pointer:
        return "unnamed-error"
    if not str(exc).strip():
        return "unnamed-error"
    return None


# --------------------------------------------------------------------------- JSON values


def json_scalars() -> st.SearchStrategy:
    """Scalars a hostile file holds: huge and tiny numbers, odd strings, booleans, null."""
    return st.one_of(
        st.none(), st.booleans(),
        st.integers(min_value=-2**70, max_value=2**70),
        st.sampled_from([0, -1, 1, 2**31, 2**63, 2**64, 10**30, 10**400]),
        st.floats(allow_nan=False, allow_infinity=False),
        st.sampled_from([0.0, -0.0, 1e300, -1e300, 5e-324, 1e-12, 1e10, 1e6, 0.5, 3.0]),
        st.text(max_size=8),
        st.sampled_from(["", "\ud800", "fetch", "panda", "box", "mesh", "slide", "nan", "1e999", "\x00",
                         "regrasp.scene/1", "regrasp.query/1"]),
    )


def json_values() -> st.SearchStrategy:
    return st.recursive(json_scalars(), lambda inner: st.one_of(
        st.lists(inner, max_size=5), st.dictionaries(st.text(max_size=6), inner, max_size=4)), max_leaves=12)


def pointers(doc: Any, prefix: str = "") -> list[str]:
    """Every JSON pointer inside `doc` (containers and leaves, not the root)."""
    out: list[str] = []
    items = doc.items() if isinstance(doc, dict) else enumerate(doc) if isinstance(doc, list) else ()
    for key, value in items:
        p = f"{prefix}/{str(key).replace('~', '~0').replace('/', '~1')}"
        out.append(p)
        out += pointers(value, p)
    return out


def _parent(doc: Any, pointer: str) -> tuple[Any, str]:
    tokens = [t.replace("~1", "/").replace("~0", "~") for t in pointer.split("/")[1:]]
    node = doc
    for t in tokens[:-1]:
        node = node[int(t)] if isinstance(node, list) else node[t]
    return node, tokens[-1]


def resolves(doc: Any, pointer: str) -> bool:
    """Whether an error pointer names a place in `doc` (or a missing key of an object there)."""
    if pointer in ("", "/"):
        return True
    tokens = [t.replace("~1", "/").replace("~0", "~") for t in pointer.split("/")[1:]]
    node = doc
    for i, t in enumerate(tokens):
        if isinstance(node, dict):
            if t not in node:
                return i == len(tokens) - 1  # a missing required field
            node = node[t]
        elif isinstance(node, list):
            if not t.isdigit() or int(t) >= len(node):
                return False
            node = node[int(t)]
        else:
            return False
    return True


@st.composite
def mutated_docs(draw: st.DrawFn, doc: dict, max_mutations: int = 3) -> dict:
    """`doc` with 1..max_mutations of its fields replaced, deleted or given a sibling."""
    doc = json.loads(json.dumps(doc))
    for _ in range(draw(st.integers(1, max_mutations))):
        where = pointers(doc)
        if not where:
            break
        pointer = draw(st.sampled_from(where))
        parent, key = _parent(doc, pointer)
        op = draw(st.sampled_from(["replace", "replace", "replace", "delete", "insert", "perturb", "perturb"]))
        value = draw(json_values())
        current = parent[int(key)] if isinstance(parent, list) else parent[key]
        if op == "perturb":  # a plausible value: the same number moved a little (often still valid)
            if isinstance(current, (int, float)) and not isinstance(current, bool):
                value = current * (1 + draw(st.floats(-0.05, 0.05))) + draw(st.sampled_from([0.0, 0.01, -0.01]))
            else:
                value = current
            op = "replace"
        if isinstance(parent, list):
            i = int(key)
            if op == "delete":
                del parent[i]
            elif op == "insert":
                parent.insert(i, value)
            else:
                parent[i] = value
        elif op == "delete":
            del parent[key]
        elif op == "insert":
            parent[draw(st.text(max_size=5))] = value
        else:
            parent[key] = value
    return doc


# --------------------------------------------------------------------------- the array boundary


@dataclass
class ArrayContext:
    """What the array cases call into: a scene, checkers, the reference checker, a planner."""

    scene: Any
    checker: Any
    bare: Any  # no object: comparable with the reference checker
    reference: Any
    data: Any
    lazyprm: Any
    counts: dict = field(default_factory=dict)

    @classmethod
    def build(cls, query_path: str) -> "ArrayContext":
        from regrasp import _lazyprm  # noqa: PLC0415
        from regrasp.collision import CollisionChecker, ReferenceChecker  # noqa: PLC0415
        from regrasp.io import load_query  # noqa: PLC0415
        from regrasp.motion import PlannerSettings  # noqa: PLC0415
        from regrasp.scene import Scene  # noqa: PLC0415
        from regrasp.specs import Box, Part  # noqa: PLC0415

        scene = Scene.from_query(load_query(query_path))
        checker = scene.make_checker()
        checker.set_object((Part(shape=Box(size=(0.06, 0.06, 0.12)), mass=0.2, pose=np.eye(4)),))
        pose = np.eye(4)
        pose[:3, 3] = (0.7, 0.0, 0.80)
        checker.place_object(pose)
        bare = CollisionChecker(scene.robot, scene.table, scene.obstacles)
        reference = ReferenceChecker(scene.robot, scene.table, scene.obstacles)
        prm = _lazyprm.LazyPRM(bare.world, scene.robot.lower, scene.robot.upper)
        prm.configure(**asdict(PlannerSettings()))
        return cls(scene=scene, checker=checker, bare=bare, reference=reference, data=scene.make_data(), lazyprm=prm)


ARRAY_CALLS = ("is_valid", "contacts", "is_valid_batch", "is_path_valid", "is_edge_valid", "body_poses",
               "place_object", "attach_object", "frame_pose", "solve_ik", "core_plan")
DTYPES = ("float64", "float32", "int64", "uint8", "complex128", "bool", "<U4", "object")


@st.composite
def raw_arrays(draw: st.DrawFn, nq: int, kind: str) -> Any:
    """An argument for a `kind` slot ("q", "qs", "T"): usually nearly right, often wrong in
    one way (dtype, shape, a NaN, a shear, a huge value)."""
    if kind == "T":
        shape = draw(st.sampled_from([(4, 4), (4, 4), (4, 4), (3, 3), (3, 4), (16,), (4, 4, 1), ()]))
    elif kind == "qs":
        shape = draw(st.sampled_from([(3, nq), (1, nq), (0, nq), (2, nq + 1), (nq,), (2, 2, nq)]))
    else:
        shape = draw(st.sampled_from([(nq,), (nq,), (nq,), (nq - 1,), (nq + 1,), (), (1, nq), (0,)]))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    if kind == "T":
        from scipy.spatial.transform import Rotation  # noqa: PLC0415

        base = np.eye(4)
        base[:3, :3] = Rotation.random(random_state=rng).as_matrix()
        base[:3, 3] = rng.uniform(-1, 1, 3)
        flat = np.resize(base.ravel(), int(np.prod(shape)) if shape else 1)
    else:
        flat = rng.uniform(-3.2, 3.2, int(np.prod(shape)) if shape else 1)
    spoil = draw(st.sampled_from(["none", "none", "none", "nan", "inf", "huge", "shear", "tiny"]))
    if flat.size and spoil != "none":
        i = int(rng.integers(flat.size))
        flat[i] = {"nan": math.nan, "inf": math.inf, "huge": 1e300, "shear": flat[i] + 0.3, "tiny": 5e-324}[spoil]
    arr = flat.reshape(shape) if shape else flat[0]
    dtype = draw(st.sampled_from(DTYPES[:1] * 6 + DTYPES))
    if dtype == "complex128":
        return np.asarray(arr, dtype=complex) + 1j * draw(st.sampled_from([0.0, 1e-3, 1.0]))
    if dtype == "object":
        out = np.asarray(arr, dtype=object)
        if out.size:
            out.flat[0] = draw(st.sampled_from([None, "0.1", 0.1, [1.0], 2**80]))
        return out
    if dtype == "<U4":
        return np.asarray(arr).astype("<U4")
    if dtype == "float32":
        with np.errstate(all="ignore"):
            return np.asarray(arr, dtype=np.float32)
    with np.errstate(all="ignore"):
        return np.asarray(arr).astype(dtype) if dtype != "float64" else np.asarray(arr, dtype=float)


def _real_finite(x: Any, shape_ok) -> bool:
    """Independent of the library: real numeric data (an object array only of real
    numbers), a shape `shape_ok` accepts, every value finite."""
    import numbers  # noqa: PLC0415

    try:
        arr = np.asarray(x)
        if arr.dtype == object:
            if not all(isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_)) for v in arr.flat):
                return False
            arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError, OverflowError):
        return False
    if arr.dtype.kind not in "iuf" or not shape_ok(arr.shape):
        return False
    with np.errstate(all="ignore"):
        return bool(np.all(np.isfinite(arr.astype(float))))


def _rigid(x: Any) -> bool:
    if not _real_finite(x, lambda s: s == (4, 4)):
        return False
    t = np.asarray(x, dtype=float)
    r = t[:3, :3]
    return bool(np.max(np.abs(r.T @ r - np.eye(3))) <= 1e-6 and np.linalg.det(r) > 0
                and np.max(np.abs(t[3] - (0, 0, 0, 1))) <= 1e-6)


def check_array_case(ctx: ArrayContext, call: str, a: Any, b: Any, limit: Any = 1.0, seed: Any = 0) -> list[str]:
    """Call one public array function with (a, b) and judge both what it raised and what it answered."""
    from regrasp.kinematics import frame_pose, grasp_pose, solve_ik  # noqa: PLC0415

    nq = ctx.scene.robot.nq
    if call == "core_plan" and not (isinstance(limit, (int, float)) and limit <= 0.5):
        b = a  # a long limit only where the answer is immediate (start = goal): no hang
    is_q = lambda x: _real_finite(x, lambda s: s == (nq,))  # noqa: E731
    accepts = {
        "is_valid": is_q(a), "contacts": is_q(a), "body_poses": is_q(a), "frame_pose": is_q(a),
        "is_valid_batch": _real_finite(a, lambda s: len(s) == 2 and s[1] == nq),
        "is_path_valid": _real_finite(a, lambda s: (len(s) == 2 and s[1] == nq) or 0 in s),
        "is_edge_valid": is_q(a) and is_q(b),
        "place_object": _rigid(a), "attach_object": _rigid(a), "solve_ik": _rigid(a),
        "core_plan": is_q(a) and is_q(b),
    }[call]
    ctx.counts[call] = ctx.counts.get(call, 0) + 1
    try:
        if call == "is_valid":
            out = ctx.checker.is_valid(a)
        elif call == "contacts":
            out = ctx.checker.contacts(a)
        elif call == "body_poses":
            out = ctx.checker.body_poses(a)
        elif call == "is_valid_batch":
            out = ctx.checker.is_valid_batch(a)
        elif call == "is_path_valid":
            out = ctx.checker.is_path_valid(a)
        elif call == "is_edge_valid":
            out = ctx.checker.is_edge_valid(a, b)
        elif call == "place_object":
            out = ctx.checker.place_object(a)
        elif call == "attach_object":
            out = ctx.checker.attach_object(a)
        elif call == "frame_pose":
            out = frame_pose(ctx.scene.robot, ctx.data, a)
        elif call == "solve_ik":
            out = solve_ik(ctx.scene.robot, ctx.data, a, rng=np.random.default_rng(0), max_solutions=1,
                           settings=_quick_ik())
        else:
            out = ctx.lazyprm.plan(a, b, limit, seed)
    except Exception as exc:  # noqa: BLE001 - judged
        kind = judge_exception(exc)
        if kind:
            return [f"{kind}:{call}"]
        if accepts and call not in ("core_plan", "is_edge_valid", "is_path_valid"):  # edges may be too long
            return [f"refused-valid-input:{call}"]
        return []
    finally:
        if call in ("place_object", "attach_object"):
            pose = np.eye(4)
            pose[:3, 3] = (0.7, 0.0, 0.80)
            ctx.checker.place_object(pose)
    if not accepts:
        return [f"accepted-bad-input:{call}"]
    # the answer itself
    robot = ctx.scene.robot
    if call == "is_valid":
        if out != (len(ctx.checker.contacts(a)) == 0):
            return ["wrong-answer:is_valid-vs-contacts"]
        q = np.asarray(a, dtype=float)
        if np.all((q >= robot.lower) & (q <= robot.upper)) and ctx.bare.is_valid(q) != ctx.reference.is_valid(q):
            return ["wrong-answer:is_valid-vs-reference"]
    if call == "is_valid_batch":
        rows = np.asarray(a, dtype=float)
        if list(out) != [ctx.checker.is_valid(r) for r in rows]:
            return ["wrong-answer:is_valid_batch"]
    if call == "frame_pose" and not _rigid(out):
        return ["wrong-answer:frame_pose-not-rigid"]
    if call == "solve_ik":
        for q in out:
            err = np.max(np.abs(grasp_pose(robot, ctx.data, q) - np.asarray(a, dtype=float)))
            if err > 1e-2 or np.any(q < robot.lower - 1e-9) or np.any(q > robot.upper + 1e-9):
                return ["wrong-answer:solve_ik"]
    if call == "core_plan":
        path = out.path
        if out.solved:
            steps = np.max(np.abs(np.diff(path, axis=0))) if len(path) > 1 else 0.0
            if steps > 0.05 + 1e-9 or not np.allclose(path[0], a) or not np.allclose(path[-1], b):
                return ["wrong-answer:core_plan-path"]
    return []


def _quick_ik():
    from regrasp.kinematics import IkSettings  # noqa: PLC0415

    return IkSettings(restarts=2, max_iterations=60)


@st.composite
def array_cases(draw: st.DrawFn, nq: int) -> tuple:
    call = draw(st.sampled_from(ARRAY_CALLS))
    slot = {"is_valid_batch": "qs", "is_path_valid": "qs", "place_object": "T", "attach_object": "T",
            "solve_ik": "T"}.get(call, "q")
    a = draw(raw_arrays(nq, slot))
    b = draw(raw_arrays(nq, "q"))
    limit = draw(st.sampled_from([0.2, 0.5, 1e10, math.inf, 10**400, 0.0, -1.0, math.nan, "1", 1j]))
    seed = draw(st.one_of(st.integers(0, 2**64 - 1), st.sampled_from([2**64, -1, 2**100, 1.5, True, None])))
    return call, a, b, limit, seed


# --------------------------------------------------------------------------- planner settings and seeds


def settings_values() -> st.SearchStrategy:
    return st.one_of(st.integers(-2**70, 2**70), st.sampled_from([0, 1, 2**31 - 1, 2**31, 2**63, 2**64]),
                     st.floats(), st.sampled_from([1e-12, 1e-300, 5e-324, 1e-4, 0.01, 0.05, 1e300]),
                     st.booleans(), st.none(), st.text(max_size=3), st.complex_numbers(max_magnitude=2))


def check_settings_case(name: str, value: Any) -> list[str]:
    """`PlannerSettings(name=value)` is refused by name, or accepted only within the core's range."""
    from regrasp import _lazyprm  # noqa: PLC0415
    from regrasp.motion import MAX_JOINT_STEP, PlannerSettings  # noqa: PLC0415

    try:
        PlannerSettings(**{name: value})
    except Exception as exc:  # noqa: BLE001
        kind = judge_exception(exc)
        return [f"{kind}:PlannerSettings.{name}"] if kind else []
    kind, lo, hi, lo_open = _lazyprm.SETTINGS[name]
    ok = (isinstance(value, bool) if kind == "bool" else
          isinstance(value, int) and not isinstance(value, bool) and lo <= value <= hi if kind == "int" else
          isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
          and (value > lo if lo_open else value >= lo) and value <= hi)
    if name == "max_step" and ok:
        ok = value <= MAX_JOINT_STEP
    return [] if ok else [f"accepted-bad-input:PlannerSettings.{name}"]


# --------------------------------------------------------------------------- files


def check_parse(parse, doc: Any) -> tuple[list[str], Any]:
    """Parse a mutated document: (escapes, spec or None)."""
    from regrasp.errors import SceneError  # noqa: PLC0415

    try:
        spec = parse(doc)
    except SceneError as exc:
        if not resolves(doc, exc.pointer):
            return [f"pointer-not-in-document:{exc.pointer.split('/')[1] if '/' in exc.pointer else '/'}"], None
        return [], None
    except Exception as exc:  # noqa: BLE001
        return [judge_exception(exc) or "non-scene-error"], None
    return [], spec


def check_loaded_spec(spec: Any) -> list[str]:
    """A spec the loader accepted must build (a late refusal is an escape) and its checker
    must agree with the reference checker at q_init."""
    from regrasp.collision import CollisionChecker, ReferenceChecker  # noqa: PLC0415
    from regrasp.scene import Scene  # noqa: PLC0415
    from regrasp.specs import QuerySpec  # noqa: PLC0415

    try:
        scene = Scene.from_query(spec) if isinstance(spec, QuerySpec) else Scene.from_spec(spec)
        scene.make_checker()
        bare = CollisionChecker(scene.robot, scene.table, scene.obstacles)
        ref = ReferenceChecker(scene.robot, scene.table, scene.obstacles)
        q = np.clip(scene.q_init, scene.robot.lower, scene.robot.upper)
        if bare.is_valid(q) != ref.is_valid(q):
            return ["wrong-answer:checker-vs-reference"]
        if isinstance(spec, QuerySpec):
            scene.joint_vector(spec.start, "start")
            scene.joint_vector(spec.goal, "goal")
    except Exception as exc:  # noqa: BLE001
        kind = judge_exception(exc)
        return [f"late-refusal:{type(exc).__name__}" if kind is None else f"{kind}:build"]
    return []


def check_file_bytes(load, path: Path) -> list[str]:
    """Load a file of arbitrary bytes: a spec or a SceneError, nothing else."""
    from regrasp.errors import SceneError  # noqa: PLC0415

    try:
        load(path)
    except SceneError:
        return []
    except Exception as exc:  # noqa: BLE001
        return [judge_exception(exc) or "non-scene-error"]
    return []


@st.composite
def broken_bytes(draw: st.DrawFn, good: bytes) -> bytes:
    """A valid file spoiled the ways real files are: truncated, re-encoded, a byte flipped,
    a BOM, a huge integer, deep nesting, a lone surrogate."""
    how = draw(st.sampled_from(["truncate", "flip", "utf16", "utf32", "bom", "digits", "deep", "surrogate",
                                "latin1", "insert", "empty", "nul"]))
    if how == "truncate":
        return good[: draw(st.integers(0, len(good)))]
    if how == "flip":
        i = draw(st.integers(0, len(good) - 1))
        return good[:i] + bytes([draw(st.integers(0, 255))]) + good[i + 1:]
    if how == "utf16":
        return good.decode().encode("utf-16")
    if how == "utf32":
        return good.decode().encode("utf-32")
    if how == "bom":
        return b"\xef\xbb\xbf" + good
    if how == "digits":
        return good.replace(b'"seed": 0', b'"seed": ' + b"9" * draw(st.integers(4000, 6000)), 1).replace(
            b"0.", b"9" * draw(st.integers(300, 5001)) + b".", 1)
    if how == "deep":
        n = draw(st.integers(1000, 100_000))
        return b'{"format": "regrasp.query/1", "name": ' + b"[" * n + b"]" * n + b"}"
    if how == "surrogate":
        return good.replace(b'"name": "', b'"name": "\\ud800', 1)
    if how == "latin1":
        return good.replace(b'"name": "', b'"name": "\xe9', 1)
    if how == "insert":
        i = draw(st.integers(0, len(good)))
        return good[:i] + draw(st.binary(min_size=1, max_size=8)) + good[i:]
    if how == "nul":
        return good.replace(b"{", b"{\x00", 1)
    return b""


# --------------------------------------------------------------------------- the command line


def check_cli(argv: list[str]) -> list[str]:
    """Run `regrasp.cli.main(argv)` in this process: exit 0/1/2, never an exception; on 2
    exactly one stderr line that starts with the command's name and says what is wrong."""
    from regrasp.cli import main  # noqa: PLC0415

    err, out = _io.StringIO(), _io.StringIO()
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
            rc = main(argv)
    except SystemExit as exc:  # argparse
        rc = exc.code if isinstance(exc.code, int) else 2
    except BaseException as exc:  # noqa: BLE001
        return [f"cli-traceback:{type(exc).__name__}"]
    lines = err.getvalue().strip().splitlines()
    if rc not in (0, 1, 2):
        return [f"cli-exit-code:{rc}"]
    if "Traceback" in err.getvalue() or "Warning" in err.getvalue():
        return ["cli-traceback-or-warning"]
    command = next(a for a in argv if not a.startswith("-"))
    if rc == 2:
        if len(lines) != 1:
            return ["cli-multiline-error"]
        if not lines[0].startswith(f"regrasp {command}: error: ") or len(lines[0]) < len(command) + 20:
            return ["cli-unnamed-error"]
    return []
