"""Table I by the paper's protocol, executed on the whole Fetch in MuJoCo.

    PYTHONPATH=src python benchmarks/bench_table1.py [--seeds 0,1,2] [--scenes all|NAME,...]
        [--methods baseline,regrasp,regrasp-oracle] [--time-limit 60] [--hold 5] [--workers 1]
        [--out benchmarks/results/table1]
    PYTHONPATH=src python benchmarks/bench_table1.py --summarize [--out ...]

Protocol, per seed s:

- scenes: `make_scenes.first_scene(i, s, 0)` for the 12 objects (6 rearrange, 6 random):
  the seeded generator's first draw that fits on the table, never checked with a planner,
  so every scene is kept whether or not a planner solves it;
- methods: `baseline` (the paper's uni-modal planner, `regrasp.baseline.plan_unimodal`:
  the grasp predictor's top-scored grasp reachable at the start, lifted directly, no COM),
  `regrasp` (the closed loop, `regrasp.execution.run`, default COM predictor) and
  `regrasp-oracle` (the same with the oracle COM);
- execution: every plan runs on `regrasp.sim.robot.PhysicsSimulation` (timed segments,
  servoed arm, fingers squeezing with `gripper.force`, the object moved by physics);
- stability: at the first lift the simulation is saved, the table taken away and the arm
  holds still `--hold` s (the paper: 5 s); ΔR is the object's rotation in the hand over
  that hold, reported as measured (no cap), stability = 1/ΔR; the same hold with gravity
  off gives the simulator's noise floor for that grasp.

Each (seed, scene, method) writes one JSON file to `--out` (an existing file is kept, so
an interrupted command resumes); `--workers N` runs N of them at once, each in its own
process (a run's result does not depend on the others; its planning budget is wall time,
so a loaded machine cuts more runs short). `--summarize` reads them all and writes `summary.md`
and `table1_chart.png` there.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import make_scenes  # noqa: E402
from _provenance import machine  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "table1"
METHODS = ("baseline", "regrasp", "regrasp-oracle")
FLOOR_MARGIN = 1.05
"""ΔR within 5 % of the gravity-free hold's is the noise floor: gravity added nothing measurable."""
MOVING_FLOOR_RAD = 1e-3
"""A gravity-free hold that turns this much (rad) started with the object already moving in the hand."""


def scene_doc(name: str, seed: int) -> dict:
    index = [s[0] for s in make_scenes.SCENES].index(name)
    attempt, doc = make_scenes.first_scene(index, seed, 0)
    doc["name"] = f"{name}-s{seed}"
    return doc


def run_one(name: str, seed: int, method: str, *, time_limit_s: float, hold_s: float) -> dict:
    from regrasp.analysis import AnalysisSettings
    from regrasp.baseline import plan_unimodal
    from regrasp.check import check_plan
    from regrasp.execution import run
    from regrasp.io import parse_scene
    from regrasp.planner import RegraspSettings
    from regrasp.sim.robot import PhysicsSimulation

    doc = scene_doc(name, seed)
    spec = parse_scene(doc)
    out: dict = {"scene": name, "seed": seed, "method": method, "kind": name.split("-")[0]}
    robot = PhysicsSimulation(spec, seed=seed, hold_test_s=hold_s)
    t0 = time.perf_counter()
    if method == "baseline":
        plan = plan_unimodal(spec, seed=seed, time_limit_s=time_limit_s)
        out.update(planned=plan.status.value, reason=plan.reason, planning_s=round(time.perf_counter() - t0, 2),
                   cut_short=plan.status.value == "timeout")
        if plan.status.value == "solved":
            out["baseline_rank"] = plan.stats.get("baseline_rank")
            out["grasp_quality"] = plan.stats.get("grasp_quality")
            for seg in plan.segments:
                robot.execute(seg)
            final = robot.true_object_pose()
            goal = spec.object.goal
            out.update(goal_error_m=round(float(np.linalg.norm(final[:3, 3] - goal[:3, 3])), 4),
                       dropped=robot.dropped(), max_tilt_in_hand_rad=round(robot.in_hand_tilt_rad(), 5),
                       actions=[s.action for s in plan.segments])
            out.update(_checked(spec, plan, check_plan))
    else:
        settings = RegraspSettings(analysis=AnalysisSettings(com="oracle" if method == "regrasp-oracle" else "geometric"))
        report = run(spec, robot, settings=settings, seed=seed, time_limit_s=time_limit_s)
        out.update(planned="solved" if report.executed.segments and report.status != "no_plan" else "not solved",
                   status=report.status, reason=report.reason, planning_s=round(time.perf_counter() - t0, 2),
                   replans=report.replans, goal_error_m=(report.goal_error or {}).get("xyz_m"),
                   goal_yaw_rad=(report.goal_error or {}).get("yaw_rad"), dropped=report.dropped,
                   max_tilt_in_hand_rad=report.max_tilt_in_hand_rad,
                   actions=[s.action for s in report.executed.segments],
                   cut_short=any(p.status.value == "timeout" for p in report.plans)
                   or "time limit" in (report.reason or ""),
                   observed_jumps=report.stats.get("observed_jumps", []))
        if report.executed.segments and report.executed.status.value == "solved":
            out.update(_checked(spec, report.executed, check_plan))
    if robot.hold_test is not None:
        h = robot.hold_test
        out["hold"] = {k: (round(float(v), 7) if not isinstance(v, bool) else v) for k, v in h.items()}
        dr = float(h["delta_r_rad"])
        out["delta_r_rad"] = dr
        out["stability"] = (1.0 / dr) if dr > 0 else None
        out["below_noise_floor"] = dr <= FLOOR_MARGIN * float(h["noise_floor_rad"])
    out["wall_s"] = round(time.perf_counter() - t0, 1)
    return out


