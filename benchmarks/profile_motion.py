"""Per-query motion profile on a loaded machine: CPU time as well as wall time.

    PYTHONPATH=src python benchmarks/profile_motion.py [--families table_pick,box,bookshelf_small]
        [--limit 4] [--seeds 3] [--settings '{"probe_midpoints": false}']

For each query and seed, a fresh `MotionPlanner` plans once (as bench_motion's first query)
and this prints the wall planning time, the planning thread's CPU time, the collision
checks and, where the
tree has them, the clearance certificates, then the medians per family. The CPU time is
what a shared machine's load hardly moves: use it to compare two trees run one after the
other (`PYTHONPATH=OTHER/src`), and bench_motion's interleaved run for the figures.
Every path is verified with `check_path`; a failed one is marked FAIL. `--settings` plans with
`PlannerSettings` fields other than the defaults (a JSON object), for A/B runs of one tree.
The per-family line also gives the 90th percentile and the worst CPU time, the mean
checks and the median path length (rad, joint space) of the runs that passed.

Per family it then prints where the checks went (`CoreStats.checks_by_purpose`: the ends,
route validation of what turned out free / blocked, tree states, densification samples,
escapes, shortcutting; total and median per query) and where the wall time went (the
core's `t_*` splits, the rest of the core, and the Python around it in `motion.py`), as
medians per query. A tree without those counters (an older checkout) prints only the first part.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_motion  # noqa: E402  (the benchmark's query loading and path check)

import numpy as np  # noqa: E402

from regrasp.motion import MotionPlanner, PlannerSettings  # noqa: E402


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--families", default="table_pick,box,bookshelf_small")
    parser.add_argument("--limit", type=int, default=4)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--settings", default="{}", help="PlannerSettings fields as a JSON object")
    args = parser.parse_args(argv)
    settings = PlannerSettings(**json.loads(args.settings))
    checks_by_group: dict[str, list[int]] = {}
    length_by_group: dict[str, list[float]] = {}
    failed_by_group: dict[str, int] = {}
    cpu_by_group: dict[str, list[float]] = {}
    wall_by_group: dict[str, list[float]] = {}
    core_by_group: dict[str, list] = {}
    for family, path in bench_motion.query_files(args.families.split(","), args.limit):
        problem = bench_motion.load_problem(family, path)
        q = problem.query
        for seed in range(args.seeds):
            planner = MotionPlanner(problem.scene, settings)
            # a first call too short to plan builds the manifold's world (setup) and leaves
            # its roadmap empty: the second is the first query, timed alone
            planner.plan(q.start, q.goal, constraint=q.constraint, gripper_opening_m=q.gripper_opening,
                         time_limit_s=1e-9, seed=seed)
            c0 = time.thread_time()
            result = planner.plan(q.start, q.goal, constraint=q.constraint, gripper_opening_m=q.gripper_opening,
                                  time_limit_s=10.0, seed=seed)
            cpu = time.thread_time() - c0
            st = result.stats
            ok = result.solved and not bench_motion.verify(problem, result.path)
            cpu_by_group.setdefault(problem.group, []).append(cpu)
            wall_by_group.setdefault(problem.group, []).append(st.planning_time_s)
            checks_by_group.setdefault(problem.group, []).append(st.collision_checks)
            failed_by_group[problem.group] = failed_by_group.get(problem.group, 0) + (not ok)
            if ok:
                length_by_group.setdefault(problem.group, []).append(bench_motion.path_length(result.path))
            core = getattr(result, "core_stats", None)
            if core is not None and hasattr(core, "checks_by_purpose"):
                core_by_group.setdefault(problem.group, []).append((core, st.planning_time_s))
            print(f"{q.name:24s} seed {seed} {'ok  ' if ok else 'FAIL'} wall {st.planning_time_s * 1e3:7.1f} ms  "
                  f"cpu {cpu * 1e3:7.1f} ms  {st.collision_checks:7d} checks  "
                  f"{getattr(st, 'clearance_certificates', 0):6d} certificates", flush=True)
    for group in cpu_by_group:
        print(f"median {group:18s} wall {statistics.median(wall_by_group[group]) * 1e3:7.1f} ms  "
              f"cpu {statistics.median(cpu_by_group[group]) * 1e3:7.1f} ms  "
              f"p90 {np.percentile(cpu_by_group[group], 90) * 1e3:7.1f}  max {max(cpu_by_group[group]) * 1e3:7.1f} ms  "
              f"checks median {statistics.median(checks_by_group[group]):.0f} mean {statistics.mean(checks_by_group[group]):.0f}  "
              f"length {statistics.median(length_by_group.get(group, [float('nan')])):.2f}  "
              f"FAIL {failed_by_group[group]}/{len(cpu_by_group[group])}")
    for group, runs in core_by_group.items():
        print_breakdown(group, runs)


TIME_SPLITS = ("t_search", "t_validate", "t_trees", "t_escape", "t_grow", "t_link", "t_shortcut")


def print_breakdown(group: str, runs: list) -> None:
    """Checks by purpose (share of the family's total, and median per query) and the wall time's split."""
    purposes = list(runs[0][0].checks_by_purpose)
    total = sum(core.collision_checks for core, _ in runs) or 1
    print(f"checks {group:18s} " + "  ".join(
        f"{name} {100 * sum(c.checks_by_purpose[name] for c, _ in runs) / total:4.1f}% "
        f"(med {statistics.median(c.checks_by_purpose[name] for c, _ in runs):.0f})" for name in purposes))
    unsplit = [core.planning_time_s - sum(getattr(core, t) for t in TIME_SPLITS) for core, _ in runs]
    python = [wall - core.planning_time_s for core, wall in runs]
    print(f"time   {group:18s} " + "  ".join(
        f"{t[2:]} {statistics.median(getattr(c, t) for c, _ in runs) * 1e3:.2f}" for t in TIME_SPLITS)
        + f"  core-other {statistics.median(unsplit) * 1e3:.2f}  python {statistics.median(python) * 1e3:.2f} ms")


if __name__ == "__main__":
    main()
