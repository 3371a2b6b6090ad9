"""Save a tree's perception outputs on the benchmark scenes, or compare two saved sets bit for bit.

    PYTHONPATH=src python benchmarks/perception_outputs.py save OUT_DIR [--scenes benchmarks/scenes]
    python benchmarks/perception_outputs.py compare DIR_A DIR_B

`save` runs `analyze` (oracle COM, the planner's perception stream for seed 0) on every scene
and keeps the grasps (poses, widths, scores), the quality flags, the contact torques and the
object model's mesh, printing each scene's perception steps (s). `compare` says per scene
which of them differ at all, and the largest difference. Run `save` with another tree on
PYTHONPATH to compare code versions (a speed change should leave them as they were).
"""

from __future__ import annotations

import argparse
import glob
import os
import sys
import time

import numpy as np


def save(out_dir: str, scenes: str) -> None:
    from regrasp.analysis import AnalysisSettings, analyze
    from regrasp.io import load_scene
    from regrasp.scene import Scene

    os.makedirs(out_dir, exist_ok=True)
    for path in sorted(glob.glob(os.path.join(scenes, "*.json"))):
        scene = Scene.from_spec(load_scene(path))
        rng = np.random.default_rng(np.random.SeedSequence(0).spawn(2)[0])
        t = time.perf_counter()
        a = analyze(scene, rng, settings=AnalysisSettings(com="oracle"))
        wall = time.perf_counter() - t
        name = os.path.basename(path)[:-5]
        np.savez(os.path.join(out_dir, f"{name}.npz"), poses=a.grasps.poses, widths=a.grasps.widths,
                 scores=a.grasps.scores, high=a.high_quality,
                 contact=a.contact_torques if a.contact_torques is not None else np.zeros(0),
                 verts=a.object_model.mesh.vertices, faces=a.object_model.mesh.faces)
        steps = " ".join(f"{k[:-2]} {v:.2f}" for k, v in a.timings_s.items())
        print(f"{name:22s} {wall:6.2f} s {steps} grasps {len(a.grasps.poses)} high {int(a.high_quality.sum())}",
              flush=True)


def compare(a_dir: str, b_dir: str) -> int:
    worst = 0
    for f in sorted(glob.glob(os.path.join(a_dir, "*.npz"))):
        x, y = np.load(f), np.load(os.path.join(b_dir, os.path.basename(f)))
        notes = []
        for k in x.files:
            if x[k].shape != y[k].shape:
                notes.append(f"{k} shape {x[k].shape} vs {y[k].shape}")
                worst = 1
            elif not np.array_equal(x[k], y[k], equal_nan=True):
                d = np.nanmax(np.abs(x[k].astype(float) - y[k].astype(float)))
                notes.append(f"{k} differs by up to {d:.2g}")
        print(f"{os.path.basename(f)[:-4]:22s} grasps {len(x['poses'])}/{len(y['poses'])} high "
              f"{int(x['high'].sum())}/{int(y['high'].sum())}: " + ("; ".join(notes) or "bit-identical"))
    return worst


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("save")
    s.add_argument("out_dir")
    s.add_argument("--scenes", default=os.path.join(os.path.dirname(__file__), "scenes"))
    c = sub.add_parser("compare")
    c.add_argument("a_dir")
    c.add_argument("b_dir")
    args = ap.parse_args(argv)
    if args.cmd == "save":
        save(args.out_dir, args.scenes)
        return 0
    return compare(args.a_dir, args.b_dir)


if __name__ == "__main__":
    sys.exit(main())
