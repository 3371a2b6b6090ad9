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
`--out` writes runs and summary to a file; `--report FILE...` prints saved runs side by
side (markdown).
"""

from __future__ import annotations

import argparse
import json
import logging
import statistics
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


def _cell(r: dict | None) -> str:
    if r is None:
        return "-"
    if not r.get("success"):
        return r["status"]
    mark = " τ!" if r.get("true_torque_over_limit") else ""
    return f"{r.get('true_torque_over_limit_ratio')}{mark}"


def report(files: list[Path]) -> str:
    """A markdown table of saved runs (`--out` files), point vs sigma side by side: per scene
    and seed the lift grasp's true torque over the limit (τ!: over it) or the status, then
    the totals and the paired median of true/limit over the plans both variants solved."""
    runs = [r for f in files for r in json.loads(f.read_text())["runs"]]
    seeds = sorted({r["seed"] for r in runs})
    by = {(r["scene"], r["seed"], r["variant"]): r for r in runs}
    scenes = list(dict.fromkeys(r["scene"] for r in runs))
    head = " | ".join(f"s{s} point | s{s} sigma" for s in seeds)
    lines = [f"| scene | σ (cm) | margin point / sigma (cm) | {head} |",
             "|---|---:|---:|" + "---:|" * (2 * len(seeds))]
    for sc in scenes:
        any_sigma = next((by[(sc, s, "sigma")] for s in seeds if (sc, s, "sigma") in by), {})
        sigma = any_sigma.get("com_sigma_m")
        margin = any_sigma.get("support_margin_m")
        cells = " | ".join(f"{_cell(by.get((sc, s, 'point')))} | {_cell(by.get((sc, s, 'sigma')))}" for s in seeds)
        lines.append(f"| {sc} | {'-' if sigma is None else round(100 * sigma, 2)} | 9 / "
                     f"{'-' if margin is None else round(100 * margin, 1)} | {cells} |")
    lines.append("")
    for v in VARIANTS:
        mine = [r for r in runs if r["variant"] == v]
        ok = [r for r in mine if r.get("success")]
        statuses = {st: sum(r["status"] == st for r in mine) for st in sorted({r["status"] for r in mine})}
        lines.append(f"- {v}: verified {len(ok)}/{len(mine)}, lift truly over the limit (τ!) "
                     f"{sum(bool(r.get('true_torque_over_limit')) for r in ok)}, statuses {statuses}")
    ratio = "true_torque_over_limit_ratio"
    pairs = [(by[(sc, s, "point")].get(ratio), by[(sc, s, "sigma")].get(ratio))
             for sc in scenes for s in seeds if (sc, s, "point") in by and (sc, s, "sigma") in by]
    both = [(p, q) for p, q in pairs if p is not None and q is not None]
    if both:
        lines.append(f"- plans both solved: {len(both)}; median true torque / limit point "
                     f"{statistics.median(p for p, _ in both):.3f}, sigma {statistics.median(q for _, q in both):.3f}; "
                     f"lower with sigma in {sum(q < p - 1e-3 for p, q in both)}, higher in "
                     f"{sum(q > p + 1e-3 for p, q in both)}")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", default=f"{ROOT / 'scenes'},{SAMPLES / 'scenes'}")
    parser.add_argument("--seeds", type=int, default=1)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--com", choices=("learned", "geometric", "oracle"), default="learned")
    parser.add_argument("--time-limit", type=float, default=60.0)
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--report", type=Path, nargs="+", default=None,
                        help="print the side-by-side table of saved --out files, run nothing")
    args = parser.parse_args()
    if args.report:
        print(report(args.report), end="")
        return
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
