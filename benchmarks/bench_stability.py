"""The paper's Table I: the stability of the grasp each planner lifts with, `direct` against `regrasp`.

    PYTHONPATH=src python benchmarks/bench_stability.py [--scenes 'benchmarks/scenes/*.json'] [--seeds 2]
        [--com oracle|geometric] [--time-limit 60] [--workers 2]
        [--table benchmarks/results/stability_table.md] [--chart benchmarks/results/stability_chart.png]

For every scene (a glob; default the 12 scenes in benchmarks/scenes/) and seed 0..N-1, both
planners plan: `direct` (the baseline: the best reachable grasp at the start, no rearrangement)
and `regrasp` (the paper's MDP), each as `RegraspPlanner(spec, settings=RegraspSettings(planner=...,
analysis=AnalysisSettings(com=...))).plan(seed=s, time_limit_s=...)`. The plan's final lifting grasp
(the grasp of the last segment with action `lift`) is then tested in MuJoCo with
`regrasp.sim.stability(spec, grasp, object_pose=P)`, P being the placement it lifts from (the
object pose of the last non-holding segment before the lift: where the object rested). Scoring: a
planner that does not solve the scene (or hands back no lift) scores stability 0, as the paper's
baseline did where it could not grasp at all; a plan whose grasp drops the object (`fell`) scores 0
too (`regrasp.sim.stability` gives a fallen object stability 0), and the drop is reported. Every plan is also verified with
`regrasp.check.check_plan` (untimed).

Parallelism: the (scene, planner, seed) jobs go through `run_all(jobs, executor)`, which accepts
any `concurrent.futures.Executor`-like object (anything whose `submit(fn, *args)` returns futures
with `.result()`): `--workers N` uses a `ProcessPoolExecutor(N)` (default 2), `--workers 0` runs in
process, one after another. From Python, `run_all(jobs, executor)` takes a Dask
`distributed.Client(...).get_executor()`, or for Ray a small adaptor whose `submit(fn, *args)` calls
`ray.remote(fn).remote(*args).future()`; the workers need `regrasp` (and `regrasp[sim]`) importable.
Each job is a tuple of plain arguments (scene path, planner, seed, com, time limit) for the top-level
function `run_job(scene_path, planner, seed, com, time_limit_s)`, so jobs and results pickle. Note that with parallel workers the planning times include contention.

Outputs: a readable table per run and per scene on the console; the Markdown Table I (object,
mass, mean stability and ΔR per planner, fell/failed counts, planning stats) in `--table`; a
log-scale bar chart (baseline vs regrasp per object, rearrange and random scenes grouped) in
`--chart`; and, as the last line printed, one JSON object (see benchmarks/README.md). Exit status:
0, or 1 when a solved `regrasp` plan fails the check (a `direct` plan lifting with a low-quality
grasp fails it by design and is only counted), 2 when no scene matched.
"""

from __future__ import annotations

import argparse
import glob
import json
import math
import os
import statistics
import sys
import time
import traceback
from collections.abc import Iterable, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor
from pathlib import Path

from _provenance import machine, median

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_SCENES = str(ROOT / "benchmarks" / "scenes" / "*.json")
DEFAULT_TABLE = ROOT / "benchmarks" / "results" / "stability_table.md"
DEFAULT_CHART = ROOT / "benchmarks" / "results" / "stability_chart.png"
PLANNERS = ("direct", "regrasp")  # baseline first


# ----------------------------------------------------------------------------------------- one job

def _lift(plan) -> tuple[object, object] | None:
    """(grasp, placement) of the plan's final lift: the lift's grasp and the pose the object rested at."""
    segments = list(plan.segments)
    for i in range(len(segments) - 1, -1, -1):
        if segments[i].action != "lift":
            continue
        grasp = segments[i].grasp
        rest = next((s.object_pose for s in reversed(segments[:i]) if not s.holding and s.object_pose is not None),
                    None)
        return grasp, rest if rest is not None else segments[i].object_pose
    return None


