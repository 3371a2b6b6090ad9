"""Success against time limit: does a longer budget ever make the planner's answer worse?

    PYTHONPATH=src python benchmarks/bench_time_limits.py [--limits 0.5,1,2,5,10,30,60] [--seeds 3]
        [--com oracle|geometric] [--scenes DIR_OR_FILES,...] [--workers 1]
        [--runs benchmarks/results/time_limits_runs.jsonl] [--plot benchmarks/results/time_limits.png]
        [--no-check] [--analyze-only]

Every (scene, seed, T) is one `RegraspPlanner(scene, settings=RegraspSettings(analysis=
AnalysisSettings(com=...))).plan(seed=s, time_limit_s=T)` in a fresh process state (the
planner is built before the clock starts: building the robot model is not planning). The
scenes default to the 12 benchmark scenes (`benchmarks/scenes/`) and the shared scenes
(`shared/scenes/` beside the repository). `--com oracle` (the default, as the issue measured)
or the default geometric predictor.

Each run is appended as one JSON line to `--runs` as soon as it ends, so a long sweep can be
stopped and resumed: runs already in the file are skipped. A solved plan is verified by
`regrasp.check.check_plan` afterwards (untimed; `--no-check` skips it) and counts as solved
only when the checker accepts it.

Then, over every (scene, seed) whose limits all ran:
- the fraction solved and the median time to solve per T (and the plot, `--plot`);
- the largest overrun `planning_time_s - T` and the largest call time `wall_s - T`, against the
  allowed `max(0.1 T, 0.3 s)` (`regrasp.deadline.allowed_overrun_s`);
- "no scene infeasible at one T and solved at a longer one" and "success rate non-decreasing
  in T", each printed as held or not with the offending runs.
The last line printed is one JSON object with these figures. Exit status 1 when a check fails.
"""

from __future__ import annotations

import argparse
import json
import logging
import multiprocessing
import statistics
import sys
import time
from collections import defaultdict
from pathlib import Path

from _provenance import machine

ROOT = Path(__file__).resolve().parents[1]
BENCH_SCENES = ROOT / "benchmarks" / "scenes"
SHARED_SCENES = ROOT / "tests" / "data" / "scenes"  # the repository's copy of the shared scenes
RESULTS = ROOT / "benchmarks" / "results"
LIMITS = (0.5, 1.0, 2.0, 5.0, 10.0, 30.0, 60.0)


def scene_files(arg: str | None) -> list[Path]:
    """Scene files from folders or files (comma-separated); default: benchmark + shared scenes."""
    items = arg.split(",") if arg else [str(BENCH_SCENES), str(SHARED_SCENES)]
    out: list[Path] = []
    for item in items:
        p = Path(item)
        out += sorted(p.glob("*.json")) if p.is_dir() else [p] if p.is_file() else []
    return [p for p in out if _is_scene(p)]


def _is_scene(path: Path) -> bool:
    try:
        return json.loads(path.read_text()).get("format") == "regrasp.scene/1"
    except (OSError, ValueError, AttributeError):
        return False


def run_one(job: tuple[str, int, float, str, bool]) -> dict:
    """Plan one (scene, seed, T); the record written to the runs file."""
    from regrasp.analysis import AnalysisSettings  # noqa: PLC0415 - imported in each worker
    from regrasp.check import check_plan  # noqa: PLC0415
    from regrasp.deadline import allowed_overrun_s  # noqa: PLC0415
    from regrasp.io import load_scene  # noqa: PLC0415
    from regrasp.planner import RegraspPlanner, RegraspSettings  # noqa: PLC0415

    path, seed, limit, com, check = job
    spec = load_scene(path)
    planner = RegraspPlanner(spec, settings=RegraspSettings(analysis=AnalysisSettings(com=com)))
    t = time.perf_counter()
    plan = planner.plan(seed=seed, time_limit_s=limit)
    wall = time.perf_counter() - t
    record = {"scene": spec.name, "file": Path(path).name, "seed": seed, "time_limit_s": limit, "com": com,
              "status": plan.status.value, "reason": plan.reason,
              "planning_time_s": plan.stats.get("planning_time_s"), "wall_s": round(wall, 4),
              "allowed_overrun_s": round(allowed_overrun_s(limit), 4),
              "segments": len(plan.segments), "slides": sum(s.action == "slide" for s in plan.segments),
              "motion_queries": plan.stats.get("motion_queries"), "levels": plan.stats.get("intersections", {}).get("rounds"),
              "perception_s": round(sum(plan.stats.get("perception_time_s", {}).values()), 4)}
    if plan.status.value == "solved" and check:
        report = check_plan(spec, plan)
        record["check"] = "ok" if report.ok else ",".join(sorted({v.code for v in report.violations}))
    return record


def key(r: dict) -> tuple:
    return (r["file"], r["seed"], float(r["time_limit_s"]), r["com"])