def _run_and_write(job: tuple) -> dict:
    """One (seed, scene, method) run, written to its JSON file (a failed run is a result too)."""
    seed, name, method, time_limit_s, hold_s, out_dir = job
    try:
        row = run_one(name, seed, method, time_limit_s=time_limit_s, hold_s=hold_s)
    except Exception as exc:  # noqa: BLE001
        row = {"scene": name, "seed": seed, "method": method, "error": f"{type(exc).__name__}: {exc}"}
    (Path(out_dir) / f"s{seed}-{name}-{method}.json").write_text(json.dumps(row, indent=1) + "\n")
    return row


def _checked(spec, plan, check_plan) -> dict:
    """The commanded plan's check: verdict, codes and the first violations (so a failure can be
    read), and the segments where `check` found an observed jump (a slip a look saw, after
    which the loop re-planned: allowed, reported, not a violation)."""
    report = check_plan(spec, plan)
    return {"check_ok": report.ok, "check_codes": sorted(report.codes),
            "check_violations": [str(v) for v in report.violations[:5]],
            "check_observed_jumps": list(report.observed_jumps)}


def _floor_note(r: dict) -> str:
    """How a run's ΔR compares with its gravity-free twin (module docstring)."""
    floor = float(r["hold"]["noise_floor_rad"])
    if floor >= MOVING_FLOOR_RAD:
        return "†"  # it was already turning in the hand when the table went away
    return "≈" if r["delta_r_rad"] <= FLOOR_MARGIN * floor else ""


