"""Perception and grasp-analysis timings on the sample scenes.

For each scene in the sample-scene folder: the time to simulate the head camera's
depth image, to predict grasps (`AntipodalGraspPredictor`), to predict the COM
(`TableCompletionComPredictor`), to rank the grasps by torque and to sample placements
(median of `--repeats` runs after one warm-up), with the COM error and grasp counts.
The grasp analysis (grasps + COM + ranking) of a scene must take under `--budget-s`;
the exit status is 1 when one does not. The last line printed is one JSON object.

    PYTHONPATH=src python benchmarks/bench_perception.py [--scenes DIR] [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from _provenance import SAMPLES  # benchmarks/ is on sys.path when run as a script
from regrasp.grasps import rank_grasps
from regrasp.io import load_scene
from regrasp.perception import (AntipodalGraspPredictor, AntipodalSettings, TableCompletionComPredictor,
                                table_plane_from_spec, true_center_of_mass, world_to_object)
from regrasp.placements import footprint_from_cloud, sample_placements
from regrasp.perception.camera import DepthCamera, default_camera_pose, render, scene_mesh


def _timed(fn, repeats: int):
    fn()  # warm-up: imports, caches
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, statistics.median(times)


def bench_scene(path: Path, repeats: int, seed: int) -> dict:
    scene = load_scene(path)
    start = scene.object.start
    camera = DepthCamera()
    camera_pose = default_camera_pose(start[:3, 3])
    plane = table_plane_from_spec(scene.table)
    predictor = AntipodalGraspPredictor(settings=AntipodalSettings(friction=scene.object.friction), seed=seed)
    com_predictor = TableCompletionComPredictor()

    obs, t_sense = _timed(lambda: render(scene_mesh(scene), camera_pose, np.random.default_rng(seed),
                                         camera=camera), repeats)
    grasps, t_grasp = _timed(lambda: predictor(obs.scene_cloud, obs.object_cloud), repeats)
    com_world, t_com = _timed(lambda: com_predictor(obs.object_cloud, plane), repeats)
    com = world_to_object(com_world, start)
    ranked, t_rank = _timed(lambda: rank_grasps(grasps, com, scene.object.mass, scene.gripper.max_holding_torque),
                            repeats)
    footprint = footprint_from_cloud(obs.object_cloud, plane)
    placements, t_place = _timed(lambda: sample_placements(scene, footprint, np.random.default_rng(seed)), repeats)
    true_com = true_center_of_mass(scene.object)
    return {
        "scene": scene.name,
        "object_points": len(obs.object_cloud),
        "scene_points": len(obs.scene_cloud),
        "grasps": len(grasps),
        "high_quality": ranked.n_high_quality,
        "com_error_mm": round(float(np.linalg.norm(com - true_com)) * 1000, 2),
        "placements": len(placements),
        "sensing_s": round(t_sense, 4),
        "grasps_s": round(t_grasp, 4),
        "com_s": round(t_com, 4),
        "rank_s": round(t_rank, 5),
        "placements_s": round(t_place, 4),
        "analysis_s": round(t_grasp + t_com + t_rank, 4),
    }


def main(argv: list[str] | None = None) -> int:
    default_dir = SAMPLES / "scenes"
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=Path, default=default_dir, help=f"folder of regrasp.scene/1 files (default: {default_dir})")
    parser.add_argument("--repeats", type=int, default=5, help="timed runs per step (median reported)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the camera noise and the samplers")
    parser.add_argument("--budget-s", type=float, default=1.0, help="most time (s) one scene's grasp analysis may take")
    args = parser.parse_args(argv)

    paths = sorted(args.scenes.glob("*.json"))
    if not paths:
        print(f"no scenes in {args.scenes}", file=sys.stderr)
        return 2
    rows = [bench_scene(p, args.repeats, args.seed) for p in paths]
    cols = ["scene", "grasps", "high_quality", "com_error_mm", "sensing_s", "grasps_s", "com_s", "analysis_s"]
    print("  ".join(f"{c:>22}" if i == 0 else f"{c:>12}" for i, c in enumerate(cols)))
    for r in rows:
        print("  ".join(f"{r[c]!s:>22}" if i == 0 else f"{r[c]!s:>12}" for i, c in enumerate(cols)))
    worst = max(r["analysis_s"] for r in rows)
    ok = worst < args.budget_s
    print(json.dumps({"benchmark": "perception", "repeats": args.repeats, "budget_s": args.budget_s,
                      "max_analysis_s": worst, "within_budget": ok, "scenes": rows}))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