def run_job(scene_path: str, planner: str, seed: int, com: str, time_limit_s: float) -> dict:
    """Plan one (scene, planner, seed), check the plan, measure its lifting grasp's stability. Plain dict out."""
    from regrasp.analysis import AnalysisSettings
    from regrasp.check import check_plan
    from regrasp.io import load_scene
    from regrasp.planner import RegraspPlanner, RegraspSettings
    from regrasp.sim import stability

    spec = load_scene(scene_path)
    rec: dict = {"scene": spec.name, "file": Path(scene_path).name, "object": spec.object.name,
                 "mass_kg": round(spec.object.mass, 4), "planner": planner, "seed": seed, "status": "error",
                 "reason": None, "planning_time_s": None, "task_replans": None, "motion_queries": None,
                 "grasp_quality": None, "check_ok": None, "violations": [], "lifted": False,
                 "stability": 0.0, "delta_r": None, "fell": None, "gravity_torque_nm": None,
                 "holding_torque_nm": None, "contact_torque_nm": None, "sim_time_s": None, "error": None}
    t0 = time.perf_counter()
    try:
        settings = RegraspSettings(planner=planner, analysis=AnalysisSettings(com=com))
        plan = RegraspPlanner(spec, settings=settings).plan(seed=seed, time_limit_s=time_limit_s,
                                                           progress=lambda _msg: None)
    except Exception as exc:  # noqa: BLE001 - a refused scene is a failure of that planner, not of the benchmark
        rec["error"] = f"{type(exc).__name__}: {exc}"
        rec["wall_s"] = round(time.perf_counter() - t0, 3)
        return rec
    rec["wall_s"] = round(time.perf_counter() - t0, 3)
    st = plan.stats
    rec.update(status=plan.status.value, reason=plan.reason, planning_time_s=st.get("planning_time_s"),
               task_replans=st.get("task_replans"), motion_queries=st.get("motion_queries"),
               grasp_quality=st.get("grasp_quality"))
    try:
        report = check_plan(spec, plan)
        if report.checked or not report.ok:
            rec["check_ok"] = bool(report.ok)
            rec["violations"] = sorted(report.codes)
    except Exception as exc:  # noqa: BLE001
        rec["check_ok"] = False
        rec["violations"] = [f"check raised {type(exc).__name__}: {exc}"]
    lift = _lift(plan) if plan.status.value == "solved" else None
    if lift is None or lift[0] is None:
        return rec  # failed: stability 0
    grasp, placement = lift
    t1 = time.perf_counter()
    try:
        res = stability(spec, grasp, object_pose=placement)
    except Exception as exc:  # noqa: BLE001 - e.g. a grasp wider than the pads: scored as a failure
        rec["error"] = f"stability: {type(exc).__name__}: {exc}"
        return rec
    rec.update(lifted=True, stability=float(res.stability), delta_r=float(res.delta_r), fell=bool(res.fell),
               gravity_torque_nm=round(float(res.gravity_torque), 5),
               holding_torque_nm=round(float(res.holding_torque), 5),
               contact_torque_nm=None if math.isnan(res.contact_torque) else round(float(res.contact_torque), 5),
               max_slip_m=round(float(res.max_slip_m), 5),
               drop_m=round(float(res.drop_m), 5), com_drop_m=round(float(res.com_drop_m), 5),
               pad_contacts_at_release=int(res.pad_contacts_at_release),
               sim_time_s=round(time.perf_counter() - t1, 3))
    return rec


def _safe_job(args: tuple) -> dict:
    try:
        return run_job(*args)
    except Exception as exc:  # noqa: BLE001 - never lose the whole run to one job
        scene_path, planner, seed = args[0], args[1], args[2]
        return {"scene": Path(scene_path).stem, "file": Path(scene_path).name, "object": None, "mass_kg": None,
                "planner": planner, "seed": seed, "status": "error", "stability": 0.0, "lifted": False,
                "error": f"{type(exc).__name__}: {exc}", "traceback": traceback.format_exc(limit=5)}


