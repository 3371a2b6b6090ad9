"""What the learned COM predictor's σ buys the planner: sigma-aware vs point-estimate plans.

    PYTHONPATH=src python benchmarks/bench_com_sigma.py [--scenes DIR_OR_FILES] [--seeds 1]
        [--com learned] [--time-limit 60] [--out runs.json]

Per (scene, seed) it plans twice with `--com learned` (or the predictor named): once with
`ComUncertaintySettings(use_sigma=False)` (the point estimate decides quality and the
support margin is the fixed `SUPPORT_MARGIN_M`) and once with the defaults (σ sets the
margin and the quality disc; `regrasp.com_uncertainty`), the two interleaved so that load
changes hit both alike. Every plan is checked by `regrasp.check.check_plan` with the true
centre of mass (`bench_planner.measure`): success = solved and verified, and
`true_torque_over_limit` marks a plan whose lift grasp really exceeds the holding limit.
Also per run: the σ, the quality disc's radius, the support margin, the high-quality
grasp count and the lift grasp's true torque over the limit. Default scenes: the
benchmark scenes and the shared sample scenes. The last line printed is the JSON summary;
`--out` writes runs and summary to a file.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from dataclasses import asdict
from pathlib import Path

from _provenance import SAMPLES, machine
from bench_planner import Run, measure, scene_files, summarize

from regrasp.analysis import AnalysisSettings
from regrasp.check import check_plan
from regrasp.com_uncertainty import ComUncertaintySettings
from regrasp.errors import RegraspError
from regrasp.planner import RegraspPlanner, RegraspSettings
from regrasp.scene import Scene

ROOT = Path(__file__).resolve().parent
VARIANTS = {"point": ComUncertaintySettings(use_sigma=False), "sigma": ComUncertaintySettings()}


def true_torque_ratio(scene: Scene, plan) -> float | None:
    """The largest true torque of the plan's off-table grasps over the holding limit."""
    report = check_plan(scene.spec, plan, robot=scene.robot)
    values = [i.value for i in report.infos if i.code == "true_torque" and i.value is not None]
    return round(max(values) / scene.spec.gripper.max_holding_torque, 3) if values else None


def run_variant(scene: Scene, seed: int, com: str, variant: str, time_limit_s: float) -> dict:
    settings = RegraspSettings(analysis=AnalysisSettings(com=com, com_uncertainty=VARIANTS[variant]))
    t0 = time.perf_counter()
    try:
        plan = RegraspPlanner(scene, settings=settings).plan(seed=seed, time_limit_s=time_limit_s,
                                                              progress=lambda _m: None)
    except RegraspError as exc:
        return {"scene": scene.name, "variant": variant, "seed": seed, "status": "error", "error": str(exc)}
    run = measure(scene, variant, seed, plan, time.perf_counter() - t0)
    st = plan.stats
    return {**asdict(run), "variant": variant, "success": run.success, "com_sigma_m": st.get("com_sigma_m"),
            "com_disc_radius_m": st.get("com_disc_radius_m"), "support_margin_m": st.get("support_margin_m"),
            "true_torque_over_limit_ratio": true_torque_ratio(scene, plan) if run.status == "solved" else None}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", default=f"{ROOT / 'scenes'},{SAMPLES / 'scenes'}")
    parser.add_argument("--seeds", type=int, default=1)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--com", choices=("learned", "geometric", "oracle"), default="learned")
    parser.add_argument("--time-limit", type=float, default=60.0)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    logging.basicConfig(level=logging.WARNING)
    files = scene_files(args.scenes)
    if not files:
        sys.exit(f"no scene files in {args.scenes}")
    runs: list[dict] = []
    for path in files:
        scene = Scene.load(path)
        for seed in range(args.first_seed, args.first_seed + args.seeds):
            for variant in VARIANTS:
                r = run_variant(scene, seed, args.com, variant, args.time_limit)
                runs.append(r)
                print(f"{r['scene']:<22} {variant:<6} s{seed} {r['status']:<10} ok={r.get('success')!s:<5} "
                      f"tau!={r.get('true_torque_over_limit')!s:<5} true/limit={r.get('true_torque_over_limit_ratio')} "
                      f"hq={r.get('high_quality_grasps')} sigma={r.get('com_sigma_m')} "
                      f"r={r.get('com_disc_radius_m')} margin={r.get('support_margin_m')} "
                      f"t={r.get('planning_time_s')}", flush=True)
    summary = {}
    for variant in VARIANTS:
        mine = [Run(**{k: v for k, v in r.items() if k in Run.__dataclass_fields__}) for r in runs
                if r["variant"] == variant and r["status"] != "error"]
        s = summarize(mine)
        summary[variant] = {k: s[k] for k in ("runs", "solved", "verified", "success_rate", "bad_plans",
                                              "true_torque_over_limit", "median_planning_time_s",
                                              "plans_with_slides")}
        summary[variant]["errors"] = sum(r["variant"] == variant and r["status"] == "error" for r in runs)
    out = {"com": args.com, "seeds": list(range(args.first_seed, args.first_seed + args.seeds)),
           "time_limit_s": args.time_limit, "machine": machine(), "summary": summary, "runs": runs}
    if args.out:
        args.out.write_text(json.dumps(out, indent=1) + "\n")
    print(json.dumps({"summary": summary}))


if __name__ == "__main__":
    main()
