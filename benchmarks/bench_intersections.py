"""Intersection sampling on the sample scenes: time, pairs and where the time goes.

For each scene: the real perception (simulated head camera, antipodal grasps predicted on
the object's cloud, the true COM), `--placements` sampled placements besides the start
and goal, then `sample_intersections` with `--max-grasps` grasps (and their flips). It
prints one line per scene and, last, one JSON object with the numbers.

    PYTHONPATH=src python benchmarks/bench_intersections.py [--scenes DIR] [--max-grasps 48]
        [--placements 64] [--seed 0]
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path

import numpy as np

from _provenance import SAMPLES  # benchmarks/ is on sys.path when run as a script

from regrasp.foliation.intersections import IntersectionSettings, sample_intersections
from regrasp.grasps import holding_torques, is_high_quality
from regrasp.io import load_scene
from regrasp.perception import AntipodalGraspPredictor, AntipodalSettings, estimate_table_plane, true_center_of_mass
from regrasp.placements import PlacementSettings, footprint_from_cloud, sample_placements
from regrasp.scene import Scene
from regrasp.perception.camera import default_camera_pose, simulate_depth_camera


class _Timings(logging.Handler):
    """Keeps the timing breakdown `sample_intersections` logs with its summary."""

    def __init__(self) -> None:
        super().__init__(logging.INFO)
        self.last: dict = {}

    def emit(self, record: logging.LogRecord) -> None:
        timings = getattr(record, "intersection_timings", None)
        if timings is not None:
            self.last = dict(timings)


def run_scene(path: Path, args: argparse.Namespace, timings: _Timings) -> dict:
    spec = load_scene(path)
    scene = Scene.from_spec(spec)
    start = spec.object.start
    obs = simulate_depth_camera(spec, default_camera_pose(start[:3, 3]), np.random.default_rng(args.seed))
    plane = estimate_table_plane(obs.scene_cloud, obs.object_cloud)
    grasps = AntipodalGraspPredictor(settings=AntipodalSettings(friction=spec.object.friction), table_plane=plane)(
        obs.object_cloud, obs.object_cloud)
    com = true_center_of_mass(spec.object)
    torques = holding_torques(grasps.poses, com, spec.object.mass)
    high = is_high_quality(torques, spec.gripper.max_holding_torque)
    placements = sample_placements(spec, footprint_from_cloud(obs.object_cloud, plane),
                                   np.random.default_rng(args.seed),
                                   settings=PlacementSettings(n_placements=args.placements), com_object=com)
    t0 = time.perf_counter()
    res = sample_intersections(scene, grasps.poses, high, torques, placements, rng=np.random.default_rng(args.seed),
                               settings=IntersectionSettings(max_grasps=args.max_grasps))
    wall = time.perf_counter() - t0
    at = {pid: [it for it in res.items if it.placement_id == pid] for pid in (res.start_placement, res.goal_placement)}
    return {
        "scene": spec.name, "wall_s": round(wall, 3), "grasps_in": len(grasps), "grasp_ids": len(res.grasps),
        "placements": len(res.placements), "pairs_total": len(res.grasps) * len(res.placements),
        "pairs_tried": res.stats.pairs_tried, "ik_attempts": res.stats.ik_attempts, "reachable": len(res.items),
        "liftable": sum(it.liftable for it in res.items),
        "start_reachable": len(at[res.start_placement]),
        "start_liftable": sum(it.liftable for it in at[res.start_placement]),
        "goal_liftable": sum(it.liftable for it in at[res.goal_placement]),
        "budget_exhausted": res.stats.budget_exhausted,
        **{k: (round(v, 3) if isinstance(v, float) else v) for k, v in timings.last.items()},
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=Path, default=SAMPLES / "scenes",
                        help=f"folder of regrasp.scene/1 files (default: {SAMPLES / 'scenes'})")
    parser.add_argument("--max-grasps", type=int, default=48)
    parser.add_argument("--placements", type=int, default=64)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    timings = _Timings()
    logging.getLogger("regrasp.foliation.intersections").addHandler(timings)
    logging.getLogger("regrasp.foliation.intersections").setLevel(logging.INFO)
    rows = []
    for path in sorted(args.scenes.glob("*.json")):
        row = run_scene(path, args, timings)
        rows.append(row)
        print(f"{row['scene']:22s} {row['wall_s']:6.2f} s  pairs {row['pairs_total']:5d}, after cheap tests "
              f"{row.get('pairs_after_cheap_tests', '?')}, to IK {row.get('pairs_to_ik', '?')}, reachable "
              f"{row['reachable']} ({row['liftable']} liftable); IK {row.get('ik_s', 0):.2f} s, approach "
              f"{row.get('approach_s', 0):.2f} s, lift {row.get('lift_s', 0):.2f} s")
    print(json.dumps({"max_grasps": args.max_grasps, "placements": args.placements, "scenes": rows}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