# ------------------------------------------------------------------------------------------ runner

def run_all(jobs: Sequence[tuple], executor: Executor | None, *, on_result=None) -> list[dict]:
    """Run every job (a tuple of `run_job`'s arguments); results in job order.

    `executor` is anything with `submit(fn, arg)` returning futures (`ProcessPoolExecutor`,
    `ThreadPoolExecutor`, a Dask client's executor, ...); None runs the jobs here, in order.
    `on_result(record)` is called as each job finishes (in completion order).
    """
    results: list[dict | None] = [None] * len(jobs)
    if executor is None:
        for i, job in enumerate(jobs):
            results[i] = _safe_job(tuple(job))
            if on_result:
                on_result(results[i])
        return results  # type: ignore[return-value]
    from concurrent.futures import as_completed

    futures = {executor.submit(_safe_job, tuple(job)): i for i, job in enumerate(jobs)}
    for fut in as_completed(futures):
        i = futures[fut]
        try:
            results[i] = fut.result()
        except Exception as exc:  # noqa: BLE001 - a worker that died
            scene_path, planner, seed = jobs[i][0], jobs[i][1], jobs[i][2]
            results[i] = {"scene": Path(scene_path).stem, "file": Path(scene_path).name, "object": None,
                          "mass_kg": None, "planner": planner, "seed": seed, "status": "error",
                          "stability": 0.0, "lifted": False, "error": f"worker: {type(exc).__name__}: {exc}"}
        if on_result:
            on_result(results[i])
    return results  # type: ignore[return-value]


# ------------------------------------------------------------------------------------- aggregation

def _mean(values: Iterable) -> float | None:
    clean = [v for v in values if v is not None]
    return None if not clean else round(float(statistics.fmean(clean)), 4)


def kind_of(file_name: str) -> str:
    return "rearrange" if file_name.startswith("rearrange") else "random" if file_name.startswith("random") else "other"


def summarize_planner(runs: Sequence[dict]) -> dict:
    return {
        "runs": len(runs),
        "solved": sum(r["status"] == "solved" for r in runs),
        "verified": sum(r["status"] == "solved" and bool(r.get("check_ok")) for r in runs),
        "failed": sum(not r.get("lifted") for r in runs),
        "fell": sum(bool(r.get("fell")) for r in runs),
        "never_gripped": sum(r.get("lifted", False) and r.get("pad_contacts_at_release") == 0 for r in runs),
        "low_quality": sum(r.get("grasp_quality") == "low" for r in runs),
        "mean_stability": _mean([r.get("stability", 0.0) for r in runs]),
        "mean_delta_r": _mean([r.get("delta_r") for r in runs]),
        "mean_torque_ratio": _mean([r["contact_torque_nm"] / r["holding_torque_nm"] for r in runs
                                    if r.get("contact_torque_nm") is not None and r.get("holding_torque_nm")]),
        "median_planning_time_s": median([r.get("planning_time_s") for r in runs]),
        "median_task_replans": median([r.get("task_replans") for r in runs]),
        "median_motion_queries": median([r.get("motion_queries") for r in runs]),
        "statuses": {s: sum(r["status"] == s for r in runs) for s in sorted({r["status"] for r in runs})},
    }