def sweep(files: list[Path], seeds: int, limits: tuple[float, ...], com: str, check: bool, workers: int,
          runs_path: Path) -> None:
    done = {key(r) for r in read_runs(runs_path)}
    jobs = [(str(f), s, T, com, check) for s in range(seeds) for f in files for T in limits
            if (f.name, s, T, com) not in done]
    print(f"{len(jobs)} runs to do ({len(done)} already in {runs_path}), {workers} worker(s)", flush=True)
    runs_path.parent.mkdir(parents=True, exist_ok=True)
    with runs_path.open("a") as out:
        pool = multiprocessing.get_context("spawn").Pool(workers) if workers > 1 else None
        results = pool.imap_unordered(run_one, jobs) if pool else map(run_one, jobs)
        for i, r in enumerate(results, 1):
            out.write(json.dumps(r) + "\n")
            out.flush()
            print(f"[{i}/{len(jobs)}] {r['file']} seed {r['seed']} T={r['time_limit_s']:g}: {r['status']} in "
                  f"{r['planning_time_s']} s (wall {r['wall_s']} s){' check ' + r['check'] if 'check' in r else ''}",
                  flush=True)
        if pool:
            pool.close()
            pool.join()


def read_runs(path: Path) -> list[dict]:
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def solved(r: dict) -> bool:
    return r["status"] == "solved" and r.get("check", "ok") == "ok"


def analyze(runs: list[dict], limits: tuple[float, ...], com: str) -> dict:
    """The figures and checks over the (scene, seed) groups whose every limit ran."""
    groups: dict[tuple, dict[float, dict]] = defaultdict(dict)
    for r in runs:
        if r["com"] == com and float(r["time_limit_s"]) in limits:
            groups[(r["file"], r["seed"])][float(r["time_limit_s"])] = r
    complete = {g: by_t for g, by_t in groups.items() if all(T in by_t for T in limits)}
    used = [r for by_t in complete.values() for r in by_t.values()]
    per_t = {}
    for T in limits:
        rs = [by_t[T] for by_t in complete.values()]
        times = [r["planning_time_s"] for r in rs if solved(r)]
        per_t[T] = {"runs": len(rs), "solved": len(times), "infeasible": sum(r["status"] == "infeasible" for r in rs),
                    "timeout": sum(r["status"] == "timeout" for r in rs),
                    "fraction_solved": round(len(times) / len(rs), 4) if rs else None,
                    "median_time_to_solve_s": round(statistics.median(times), 3) if times else None}
    flips = []  # infeasible at T1, solved at a longer T2
    for (f, s), by_t in sorted(complete.items()):
        for i, T1 in enumerate(limits):
            for T2 in limits[i + 1:]:
                if by_t[T1]["status"] == "infeasible" and solved(by_t[T2]):
                    flips.append({"file": f, "seed": s, "infeasible_at": T1, "solved_at": T2})
    rates = [per_t[T]["fraction_solved"] for T in limits]
    drops = [{"from": limits[i], "to": limits[i + 1], "rate": [rates[i], rates[i + 1]]}
             for i in range(len(limits) - 1) if rates[i] is not None and rates[i + 1] < rates[i]]
    worse = [{"file": f, "seed": s, "solved_at": T1, "not_solved_at": T2}
             for (f, s), by_t in sorted(complete.items()) for i, T1 in enumerate(limits) for T2 in limits[i + 1:]
             if solved(by_t[T1]) and not solved(by_t[T2])]
    over = max(used, key=lambda r: r["planning_time_s"] - r["time_limit_s"], default=None)
    wall_over = max(used, key=lambda r: r["wall_s"] - r["time_limit_s"], default=None)
    beyond = [r for r in used if max(r["planning_time_s"], r["wall_s"]) > r["time_limit_s"] + r["allowed_overrun_s"]]
    bad = [r for r in used if r.get("check", "ok") != "ok"]
    return {
        "groups": len(complete), "groups_incomplete": len(groups) - len(complete), "runs": len(used),
        "per_limit": {f"{T:g}": v for T, v in per_t.items()},
        "largest_overrun": None if over is None else {
            "s": round(over["planning_time_s"] - over["time_limit_s"], 4), "file": over["file"], "seed": over["seed"],
            "time_limit_s": over["time_limit_s"], "planning_time_s": over["planning_time_s"]},
        "largest_call_overrun": None if wall_over is None else {
            "s": round(wall_over["wall_s"] - wall_over["time_limit_s"], 4), "file": wall_over["file"],
            "seed": wall_over["seed"], "time_limit_s": wall_over["time_limit_s"]},
        "beyond_allowed_overrun": [{k: r[k] for k in ("file", "seed", "time_limit_s", "planning_time_s", "wall_s")}
                                   for r in beyond],
        "infeasible_then_solved": flips, "success_rate_drops": drops, "solved_then_not_solved": worse,
        "check_failures": [{k: r[k] for k in ("file", "seed", "time_limit_s", "check")} for r in bad],
        "deadlines_held": not beyond, "no_infeasible_then_solved": not flips, "success_rate_non_decreasing": not drops,
    }


