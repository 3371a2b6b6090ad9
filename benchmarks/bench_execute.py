"""Open-loop physics execution of timed plans on the whole simulated Fetch.

    PYTHONPATH=src python benchmarks/bench_execute.py [--scenes 'tests/data/scenes/*.json'] [--seed 0]
        [--com oracle] [--time-limit 120] [--output benchmarks/results/execute.json]

For each scene: plan (`RegraspPlanner`, `--com`, `--seed`), time the plan (`regrasp.timing.time_plan`:
TOPP-RA within the URDF velocity limits and our acceleration limits), check the timed plan
(`regrasp.check.check_plan`, which verifies the limits too), and execute it in MuJoCo without
re-planning (`regrasp.sim.execute.simulate_plan`). Reported per scene: the plan's duration and
TOPP-RA's grid slow-down, the check's verdict, where the object came to rest against the goal,
whether it dropped, its largest tilt in the hand while lifted (ΔR), how far any slide left it
from where the plan expected, and the servos' largest tracking error per joint — the figure
that documents the arm gains (`regrasp.sim.fetch`). Last line: one JSON object.
"""

from __future__ import annotations

import argparse
import glob
import sys
import time
from pathlib import Path

import numpy as np
from _provenance import emit, machine

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_SCENES = str(ROOT / "tests" / "data" / "scenes" / "*.json")  # the repository's copy of the shared scenes


def run_scene(path: str, *, seed: int, com: str, time_limit_s: float) -> dict:
    from regrasp.analysis import AnalysisSettings
    from regrasp.check import check_plan
    from regrasp.io import load_scene
    from regrasp.planner import RegraspPlanner, RegraspSettings
    from regrasp.sim.execute import simulate_plan
    from regrasp.timing import time_plan

    spec = load_scene(path)
    planner = RegraspPlanner(spec, settings=RegraspSettings(analysis=AnalysisSettings(com=com)))
    t0 = time.perf_counter()
    plan = planner.plan(seed=seed, time_limit_s=time_limit_s)
    out: dict = {"scene": spec.name, "status": plan.status.value, "planning_s": round(time.perf_counter() - t0, 2)}
    if plan.status.value != "solved":
        return out
    timed = time_plan(plan, planner.scene.robot)
    report = check_plan(spec, timed, robot=planner.scene.robot)
    t1 = time.perf_counter()
    result = simulate_plan(spec, timed)
    slides = [(o, s) for o, s in zip(result.segments, timed.segments) if s.action == "slide"]
    after_slide = []
    for k, (outcome, _seg) in enumerate(slides):
        nxt = next((s for s in timed.segments[outcome.index + 1:] if not s.holding), None)
        if nxt is not None:
            after_slide.append(round(float(np.linalg.norm(outcome.object_end[:3, 3] - nxt.object_pose[:3, 3])), 4))
    out.update({
        "actions": [s.action for s in timed.segments], "duration_s": timed.stats["duration_s"],
        "time_scaling": timed.stats["time_scaling"], "check_ok": report.ok,
        "check_codes": sorted(report.codes), "simulation_s": round(time.perf_counter() - t1, 1),
        "goal_error_m": round(result.goal_error_m, 4), "goal_yaw_rad": round(result.goal_yaw_rad, 4),
        "dropped": result.dropped, "max_tilt_in_hand_rad": round(result.max_tilt_in_hand_rad, 4),
        "slide_end_error_m": after_slide, "robot_scenery_contact_s": round(result.robot_scenery_contact_s, 3),
        "tracking_error": dict(zip(timed.joint_names, np.round(result.tracking_error, 5).tolist())),
        "max_tracking_error": round(result.max_tracking_error, 5),
        "worst_tracking": _worst(result.segments, timed.joint_names),
    })
    return out


def _worst(segments, joint_names) -> dict:
    """Where the largest tracking error happened: segment, action, joint, error."""
    seg = max(segments, key=lambda o: float(np.max(o.tracking_error)))
    j = int(np.argmax(seg.tracking_error))
    return {"segment": seg.index, "action": seg.action, "joint": joint_names[j],
            "error": round(float(seg.tracking_error[j]), 5)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", default=DEFAULT_SCENES)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--com", choices=("oracle", "geometric"), default="oracle")
    parser.add_argument("--time-limit", type=float, default=120.0)
    parser.add_argument("--output", default=str(ROOT / "benchmarks" / "results" / "execute.json"))
    args = parser.parse_args(argv)
    files = sorted(glob.glob(args.scenes))
    if not files:
        print(f"no scene matches {args.scenes}", file=sys.stderr)
        return 2
    start = time.perf_counter()
    scenes = []
    for f in files:
        r = run_scene(f, seed=args.seed, com=args.com, time_limit_s=args.time_limit)
        scenes.append(r)
        if "goal_error_m" in r:
            print(f"{r['scene']:22s} {r['duration_s']:6.1f} s plan, check {'ok' if r['check_ok'] else r['check_codes']}, "
                  f"goal error {100 * r['goal_error_m']:.1f} cm / {r['goal_yaw_rad']:.3f} rad, dropped {r['dropped']}, "
                  f"ΔR {r['max_tilt_in_hand_rad']:.4f} rad, tracking ≤ {r['max_tracking_error']:.4f}", flush=True)
        else:
            print(f"{r['scene']:22s} {r['status']}", flush=True)
    summary = {"benchmark": "execute", "seed": args.seed, "com": args.com, "scenes": scenes,
               "wall_s": round(time.perf_counter() - start, 1), "machine": machine(("mujoco", "toppra"))}
    emit(summary, args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
