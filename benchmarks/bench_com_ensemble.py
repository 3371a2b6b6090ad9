"""#16 step 4: does an ensemble of two training seeds narrow the learned-vs-ideal COM gap? (measured: hardly)

    PYTHONPATH=src python benchmarks/train_com.py train --seed 1 --weights /tmp/com_net_s1.npz --log LOG
    PYTHONPATH=src python benchmarks/bench_com_ensemble.py /tmp/com_net_s1.npz > benchmarks/results/learnedcom3_ensemble.json

On the held-out views of the training cache (`--cache`, from `train_com.py data`) and the
16 benchmark and shared scenes × 3 camera-noise seeds: the 3D COM error (cm: median, p90,
max) of the shipped network (s0), the second seed's (s1) and their mean (ens; variance:
the mean variance plus the spread of the two answers), and on held-out views the share of
horizontal errors within 2 and 3 σ.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from regrasp.analysis import head_camera_pose
from regrasp.learning.features import INPUT_SCALE
from regrasp.learning.predictor import LearnedComPredictor
from regrasp.perception import simulate_depth_camera, table_plane_from_spec, true_center_of_mass
from regrasp.scene import Scene

ROOT = Path(__file__).resolve().parents[1]


def _stats(err: np.ndarray) -> list[float]:
    return [round(100 * float(v), 2) for v in (np.median(err), np.quantile(err, 0.9), err.max())]


def held_out(nets: dict[str, LearnedComPredictor], cache: Path, count: int) -> dict:
    with np.load(cache / "held-out.npz") as d:
        pts, labels, uniform = d["points"][:count], d["labels_m"][:count], d["uniform"][:count]
    pred = {k: [p.network.predict_symmetric(x) for x in pts] for k, p in nets.items()}
    answers = {k: (np.array([a[0] for a in v]) / INPUT_SCALE, np.array([a[1] for a in v]) / INPUT_SCALE**2)
               for k, v in pred.items()}
    (o0, v0), (o1, v1) = answers["s0"], answers["s1"]
    answers["ens"] = ((o0 + o1) / 2, (v0 + v1) / 2 + ((o0 - o1) / 2) ** 2)
    out = {}
    for name, (off, var) in answers.items():
        err = np.linalg.norm(off - labels, axis=1)
        exy = np.linalg.norm((off - labels)[:, :2], axis=1)
        sigma = np.sqrt(var[:, :2].max(axis=1))
        for group, sel in (("non_uniform", ~uniform), ("uniform", uniform)):
            out[f"held_out/{group}/{name}"] = {
                "median/p90/max cm": _stats(err[sel]),
                "xy within 2/3 sigma": [round(float(np.mean(exy[sel] <= k * sigma[sel])), 3) for k in (2, 3)]}
    return out


def scenes(nets: dict[str, LearnedComPredictor], views: int) -> dict:
    paths = sorted((ROOT / "benchmarks/scenes").glob("*.json")) + sorted((ROOT / "tests/data/scenes").glob("*.json"))
    rows: dict[str, list[tuple[str, float]]] = {"s0": [], "s1": [], "ens": []}
    for path in paths:
        scene = Scene.load(path)
        start = scene.object.start
        truth = start[:3, :3] @ true_center_of_mass(scene.object) + start[:3, 3]
        camera = head_camera_pose(scene, start[:3, 3])
        plane = table_plane_from_spec(scene.table)
        for seed in range(views):
            cloud = simulate_depth_camera(scene.spec, camera, np.random.default_rng(seed)).object_cloud
            com = {k: p.estimate(cloud, plane).com_world for k, p in nets.items()}
            com["ens"] = (com["s0"] + com["s1"]) / 2
            for k in rows:
                rows[k].append((path.stem, float(np.linalg.norm(com[k] - truth))))
    out = {}
    for k, r in rows.items():
        names = dict.fromkeys(n for n, _ in r)
        out[f"scenes/{k}"] = {"median/p90/max cm": _stats(np.array([e for _, e in r])),
                              "per scene max cm": {s: round(100 * max(e for n, e in r if n == s), 2) for s in names}}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("weights", type=Path, help="the second seed's .npz (train_com.py train --seed 1)")
    parser.add_argument("--cache", type=Path, default=Path("/tmp/regrasp-com-data2"))
    parser.add_argument("--held-out", type=int, default=600)
    parser.add_argument("--views", type=int, default=3)
    args = parser.parse_args()
    nets = {"s0": LearnedComPredictor(), "s1": LearnedComPredictor(args.weights)}
    print(json.dumps({**held_out(nets, args.cache, args.held_out), **scenes(nets, args.views)}, indent=1))


if __name__ == "__main__":
    main()