def aggregate(runs: Sequence[dict]) -> tuple[dict, dict]:
    scenes: dict[str, dict] = {}
    for file_name in dict.fromkeys(r["file"] for r in runs):
        mine = [r for r in runs if r["file"] == file_name]
        obj = next((r["object"] for r in mine if r.get("object")), Path(file_name).stem)
        mass = next((r["mass_kg"] for r in mine if r.get("mass_kg") is not None), None)
        entry = {"scene": Path(file_name).stem, "object": obj, "mass_kg": mass, "kind": kind_of(file_name)}
        for p in PLANNERS:
            entry[p] = summarize_planner([r for r in mine if r["planner"] == p])
        b, g = entry["direct"]["mean_stability"] or 0.0, entry["regrasp"]["mean_stability"] or 0.0
        entry["regrasp_ge_baseline"] = g >= b
        entry["regrasp_gt_baseline"] = g > b
        scenes[entry["scene"]] = entry
    rearr = [e for e in scenes.values() if e["kind"] == "rearrange"]
    summary = {
        "scenes": len(scenes),
        "regrasp_ge_baseline": sum(e["regrasp_ge_baseline"] for e in scenes.values()),
        "rearrange_scenes": len(rearr),
        "rearrange_regrasp_gt_baseline": sum(e["regrasp_gt_baseline"] for e in rearr),
        "rearrange_baseline_failed_or_dropped": sorted(
            e["scene"] for e in rearr if e["direct"]["failed"] or e["direct"]["fell"]),
        "rearrange_baseline_failed": sorted(e["scene"] for e in rearr if e["direct"]["failed"]),
        "rearrange_baseline_dropped": sorted(e["scene"] for e in rearr if e["direct"]["fell"]),
        "never_gripped": {p: sorted(e["scene"] for e in scenes.values() if e[p]["never_gripped"]) for p in PLANNERS},
        "regrasp_failed_or_dropped": sorted(
            e["scene"] for e in scenes.values() if e["regrasp"]["failed"] or e["regrasp"]["fell"]),
        "bad_plans": {p: sum(r["planner"] == p and r["status"] == "solved" and r.get("check_ok") is False
                             for r in runs) for p in PLANNERS},
        "planners": {p: summarize_planner([r for r in runs if r["planner"] == p]) for p in PLANNERS},
    }
    summary["targets_met"] = {
        "regrasp_ge_baseline_everywhere": summary["regrasp_ge_baseline"] == len(scenes),
        "rearrange_strictly_higher_ge_5_of_6": summary["rearrange_regrasp_gt_baseline"] >= min(5, len(rearr)),
    }
    return scenes, summary


# ----------------------------------------------------------------------------------------- outputs

def _f(value, spec: str = ".2f") -> str:
    return "-" if value is None else format(value, spec)


def _stab(s: dict) -> str:
    text = _f(s["mean_stability"], ".3g")
    marks = []
    if s["failed"]:
        marks.append(f"{s['failed']}✗")
    if s["fell"]:
        marks.append(f"{s['fell']}↓")
    if s.get("never_gripped"):
        marks.append(f"{s['never_gripped']}∅")
    return text + (f" ({', '.join(marks)})" if marks else "")


ROW = "{scene:<22} {planner:<8} {seed:>4} {status:<10} {time:>7} {replans:>7} {queries:>7} {grasp:>5} {stab:>9} {dr:>9} {fell:>5}  {check}"


def print_header() -> None:
    print(ROW.format(scene="scene", planner="planner", seed="seed", status="status", time="time_s",
                     replans="replans", queries="queries", grasp="grasp", stab="stability", dr="ΔR_rad",
                     fell="fell", check="check"), flush=True)


def print_run(r: dict) -> None:
    check = "-" if r.get("check_ok") is None else "ok" if r["check_ok"] else "bad: " + ",".join(r.get("violations", []))
    note = r.get("error") or (r.get("reason") if r["status"] != "solved" else None)
    if note:
        check += f"  ({note[:70]})"
    fell = "-" if r.get("fell") is None else "yes" if r["fell"] else "no"
    print(ROW.format(scene=r["scene"][:22], planner=r["planner"], seed=r["seed"], status=r["status"],
                     time=_f(r.get("planning_time_s")), replans=_f(r.get("task_replans"), "d"),
                     queries=_f(r.get("motion_queries"), "d"), grasp=r.get("grasp_quality") or "-",
                     stab=_f(r.get("stability"), ".3g"), dr=_f(r.get("delta_r"), ".4f"), fell=fell, check=check),
          flush=True)


