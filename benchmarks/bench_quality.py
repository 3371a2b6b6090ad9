"""Does the planner's grasp quality predict what the simulator does? A confusion table per rule.

    PYTHONPATH=src python benchmarks/bench_quality.py [--scenes 'benchmarks/scenes/*.json']
        [--grasps 10] [--seed 1] [--hold-rad 0.05]

For every scene, the grasp analysis runs with the exact centre of mass (oracle COM, no noise,
so only the quality rule is tested), `--grasps` of its grasps are drawn at random (seeded), and
each is tested in MuJoCo with `regrasp.sim.stability` at the object's start pose. A grasp
*held* when the object did not fall and turned less than `--hold-rad` in 5 s. Three rules
predict "holds" and are scored against that:

* `formats`: FORMATS.md's τ (about the closing axis through the grasp origin) ≤ the limit;
* `planner`: the analysis's verdict (`high_quality`: τ and the torque at the pads' estimated
  contact patches, from the table-completed cloud, both ≤ the limit);
* `sim_contacts`: the torque about the line through the contact patches the simulator found
  ≤ the limit (how well the simulated contact model follows the holding limit at all).

Grasps wider than the open gripper where the simulator looks are skipped and counted. The
table prints per rule the counts (predicted high & held, high & not held, low & held,
low & not held) and agreement; the last line is one JSON object with the same numbers,
per scene and in total.
"""

from __future__ import annotations

import argparse
import glob
import json
import sys
import time
from pathlib import Path

import numpy as np

from _provenance import machine

ROOT = Path(__file__).resolve().parents[1]
RULES = ("formats", "planner", "sim_contacts")


def grasp_records(scene_path: str, n_grasps: int, seed: int, hold_rad: float) -> tuple[list[dict], int]:
    """(one record per simulated grasp, grasps skipped as too wide) for one scene."""
    from regrasp.analysis import AnalysisSettings, analyze
    from regrasp.errors import InvalidArgumentError
    from regrasp.io import load_scene
    from regrasp.scene import Scene
    from regrasp.sim import stability

    spec = load_scene(scene_path)
    analysis = analyze(Scene.from_spec(spec), np.random.default_rng(seed),
                       settings=AnalysisSettings(com="oracle", oracle_sigma_m=0.0))
    limit = spec.gripper.max_holding_torque
    poses = analysis.grasps.poses
    pick = np.random.default_rng(seed).choice(len(poses), size=min(n_grasps, len(poses)), replace=False)
    records, skipped = [], 0
    for k in pick:
        try:
            res = stability(spec, poses[k])
        except InvalidArgumentError:
            skipped += 1
            continue
        held = (not res.fell) and res.delta_r < hold_rad
        records.append({
            "scene": Path(scene_path).stem, "grasp": int(k), "held": bool(held), "delta_r": round(res.delta_r, 5),
            "fell": bool(res.fell), "limit_nm": limit, "tau_nm": round(float(analysis.torques[k]), 5),
            "planner_contact_tau_nm": round(float(analysis.contact_torques[k]), 5)
            if analysis.contact_torques is not None and np.isfinite(analysis.contact_torques[k]) else None,
            "sim_contact_tau_nm": None if np.isnan(res.contact_torque) else round(res.contact_torque, 5),
            "formats": bool(analysis.torques[k] <= limit), "planner": bool(analysis.high_quality[k]),
            "sim_contacts": bool(not np.isnan(res.contact_torque) and res.contact_torque <= limit),
        })
    return records, skipped


def confusion(records: list[dict], rule: str) -> dict:
    c = {"high_held": 0, "high_not_held": 0, "low_held": 0, "low_not_held": 0}
    for r in records:
        c[("high_" if r[rule] else "low_") + ("held" if r["held"] else "not_held")] += 1
    n = len(records)
    c["agreement"] = round((c["high_held"] + c["low_not_held"]) / n, 4) if n else None
    return c


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenes", default=str(ROOT / "benchmarks" / "scenes" / "*.json"))
    parser.add_argument("--grasps", type=int, default=10, help="random grasps per scene (default 10)")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--hold-rad", type=float, default=0.05, help="ΔR below which a grasp held (rad)")
    args = parser.parse_args(argv)
    paths = sorted(glob.glob(args.scenes))
    if not paths:
        print(f"no scene matches {args.scenes!r}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    records: list[dict] = []
    skipped: dict[str, int] = {}
    for path in paths:
        mine, skipped[Path(path).stem] = grasp_records(path, args.grasps, args.seed, args.hold_rad)
        records += mine
        print(f"{Path(path).stem:<22} grasps {len(mine):>3} (skipped {skipped[Path(path).stem]}) held "
              f"{sum(r['held'] for r in mine):>3}  " + "  ".join(
                  f"{rule} {confusion(mine, rule)['agreement']}" for rule in RULES), flush=True)
    print(f"\n{'rule':<14} {'high&held':>10} {'high&not':>10} {'low&held':>10} {'low&not':>10} {'agreement':>10}")
    total = {rule: confusion(records, rule) for rule in RULES}
    for rule, c in total.items():
        print(f"{rule:<14} {c['high_held']:>10} {c['high_not_held']:>10} {c['low_held']:>10} "
              f"{c['low_not_held']:>10} {c['agreement']:>10}")
    scenes = sorted({r["scene"] for r in records})
    print(json.dumps({
        "benchmark": "quality", "grasps": len(records), "held": sum(r["held"] for r in records),
        "skipped": skipped, "hold_rad": args.hold_rad, "seed": args.seed, "total": total,
        "per_scene": {s: {rule: confusion([r for r in records if r["scene"] == s], rule) for rule in RULES}
                      for s in scenes},
        "wall_s": round(time.perf_counter() - t0, 1), "machine": machine(), "runs": records,
    }))
    return 0


if __name__ == "__main__":
    sys.exit(main())