def summarize(out_dir: Path) -> str:
    rows = [json.loads(p.read_text()) for p in sorted(out_dir.glob("s*-*.json"))]
    by: dict[tuple[str, str], list[dict]] = {}
    for r in rows:
        by.setdefault((r["scene"], r["method"]), []).append(r)
    scenes = [s[0] for s in make_scenes.SCENES if any((s[0], m) in by for m in METHODS)]
    lines = ["| scene | " + " | ".join(f"{m}: lifted, ΔR per seed (rad), mean 1/ΔR" for m in METHODS) + " |",
             "|---|" + "---|" * len(METHODS)]
    for s in scenes:
        cells = []
        for m in METHODS:
            rs = sorted(by.get((s, m), []), key=lambda r: r["seed"])
            if not rs:
                cells.append("not run")
                continue
            lifted = [r for r in rs if "delta_r_rad" in r]
            per_seed = ", ".join(f"s{r['seed']}: " + (f"{r['delta_r_rad']:.2g}{_floor_note(r)}" if "delta_r_rad" in r
                                                        else ("error" if "error" in r else "–")) for r in rs)
            mean_stability = float(np.mean([1.0 / r["delta_r_rad"] if "delta_r_rad" in r and r["delta_r_rad"] > 0
                                            else 0.0 for r in rs]))
            cells.append(f"{len(lifted)}/{len(rs)}; {per_seed}; {mean_stability:.3g}")
        lines.append(f"| {s} | " + " | ".join(cells) + " |")
    lines.append("")
    lines.append("≈: within 5 % of the same hold's ΔR with gravity off (the noise floor): gravity added nothing "
                 "measurable. †: the gravity-free twin itself turned ≥ 1 mrad: the object was already moving in the "
                 "hand when the table went away. –: nothing was lifted (stability 0).")
    lines.append("")
    for m in METHODS:
        rs = [r for r in rows if r["method"] == m]
        lifted = sum(1 for r in rs if "delta_r_rad" in r)
        placed = sum(1 for r in rs if r.get("status") == "placed"
                     or (m == "baseline" and r.get("goal_error_m") is not None and r["goal_error_m"] <= 0.01
                         and not r.get("dropped")))
        dropped = sum(1 for r in rs if r.get("dropped"))
        errors = sum(1 for r in rs if "error" in r)
        cut = sum(1 for r in rs if r.get("cut_short"))
        failed = [r for r in rs if r.get("check_ok") is False]
        observed = sum(1 for r in rs if r.get("check_observed_jumps"))
        codes = sorted({c for r in failed for c in r.get("check_codes", [])})
        lines.append(f"- {m}: {len(rs)} runs, {lifted} lifted, {placed} placed at the goal (≤ 1 cm), {dropped} dropped, "
                     f"{cut} cut short by the planning budget; {len(failed)} executed plans fail `check`"
                     + (f"; {observed} have an observed jump, which `check` allows (a slip a look saw, "
                        "then a re-plan)" if observed else "")
                     + (f", codes {', '.join(codes)}" if codes else "") + (f", {errors} errors" if errors else ""))
    floors = [float(r["hold"]["noise_floor_rad"]) for r in rows if "hold" in r]
    still = [f for f in floors if f < MOVING_FLOOR_RAD]
    if floors:
        lines.append(f"- noise floor (ΔR of the gravity-free twin hold), over the {len(still)} of {len(floors)} holds "
                     f"whose object was at rest in the hand: median {np.median(still):.2g} rad, max {np.max(still):.2g} rad")
    text = "\n".join(lines) + "\n"
    (out_dir / "summary.md").write_text(text)
    _chart(by, scenes, out_dir / "table1_chart.png")
    return text


def _chart(by: dict, scenes: list[str], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(max(6, 0.9 * len(scenes) + 2), 4))
    width = 0.8 / len(METHODS)
    for k, m in enumerate(METHODS):
        vals = []
        for s in scenes:
            rs = by.get((s, m), [])
            vals.append(float(np.mean([1.0 / r["delta_r_rad"] if "delta_r_rad" in r and r["delta_r_rad"] > 0 else 0.0
                                       for r in rs])) if rs else 0.0)
        ax.bar(np.arange(len(scenes)) + (k - 1) * width, vals, width, label=m)
    ax.set_yscale("symlog", linthresh=1.0)
    ax.set_xticks(np.arange(len(scenes)), [s.replace("rearrange-", "re-").replace("random-", "ra-") for s in scenes],
                  rotation=45, ha="right")
    ax.set_ylabel("stability 1/ΔR (1/rad), 0 = not lifted")
    ax.set_title("Table I protocol on the simulated Fetch: mean 1/ΔR over the seeds run (0 = not lifted)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", default="0,1,2")
    p.add_argument("--scenes", default="all")
    p.add_argument("--methods", default=",".join(METHODS))
    p.add_argument("--time-limit", type=float, default=60.0)
    p.add_argument("--hold", type=float, default=5.0)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--out", default=str(OUT))
    p.add_argument("--summarize", action="store_true")
    args = p.parse_args(argv)
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    if args.summarize:
        print(summarize(out_dir))
        return 0
    scenes = [s[0] for s in make_scenes.SCENES] if args.scenes == "all" else args.scenes.split(",")
    methods = args.methods.split(",")
    (out_dir / "machine.json").write_text(json.dumps(machine(), indent=1) + "\n")
    todo = [(seed, name, method) for seed in (int(s) for s in args.seeds.split(",")) for name in scenes
            for method in methods if not (out_dir / f"s{seed}-{name}-{method}.json").exists()]
    jobs = [(seed, name, method, args.time_limit, args.hold, str(out_dir)) for seed, name, method in todo]
    if args.workers > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=args.workers) as pool:
            for row in pool.map(_run_and_write, jobs):
                print(json.dumps(row), flush=True)
    else:
        for job in jobs:
            print(json.dumps(_run_and_write(job)), flush=True)
    print(summarize(out_dir))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
