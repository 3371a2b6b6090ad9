"""The long bad-input fuzz run of issue 12: 10^4 cases or more, escapes counted by kind.

    PYTHONPATH=src python benchmarks/bench_fuzz.py [--scale 1.0] [--seed 0] [--families arrays,settings,...]

Runs the cases and oracles of `tests/fuzzkit.py` (the same ones the fuzz tests use, with
many more examples) in five families, each in its own child process so that a crash of
the compiled core is counted as an escape (`crash:<family>`) instead of ending the run:

  arrays    the public array functions and the core's `plan` on arrays of every dtype
            and shape, rigid and sheared transforms, seeds and time limits of any size;
            answers judged (is_valid vs contacts vs the reference checker, batch vs single,
            IK reaches its target, a solved core path keeps its step rule)
  settings  `PlannerSettings` fields given values of any type and size
  documents mutated scene, query, plan and path documents: loaded or refused at a pointer;
            a sample of the loaded ones is built and checked against the reference
  bytes     spoiled files (truncated, UTF-16/32, BOM, flipped bytes, huge integers, deep
            nesting, lone surrogates) through load_scene / load_query / load_document
  cli       spoiled files through `regrasp inspect` and `check` (`cli.main` in-process in
            the child), and random `--seed` / `--time-limit` flags on `regrasp motion`

`--scale` multiplies every family's case count (1.0 gives 10,400 cases, a few minutes
on two cores); `--seed` seeds Hypothesis (the same seed gives the same cases). Prints a
report per family, then one JSON line: {"benchmark": "fuzz", "cases", "escapes",
"escapes_by_kind", "cases_by_family", "seed", "wall_s", "python"}. Exit status 1 when
any case escaped.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import textwrap
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TESTS = ROOT / "tests"
SHARED = TESTS / "data"  # the repository's copy of the shared scenes and queries

FAMILIES: dict[str, int] = {"arrays": 4000, "settings": 3000, "documents": 2000, "bytes": 1000, "cli": 400}
"""Cases per family at --scale 1.0 (10,400 in all)."""

HEADER = """
import json, sys, tempfile, traceback
from collections import Counter
from pathlib import Path
from hypothesis import HealthCheck, given, seed, settings, strategies as st
import fuzzkit
def SETTINGS(n):
    return settings(max_examples=n, derandomize=False, database=None, deadline=None,
                    suppress_health_check=list(HealthCheck), phases=[__import__("hypothesis").Phase.generate])
escapes, first, cases = Counter(), {}, [0]
def record(found, case):
    cases[0] += 1
    for kind in found:
        escapes[kind] += 1
        first.setdefault(kind, repr(case)[:300])
tmp = Path(tempfile.mkdtemp())
"""

FOOTER = """
print(json.dumps({"cases": cases[0], "escapes": dict(escapes), "first": first}))
"""

BODIES = {
    "arrays": """
ctx = fuzzkit.ArrayContext.build(QUERY)
@seed(SEED)
@SETTINGS(N)
@given(fuzzkit.array_cases(ctx.scene.robot.nq))
def run(case):
    record(fuzzkit.check_array_case(ctx, *case), case[:1] + tuple(getattr(x, "dtype", type(x).__name__) for x in case[1:3]))
run()
""",
    "settings": """
from regrasp import _lazyprm
@seed(SEED)
@SETTINGS(N)
@given(st.sampled_from(sorted(_lazyprm.SETTINGS)), fuzzkit.settings_values())
def run(name, value):
    record(fuzzkit.check_settings_case(name, value), (name, value))
run()
""",
    "documents": """
from regrasp import io
docs = [("scene", json.loads(Path(p).read_text())) for p in SCENES]
docs += [("query", json.loads(Path(p).read_text())) for p in QUERIES]
from io_samples import sample_path, sample_plan
docs += [("plan", io.plan_to_dict(sample_plan())), ("path", io.path_to_dict(sample_path()))]
PARSE = {"scene": io.parse_scene, "query": io.parse_query, "plan": io.parse_plan, "path": io.parse_path}
loaded = []
@seed(SEED)
@SETTINGS(N)
@given(st.sampled_from(range(len(docs))).flatmap(lambda i: st.tuples(st.just(i), fuzzkit.mutated_docs(docs[i][1]))))
def run(case):
    i, doc = case
    found, spec = fuzzkit.check_parse(PARSE[docs[i][0]], doc)
    record(found, doc)
    if spec is not None and docs[i][0] in ("scene", "query"):
        loaded.append(spec)