def plot(summary: dict, limits: tuple[float, ...], path: Path, title: str) -> None:
    import matplotlib  # noqa: PLC0415

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    per = [summary["per_limit"][f"{T:g}"] for T in limits]
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    ax.plot(limits, [p["fraction_solved"] for p in per], "o-", color="tab:blue", label="fraction solved")
    ax.set_xscale("log")
    ax.set_xticks(limits, [f"{T:g}" for T in limits])
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("time limit T (s)")
    ax.set_ylabel("fraction solved", color="tab:blue")
    ax2 = ax.twinx()
    med = [p["median_time_to_solve_s"] for p in per]
    ax2.plot([T for T, m in zip(limits, med) if m is not None], [m for m in med if m is not None], "s--",
             color="tab:orange", label="median time to solve")
    ax2.plot(limits, limits, ":", color="grey", linewidth=0.8, label="T")
    ax2.set_yscale("log")
    ax2.set_ylabel("median time to solve (s)", color="tab:orange")
    ax.set_title(title, fontsize=9)
    lines = ax.get_legend_handles_labels()[0] + ax2.get_legend_handles_labels()[0]
    ax.legend(lines, [ln.get_label() for ln in lines], loc="lower right", fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--limits", default=",".join(f"{T:g}" for T in LIMITS))
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--com", choices=("oracle", "geometric"), default="oracle")
    ap.add_argument("--scenes", default=None)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--runs", type=Path, default=RESULTS / "time_limits_runs.jsonl")
    ap.add_argument("--plot", type=Path, default=RESULTS / "time_limits.png")
    ap.add_argument("--no-check", action="store_true")
    ap.add_argument("--analyze-only", action="store_true", help="only summarise the runs file")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.ERROR)
    limits = tuple(sorted(float(x) for x in args.limits.split(",")))
    files = scene_files(args.scenes)
    if not files:
        print("no scene found", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    info = machine()
    if not args.analyze_only:
        sweep(files, args.seeds, limits, args.com, not args.no_check, args.workers, args.runs)
    summary = analyze(read_runs(args.runs), limits, args.com)
    print(f"\n{summary['groups']} (scene, seed) groups with every limit ({summary['groups_incomplete']} incomplete "
          f"left out), {summary['runs']} runs, com={args.com}")
    print(f"{'T (s)':>7} {'runs':>5} {'solved':>7} {'infeas':>7} {'timeout':>8} {'frac':>6} {'median solve (s)':>17}")
    for T in limits:
        p = summary["per_limit"][f"{T:g}"]
        print(f"{T:>7g} {p['runs']:>5} {p['solved']:>7} {p['infeasible']:>7} {p['timeout']:>8} "
              f"{p['fraction_solved'] if p['fraction_solved'] is not None else '-':>6} "
              f"{p['median_time_to_solve_s'] if p['median_time_to_solve_s'] is not None else '-':>17}")
    o, w = summary["largest_overrun"], summary["largest_call_overrun"]
    if o:
        print(f"largest overrun: {o['s']:+.3f} s ({o['file']} seed {o['seed']}, T={o['time_limit_s']:g}); "
              f"largest call overrun {w['s']:+.3f} s ({w['file']} seed {w['seed']}, T={w['time_limit_s']:g})")
    print(f"deadlines held (T + max(10 %, 0.3 s)): {'yes' if summary['deadlines_held'] else 'NO'} "
          f"{summary['beyond_allowed_overrun'] or ''}")
    print(f"no scene infeasible at one T and solved at a longer one: "
          f"{'yes' if summary['no_infeasible_then_solved'] else 'NO'} {summary['infeasible_then_solved'] or ''}")
    print(f"success rate non-decreasing in T: {'yes' if summary['success_rate_non_decreasing'] else 'NO'} "
          f"{summary['success_rate_drops'] or ''}")
    if summary["solved_then_not_solved"]:
        print(f"(per scene and seed, solved at one T and not at a longer one: {len(summary['solved_then_not_solved'])}: "
              f"{summary['solved_then_not_solved']})")
    if summary["groups"] and args.plot:
        plot(summary, limits, args.plot, f"regrasp, {summary['groups']} scene x seed, com={args.com}")
        print(f"plot: {args.plot}")
    doc = {"benchmark": "time_limits", "com": args.com, "limits": list(limits), "seeds": args.seeds,
           "scenes": [f.name for f in files], "runs_file": str(args.runs), "machine": info,
           "wall_s": round(time.perf_counter() - t0, 1), **summary}
    print(json.dumps(doc))
    ok = summary["deadlines_held"] and summary["no_infeasible_then_solved"] and summary["success_rate_non_decreasing"]
    return 0 if ok and not summary["check_failures"] else 1


if __name__ == "__main__":
    sys.exit(main())
