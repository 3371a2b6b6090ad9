"""#16's stability item: the physics executor with the learned, geometric and oracle COM.

    PYTHONPATH=src python benchmarks/bench_com_physics.py [--scenes DIR_OR_FILES] [--seeds 0,1,2]
        [--coms learned,geometric,oracle] [--runs DIR] [--out summary.json]

For every (scene, predictor, seed) it runs, one at a time,
`python -m regrasp execute SCENE --physics --com COM --seed S -o RUNS/SCENE_COM_sS.json`
(skipped when that report exists, so an interrupted benchmark resumes), then reads the
`regrasp.run/1` reports: status, goal error (cm, rad), whether the object dropped, the
largest tilt of the object in the hand (rad) and the re-plans. It prints one row per run,
then per predictor: runs placed, drops, median goal error and median / worst tilt, and
writes the summary (with every row) to `--out`.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_SCENES = f"{ROOT / 'tests/data/scenes'}"


def scene_files(arg: str) -> list[Path]:
    files: list[Path] = []
    for part in (p for p in arg.split(",") if p):
        path = Path(part)
        files.extend(sorted(path.glob("*.json")) if path.is_dir() else [path])
    return files


def execute(scene: Path, com: str, seed: int, report: Path, timeout_s: float) -> None:
    """One physics execution through the command line, its log beside the report."""
    cmd = [sys.executable, "-m", "regrasp", "execute", str(scene), "--physics", "--com", com, "--seed", str(seed),
           "-o", str(report)]
    with open(report.with_suffix(".log"), "w") as log:
        try:
            subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT, timeout=timeout_s, check=False,
                           env={**os.environ, "PYTHONPATH": os.environ.get("PYTHONPATH", str(ROOT / "src"))})
        except subprocess.TimeoutExpired:
            log.write(f"\n(timed out after {timeout_s:g} s)\n")


def row(scene: str, com: str, seed: int, report: Path) -> dict:
    if not report.exists():
        return {"scene": scene, "com": com, "seed": seed, "status": "no report"}
    d = json.loads(report.read_text())
    goal = d.get("goal_error") or {}
    return {"scene": scene, "com": com, "seed": seed, "status": d.get("status"),
            "goal_error_cm": None if goal.get("xyz_m") is None else round(100 * goal["xyz_m"], 2),
            "goal_error_rad": goal.get("yaw_rad"), "dropped": bool(d.get("dropped")),
            "max_tilt_in_hand_rad": d.get("max_tilt_in_hand_rad"), "replans": d.get("replans")}


def summarize(rows: list[dict]) -> dict:
    placed = [r for r in rows if r["status"] == "placed"]
    tilts = [r["max_tilt_in_hand_rad"] for r in rows if r.get("max_tilt_in_hand_rad") is not None]
    errs = [r["goal_error_cm"] for r in rows  # where it was put down: placed, or missed the goal
            if r["status"] in ("placed", "missed") and r.get("goal_error_cm") is not None]
    return {"runs": len(rows), "placed": len(placed), "dropped": sum(bool(r.get("dropped")) for r in rows),
            "statuses": {s: sum(r["status"] == s for r in rows) for s in sorted({str(r["status"]) for r in rows})},
            "median_goal_error_cm": round(statistics.median(errs), 2) if errs else None,
            "worst_goal_error_cm": max(errs) if errs else None,
            "median_tilt_rad": round(statistics.median(tilts), 4) if tilts else None,
            "worst_tilt_rad": round(max(tilts), 4) if tilts else None}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", default=DEFAULT_SCENES)
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--coms", default="learned,geometric,oracle")
    parser.add_argument("--runs", type=Path, default=Path("/tmp/regrasp-com-physics"))
    parser.add_argument("--timeout", type=float, default=900.0, help="seconds per execution")
    parser.add_argument("--summarize-only", action="store_true", help="read the reports, run nothing")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    args.runs.mkdir(parents=True, exist_ok=True)
    seeds = [int(s) for s in args.seeds.split(",") if s]
    coms = [c for c in args.coms.split(",") if c]
    rows = []
    for seed in seeds:
        for path in scene_files(args.scenes):
            for com in coms:
                report = args.runs / f"{path.stem}_{com}_s{seed}.json"
                if not report.exists() and not args.summarize_only:
                    execute(path, com, seed, report, args.timeout)
                r = row(path.stem, com, seed, report)
                rows.append(r)
                print(f"{r['scene']:<22} {com:<10} s{seed} {str(r['status']):<12} goal {r.get('goal_error_cm')} cm "
                      f"/ {r.get('goal_error_rad')} rad  dropped={r.get('dropped')} "
                      f"tilt={r.get('max_tilt_in_hand_rad')} rad  replans={r.get('replans')}", flush=True)
    summary = {com: summarize([r for r in rows if r["com"] == com and r["status"] != "no report"]) for com in coms}
    for com, s in summary.items():
        print(f"{com:<10} placed {s['placed']}/{s['runs']}  dropped {s['dropped']}  goal error median "
              f"{s['median_goal_error_cm']} cm (worst {s['worst_goal_error_cm']})  tilt median {s['median_tilt_rad']} "
              f"rad (worst {s['worst_tilt_rad']})")
    out = {"seeds": seeds, "coms": coms, "summary": summary, "rows": rows}
    if args.out:
        args.out.write_text(json.dumps(out, indent=1) + "\n")
    print(json.dumps({"summary": summary}))


if __name__ == "__main__":
    main()