run()
for spec in loaded[:: max(1, len(loaded) // 25)][:25]:  # an even sample is built: robots are slow
    record(fuzzkit.check_loaded_spec(spec), spec.name)
""",
    "bytes": """
from regrasp import io
goods = [Path(p).read_bytes() for p in SCENES + QUERIES]
@seed(SEED)
@SETTINGS(N)
@given(st.sampled_from(range(len(goods))).flatmap(lambda i: fuzzkit.broken_bytes(goods[i])),
       st.sampled_from([io.load_scene, io.load_query, io.load_document]))
def run(content, load):
    path = tmp / "f.json"
    path.write_bytes(content)
    record(fuzzkit.check_file_bytes(load, path), content[:80])
run()
""",
    "cli": """
goods = [Path(p).read_bytes() for p in SCENES[:1] + QUERIES]
@seed(SEED)
@SETTINGS(N - N // 8)
@given(st.sampled_from(range(len(goods))).flatmap(lambda i: fuzzkit.broken_bytes(goods[i])),
       st.sampled_from(["inspect", "check"]))
def run(content, command):
    path = tmp / "f.json"
    path.write_bytes(content)
    argv = ["-q", "inspect", str(path)] if command == "inspect" else ["-q", "check", str(path), str(path)]
    record(fuzzkit.check_cli(argv), (command, content[:60]))
run()
values = st.one_of(st.integers(-2**70, 2**70).map(str), st.sampled_from([str(2**64), str(2**64 - 1), "-1", "nan",
                   "inf", "1e400", "", "x", "1e10"]), st.floats().map(repr))
@seed(SEED)
@SETTINGS(N // 8)
@given(st.sampled_from(["--seed", "--time-limit"]), values)
def flags(flag, value):
    argv = ["-q", "motion", QUERY, "-o", str(tmp / "out.json"), flag, value]
    if flag == "--seed":
        argv += ["--time-limit", "5"]
    record(fuzzkit.check_cli(argv), (flag, value))
flags()
""",
}


def run_family(name: str, n: int, seed: int) -> dict:
    """One family in a child process; a crash or a hang is an escape of its own kind."""
    scenes = [str(p) for p in sorted((SHARED / "scenes").glob("*.json"))][:3]
    queries = [str(SHARED / "queries" / "peer" / f"{q}.json") for q in ("unconstrained", "slide", "transfer")]
    code = HEADER + (f"N, SEED = {n}, {seed}\nSCENES, QUERIES = {scenes!r}, {queries!r}\nQUERY = QUERIES[0]\n"
                     + textwrap.dedent(BODIES[name]) + FOOTER)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT / "src"), str(TESTS)])}
    try:
        proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                              timeout=max(600, n), cwd=ROOT)
    except subprocess.TimeoutExpired:
        return {"cases": 0, "escapes": {f"hang:{name}": 1}, "first": {}}
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
    if proc.returncode != 0 or not lines:
        how = f"signal {-proc.returncode}" if proc.returncode < 0 else f"exit {proc.returncode}"
        return {"cases": 0, "escapes": {f"crash:{name}": 1}, "first": {f"crash:{name}": how + ": " +
                                                                         proc.stderr[-600:]}}
    return json.loads(lines[-1])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scale", type=float, default=1.0, help="multiplies every family's case count")
    parser.add_argument("--seed", type=int, default=0, help="Hypothesis seed")
    parser.add_argument("--families", default=",".join(FAMILIES), help="comma-separated subset")
    args = parser.parse_args(argv)
    if not (SHARED / "queries" / "peer").is_dir():
        print(f"no shared problems at {SHARED}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    total, by_kind, by_family = 0, {}, {}
    for name in args.families.split(","):
        n = max(1, int(FAMILIES[name] * args.scale))
        t = time.perf_counter()
        result = run_family(name, n, args.seed)
        by_family[name] = result["cases"]
        total += result["cases"]
        for kind, count in result["escapes"].items():
            by_kind[kind] = by_kind.get(kind, 0) + count
        escaped = sum(result["escapes"].values())
        print(f"{name:10s} {result['cases']:6d} cases  {escaped:4d} escapes  {time.perf_counter() - t:7.1f} s")
        for kind, example in result.get("first", {}).items():
            print(f"    {kind}: {result['escapes'][kind]}x, first: {example}")
    escapes = sum(by_kind.values())
    wall = time.perf_counter() - t0
    print(f"total      {total:6d} cases  {escapes:4d} escapes  {wall:7.1f} s")
    print(json.dumps({"benchmark": "fuzz", "cases": total, "escapes": escapes, "escapes_by_kind": by_kind,
                      "cases_by_family": by_family, "seed": args.seed, "scale": args.scale,
                      "wall_s": round(wall, 1), "python": platform.python_version()}))
    return 1 if escapes else 0


if __name__ == "__main__":
    sys.exit(main())
