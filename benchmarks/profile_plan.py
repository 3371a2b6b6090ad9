"""Profile one benchmark scene's plan: cProfile of `Run.execute` in this thread (the work the
planner's worker thread does), or of the perception alone (`analyze`).

    PYTHONPATH=src python benchmarks/profile_plan.py SCENE.json [--perception] [--top 30]
        [--sort tottime|cumulative] [--out FILE.prof]

Oracle COM, seed 0, as bench_planner. Prints the plan's status, its stage times
(`plan.stats["stage_time_s"]`) and perception steps, then the top functions.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import sys
import time

import numpy as np

from regrasp.analysis import AnalysisSettings, analyze
from regrasp.deadline import Deadline
from regrasp.io import load_scene
from regrasp.planner import RegraspPlanner, RegraspSettings
from regrasp.planning.loop import Run
from regrasp.scene import Scene


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene")
    ap.add_argument("--perception", action="store_true", help="profile the grasp analysis only")
    ap.add_argument("--top", type=int, default=30)
    ap.add_argument("--sort", default="tottime", choices=("tottime", "cumulative"))
    ap.add_argument("--out", default=None, help="also write the raw profile here")
    ap.add_argument("--time-limit", type=float, default=60.0)
    args = ap.parse_args(argv)
    scene = Scene.from_spec(load_scene(args.scene))
    settings = RegraspSettings(planner="regrasp", analysis=AnalysisSettings(com="oracle"))
    profile = cProfile.Profile()
    t0 = time.perf_counter()
    if args.perception:
        rng = np.random.default_rng(np.random.SeedSequence(0).spawn(2)[0])  # the planner's perception stream
        profile.enable()
        result = analyze(scene, rng, settings=settings.perception())
        profile.disable()
        print(f"{args.scene}: perception {time.perf_counter() - t0:.3f} s, steps (s): "
              + ", ".join(f"{k} {v:.3f}" for k, v in result.timings_s.items()))
    else:
        run = Run(RegraspPlanner(scene, settings=settings), 0, Deadline(t0 + args.time_limit), lambda msg: None)
        profile.enable()
        plan = run.execute(t0)
        profile.disable()
        print(f"{args.scene}: {plan.status.value} in {time.perf_counter() - t0:.2f} s; stages (s): "
              + ", ".join(f"{k} {v:.3f}" for k, v in plan.stats["stage_time_s"].items()))
    if args.out:
        profile.dump_stats(args.out)
    pstats.Stats(profile, stream=sys.stdout).sort_stats(args.sort).print_stats(args.top)
    return 0


if __name__ == "__main__":
    sys.exit(main())
