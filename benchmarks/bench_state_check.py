"""The cost of ONE state check, on states where a motion planner's checks fall.

    PYTHONPATH=src python benchmarks/bench_state_check.py [--families box,bookshelf_small,table_pick]
        [--limit 4] [--reps 20] [--covers both|on|off]

Per query: plan once (seed 0), take 400 states along the path and the same states jittered by
0.05 and 0.15 rad (near contact, as most of a search's checks are: far ones are spared by the
clearance certificates), and time `is_valid_batch` on them (thread CPU time, the best of two
rounds of `--reps` passes). Runs with any tree on PYTHONPATH (an older one has no sphere
covers: `--covers` is then ignored), so two trees compare on the same states: the states come
from a seeded path, and the script prints a digest of them.
"""

from __future__ import annotations

import argparse
import hashlib
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_motion  # noqa: E402  (the benchmark's query loading)



def states_near(path: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    t = np.linspace(0.0, 1.0, 400) * (len(path) - 1)
    i = np.minimum(t.astype(int), len(path) - 2)
    f = (t - i)[:, None]
    on = path[i] + f * (path[i + 1] - path[i])
    return np.concatenate([on, on + rng.normal(0.0, 0.05, on.shape), on + rng.normal(0.0, 0.15, on.shape)])


def time_checks(world, states: np.ndarray, reps: int) -> float:
    """Microseconds per state check (thread CPU time, best of two rounds)."""
    best = float("inf")
    for _ in range(2):
        t0 = time.thread_time()
        for _ in range(reps):
            world.is_valid_batch(states)
        best = min(best, (time.thread_time() - t0) / (reps * len(states)))
    return best * 1e6


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--families", default="box,bookshelf_small,table_pick")
    parser.add_argument("--limit", type=int, default=4)
    parser.add_argument("--reps", type=int, default=20)
    parser.add_argument("--covers", choices=("both", "on", "off"), default="both")
    args = parser.parse_args(argv)
    from regrasp.motion import MotionPlanner  # noqa: PLC0415

    modes = {"both": (True, False), "on": (True,), "off": (False,)}[args.covers]
    by_family: dict[str, dict[str, list[float]]] = {}
    for family, path in bench_motion.query_files(args.families.split(","), args.limit):
        problem = bench_motion.load_problem(family, path)
        q = problem.query
        result = MotionPlanner(problem.scene).plan(q.start, q.goal, constraint=q.constraint,
                                                   gripper_opening_m=q.gripper_opening, time_limit_s=10.0, seed=0)
        if not result.solved:
            print(f"{q.name:24s} not solved: skipped", flush=True)
            continue
        states = states_near(np.asarray(result.path), np.random.default_rng(0))
        world = problem.scene.make_checker().world
        has_covers = hasattr(world, "use_sphere_covers")
        row = []
        verdicts = None
        for mode in modes if has_covers else (None,):
            if has_covers:
                world.use_sphere_covers = mode
            v = world.is_valid_batch(states)
            if verdicts is not None and not np.array_equal(v, verdicts):
                raise SystemExit(f"{q.name}: the covers changed a verdict")
            verdicts = v
            label = {True: "covers", False: "coal-only", None: "this tree"}[mode]
            us = time_checks(world, states, args.reps)
            by_family.setdefault(problem.group, {}).setdefault(label, []).append(us)
            row.append(f"{label} {us:5.2f} us")
        digest = hashlib.sha256(np.ascontiguousarray(states).tobytes()).hexdigest()[:12]
        print(f"{q.name:24s} {len(states)} states ({digest}), {verdicts.mean():.2f} free: " + ", ".join(row), flush=True)
    for group, labels in by_family.items():
        print(f"median {group:18s} " + ", ".join(f"{k} {statistics.median(v):5.2f} us/check" for k, v in labels.items()))


if __name__ == "__main__":
    main()