def markdown_table(scenes: dict, summary: dict, meta: dict) -> str:
    lines = [
        "# Table I: grasp stability, baseline (`direct`) vs `regrasp`",
        "",
        f"Generated by `benchmarks/bench_stability.py` ({meta['command']}); com `{meta['com']}`, "
        f"{meta['seeds']} seed(s), time limit {meta['time_limit_s']:g} s, {meta['workers']} worker(s), "
        f"regrasp {meta['machine']['regrasp']}, wall {meta['wall_s']:.0f} s.",
        "",
        "Stability = 1/ΔR (capped at 1000), mean over seeds; a planner that fails scores 0. "
        "✗ = runs without a lift (unsolved), ↓ = runs whose grasp dropped the object in simulation "
        "(scored 0), ∅ = runs whose pads touched no part of the object (it falls: scored 0). ΔR (rad) is the "
        "mean over runs that lifted; τ/limit is gravity's torque about the line through the pads' contact "
        "patches, as simulated, over the scene's `max_holding_torque` (> 1: the grasp cannot hold). Planning "
        "stats are medians over seeds (time includes contention between parallel workers).",
        "",
        "| kind | object | mass (kg) | baseline stability | regrasp stability | baseline ΔR | regrasp ΔR "
        "| baseline / regrasp τ/limit | baseline time (s) | regrasp time (s) | regrasp re-plans "
        "| baseline / regrasp motion queries | check (b / r) |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    for e in sorted(scenes.values(), key=lambda e: (e["kind"] != "rearrange", e["object"])):
        b, g = e["direct"], e["regrasp"]

        def chk(s: dict) -> str:
            return f"{s['verified']}/{s['solved']}" if s["solved"] else "-"

        bold = "**" if e["regrasp_gt_baseline"] else ""
        lines.append(
            f"| {e['kind']} | {e['object']} | {_f(e['mass_kg'])} | {_stab(b)} | {bold}{_stab(g)}{bold} "
            f"| {_f(b['mean_delta_r'], '.4f')} | {_f(g['mean_delta_r'], '.4f')} "
            f"| {_f(b['mean_torque_ratio'], '.2f')} / {_f(g['mean_torque_ratio'], '.2f')} "
            f"| {_f(b['median_planning_time_s'], '.1f')} | {_f(g['median_planning_time_s'], '.1f')} "
            f"| {_f(g['median_task_replans'], '.0f')} "
            f"| {_f(b['median_motion_queries'], '.0f')} / {_f(g['median_motion_queries'], '.0f')} "
            f"| {chk(b)} / {chk(g)} |")
    lines += [
        "",
        f"- regrasp ≥ baseline in {summary['regrasp_ge_baseline']}/{summary['scenes']} scenes; strictly higher "
        f"in {summary['rearrange_regrasp_gt_baseline']}/{summary['rearrange_scenes']} rearrange scenes.",
        f"- baseline failed (no lift) in rearrange scenes: {', '.join(summary['rearrange_baseline_failed']) or 'none'}; "
        f"dropped the object: {', '.join(summary['rearrange_baseline_dropped']) or 'none'}.",
        f"- regrasp failed or dropped: {', '.join(summary['regrasp_failed_or_dropped']) or 'none'}.",
        f"- check: verified/solved plans per planner; solved plans failing `check_plan`: baseline "
        f"{summary['bad_plans']['direct']} (expected when `direct` lifts with a low-quality grasp), regrasp "
        f"{summary['bad_plans']['regrasp']}.",
        "",
    ]
    return "\n".join(lines)


def bar_chart(scenes: dict, path: Path) -> None:
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415
    from matplotlib.patches import Patch  # noqa: PLC0415

    entries = sorted(scenes.values(), key=lambda e: (e["kind"] != "rearrange", e["object"]))
    floor = 1e-1  # where a stability of 0 (failure) is drawn on the log axis
    fig, ax = plt.subplots(figsize=(max(6.0, 0.75 * len(entries) + 2), 4.2))
    xs, gap, x = [], 0.8, 0.0
    for i, e in enumerate(entries):
        if i and e["kind"] != entries[i - 1]["kind"]:
            x += gap
        xs.append(x)
        x += 1.0
    w = 0.38
    colors = {"direct": "#bbbbbb", "regrasp": "#2a6fbb"}
    for j, p in enumerate(PLANNERS):
        for xi, e in zip(xs, entries):
            s = e[p]
            v = s["mean_stability"] or 0.0
            failed = v <= 0
            ax.bar(xi + (j - 0.5) * w, floor if failed else v, w, color="white" if failed else colors[p],
                   edgecolor=colors[p] if not failed else "#cc3333", hatch="//" if failed else None,
                   linewidth=1.0)
            if failed:
                ax.text(xi + (j - 0.5) * w, floor * 1.15, "✗", ha="center", va="bottom", color="#cc3333", fontsize=8)
            elif s["fell"]:
                mark = "↓∅" if s.get("never_gripped") else "↓"
                ax.text(xi + (j - 0.5) * w, v * 1.15, mark, ha="center", va="bottom", color="#cc3333", fontsize=8)
    ax.set_yscale("log")
    ax.set_ylim(floor * 0.8, 3e3)
    ax.axhline(1e3, color="#888888", linewidth=0.6, linestyle=":")
    ax.set_xticks(xs)
    ax.set_xticklabels([e["object"] for e in entries], rotation=40, ha="right")
    ax.set_ylabel("stability 1/ΔR (log; cap 1000)")
    for kind in ("rearrange", "random"):
        ks = [xi for xi, e in zip(xs, entries) if e["kind"] == kind]
        if ks:
            ax.text((min(ks) + max(ks)) / 2, 2.2e3, kind, ha="center", va="center", fontsize=9, style="italic")
    ax.legend(handles=[Patch(color=colors["direct"], label="baseline (direct)"),
                       Patch(color=colors["regrasp"], label="regrasp"),
                       Patch(facecolor="white", edgecolor="#cc3333", hatch="//", label="failed (0)")],
              loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8, framealpha=0.9)
    ax.set_title("Grasp stability per object (mean over seeds; ↓ = dropped in simulation, "
                 "∅ = pads never touched it: capped by free fall)", fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def print_scenes(scenes: dict) -> None:
    print("\nper scene (stability mean over seeds, ✗ = unsolved runs scored 0, ↓ = dropped, ∅ = never gripped; times are medians)")
    print(f"{'kind':<10} {'object':<12} {'mass':>5} {'baseline':>14} {'regrasp':>14} {'ΔR_b':>8} {'ΔR_r':>8} "
          f"{'t_b':>6} {'t_r':>6} {'replans':>7} {'queries':>7}  r≥b")
    for e in sorted(scenes.values(), key=lambda e: (e["kind"] != "rearrange", e["object"])):
        b, g = e["direct"], e["regrasp"]
        print(f"{e['kind']:<10} {e['object'][:12]:<12} {_f(e['mass_kg']):>5} {_stab(b):>14} {_stab(g):>14} "
              f"{_f(b['mean_delta_r'], '.4f'):>8} {_f(g['mean_delta_r'], '.4f'):>8} "
              f"{_f(b['median_planning_time_s'], '.1f'):>6} {_f(g['median_planning_time_s'], '.1f'):>6} "
              f"{_f(g['median_task_replans'], '.0f'):>7} {_f(g['median_motion_queries'], '.0f'):>7}  "
              f"{'>' if e['regrasp_gt_baseline'] else '=' if e['regrasp_ge_baseline'] else '<'}")


# --------------------------------------------------------------------------------------------- CLI

def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", default=DEFAULT_SCENES, help="a glob of scene files (default: the 12 in benchmarks/scenes)")
    parser.add_argument("--seeds", type=int, default=2, help="seeds 0..N-1 per scene and planner (default 2)")
    parser.add_argument("--com", choices=("oracle", "geometric"), default="oracle",
                        help="centre-of-mass predictor (default oracle)")
    parser.add_argument("--time-limit", type=float, default=60.0, help="seconds per plan (default 60)")
    parser.add_argument("--workers", type=int, default=2,
                        help="ProcessPoolExecutor workers (default 2); 0 = in process, sequential")
    parser.add_argument("--table", type=Path, default=DEFAULT_TABLE, help=f"Markdown table (default {DEFAULT_TABLE})")
    parser.add_argument("--chart", type=Path, default=DEFAULT_CHART, help=f"bar chart PNG (default {DEFAULT_CHART})")
    args = parser.parse_args(argv)
    if args.seeds < 1 or not args.time_limit > 0 or args.workers < 0:
        parser.error("--seeds must be >= 1, --time-limit > 0, --workers >= 0")
    return args


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    files = sorted(glob.glob(args.scenes))
    info = machine()
    print(f"bench_stability: {len(files)} scenes x {args.seeds} seeds x planners {','.join(PLANNERS)}, com {args.com}, "
          f"time limit {args.time_limit:g} s, workers {args.workers}; machine: {info['nproc']} cpus, "
          f"load {info['load_avg_1m']}, python {info['python']}, regrasp {info['regrasp']}", flush=True)
    if not files:
        print(f"no scene files match {args.scenes}", file=sys.stderr)
        print(json.dumps({"benchmark": "stability", "error": "no scenes"}))
        return 2
    jobs = [(f, p, seed, args.com, args.time_limit) for f in files for seed in range(args.seeds) for p in PLANNERS]
    t0 = time.perf_counter()
    print_header()
    if args.workers == 0:
        runs = run_all(jobs, None, on_result=print_run)
    else:
        for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):  # one core per worker
            os.environ.setdefault(var, "1")
        import multiprocessing  # noqa: PLC0415

        with ProcessPoolExecutor(max_workers=args.workers, mp_context=multiprocessing.get_context("spawn")) as ex:
            runs = run_all(jobs, ex, on_result=print_run)
    wall = time.perf_counter() - t0
    scenes, summary = aggregate(runs)
    print_scenes(scenes)
    meta = {"com": args.com, "seeds": args.seeds, "time_limit_s": args.time_limit, "workers": args.workers,
            "machine": info, "wall_s": round(wall, 1),
            "command": "`" + " ".join(["benchmarks/bench_stability.py", *(sys.argv[1:] if argv is None else argv)]) + "`"}
    args.table.parent.mkdir(parents=True, exist_ok=True)
    args.table.write_text(markdown_table(scenes, summary, meta), encoding="utf-8")
    chart_error = None
    try:
        bar_chart(scenes, args.chart)
    except Exception as exc:  # noqa: BLE001 - the table and JSON still count
        chart_error = f"{type(exc).__name__}: {exc}"
        print(f"chart not written: {chart_error}", file=sys.stderr)
    print(f"\nregrasp >= baseline in {summary['regrasp_ge_baseline']}/{summary['scenes']} scenes; strictly higher in "
          f"{summary['rearrange_regrasp_gt_baseline']}/{summary['rearrange_scenes']} rearrange scenes; baseline "
          f"failed/dropped in rearrange: {', '.join(summary['rearrange_baseline_failed_or_dropped']) or 'none'}; "
          f"wall {wall:.0f} s; table {args.table}, chart {args.chart if chart_error is None else '(failed)'}")
    out = {"benchmark": "stability", **{k: v for k, v in meta.items() if k != "command"}, "scenes_glob": args.scenes,
           "table": str(args.table), "chart": None if chart_error else str(args.chart), "summary": summary,
           "scenes": scenes, "runs": runs}
    print(json.dumps(out, default=lambda o: None if isinstance(o, float) and not math.isfinite(o) else str(o)),
          flush=True)
    return 1 if summary["bad_plans"]["regrasp"] else 0


if __name__ == "__main__":
    sys.exit(main())
