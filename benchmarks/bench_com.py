"""COM error of the learned predictor against the geometric one (table-completed centroid).

    PYTHONPATH=src python benchmarks/bench_com.py [--cache DIR] [--shared DIR]

Three sets, each split into uniform-density and non-uniform objects:
- held-out: procedural objects training never saw (families `HELD_OUT_FAMILIES`, and
  training's families at the sizes `HELD_OUT_SIZE`), 600 views, seed 0;
- benchmark: the 12 scenes in benchmarks/scenes, each seen by the head camera as the
  planner sees it (`analysis.head_camera_pose`), with `--views` noise seeds;
- shared: the 4 sample scenes (`--shared`, default: the `shared/scenes` beside the checkout).

The error is the 3D distance (m) from the predicted to the true centre of mass; also
reported: the horizontal part, which is what a holding torque depends on, and the
vertical part. On the procedural sets a third predictor, "ideal", answers the
geometric median of the COMs the view's exact shape has under other draws of its
hidden materials (`dataset.geometric_median`): it knows the shape and the generator's
material odds perfectly, so its error is the part no predictor that sees only the
shape can remove. Writes benchmarks/results/com_bench.json and prints a summary; the
last line is JSON.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from regrasp.analysis import head_camera_pose  # noqa: E402
from regrasp.learning.dataset import geometric_median, make_dataset  # noqa: E402
from regrasp.learning.network import ComNetwork  # noqa: E402
from regrasp.learning.predictor import LearnedComPredictor  # noqa: E402
from regrasp.perception import TableCompletionComPredictor, table_plane_from_spec, true_center_of_mass  # noqa: E402
from regrasp.scene import Scene  # noqa: E402
from regrasp.perception.camera import simulate_depth_camera  # noqa: E402
from regrasp.specs import Box, Cylinder, ObjectSpec, Sphere  # noqa: E402


def _volume(shape: object) -> float:
    if isinstance(shape, Box):
        return float(np.prod(shape.size))
    if isinstance(shape, Cylinder):
        return math.pi * shape.radius**2 * shape.length
    if isinstance(shape, Sphere):
        return 4.0 / 3.0 * math.pi * shape.radius**3
    raise TypeError(type(shape).__name__)


def is_uniform(obj: ObjectSpec) -> bool:
    """Every part of one density (to 2 %), as `regrasp.learning.objects` counts it."""
    rho = np.array([p.mass / _volume(p.shape) for p in obj.parts])
    return bool(rho.max() <= 1.02 * rho.min())


def _stats(err: np.ndarray) -> dict[str, float | int]:
    if len(err) == 0:
        return {"n": 0}
    return {"n": int(len(err)), "median_m": round(float(np.median(err)), 5),
            "p90_m": round(float(np.quantile(err, 0.9)), 5), "max_m": round(float(err.max()), 5)}


def _names(rows: list[dict]) -> tuple[str, ...]:
    return ("geometric", "learned", "ideal") if rows and "ideal_err_m" in rows[0] else ("geometric", "learned")


def _summary(rows: list[dict]) -> dict:
    out: dict[str, dict] = {}
    for group, keep in (("uniform", True), ("non_uniform", False)):
        sel = [r for r in rows if r["uniform"] == keep]
        out[group] = {name: _stats(np.array([r[f"{name}_err_m"] for r in sel])) for name in _names(sel)}
        for name in _names(sel):
            out[group][f"{name}_horizontal"] = _stats(np.array([r[f"{name}_err_xy_m"] for r in sel]))
            out[group][f"{name}_vertical"] = _stats(np.array([r[f"{name}_err_z_m"] for r in sel]))
        if sel:
            diff = np.array([r["learned_err_m"] - r["geometric_err_m"] for r in sel])
            out[group]["learned_minus_geometric_max_m"] = round(float(diff.max()), 5)
            out[group]["learned_minus_geometric_median_m"] = round(float(np.median(diff)), 5)
            err_xy = np.array([r["learned_err_xy_m"] for r in sel])
            sigma = np.array([r["learned_sigma_xy_m"] for r in sel])
            out[group]["learned_xy_within_1_2_sigma"] = [round(float(np.mean(err_xy <= k * sigma)), 3) for k in (1, 2)]
    return out


def _errors(name: str, error: np.ndarray) -> dict[str, float]:
    """The 3D, horizontal and vertical size of an error (3,) (m; z is the table normal)."""
    return {f"{name}_err_m": float(np.linalg.norm(error)), f"{name}_err_xy_m": float(np.linalg.norm(error[:2])),
            f"{name}_err_z_m": float(abs(error[2]))}


def procedural_rows(cache: Path | None, split: str, count: int, net: ComNetwork) -> list[dict]:
    """Rows for `count` views of a dataset split (from the training cache when it has them)."""
    path = None if cache is None else cache / f"{split}.npz"
    if path is not None and path.exists():
        with np.load(path, allow_pickle=False) as d:
            points, labels, draws, families, uniform = (d["points"][:count], d["labels_m"][:count],
                                                        d["label_draws_m"][:count], d["families"][:count],
                                                        d["uniform"][:count])
    else:
        ds = make_dataset(0, split, count)
        points, labels, draws, families, uniform = ds.points, ds.labels_m, ds.label_draws_m, ds.families, ds.uniform
    ideal = geometric_median(draws)
    rows = []
    for pts, label, best, family, uni in zip(points, labels, ideal, families, uniform, strict=True):
        offset_dm, var_dm2 = net.predict_symmetric(pts)
        learned = offset_dm / 10.0
        rows.append({"family": str(family), "uniform": bool(uni), **_errors("geometric", -label),
                     **_errors("learned", learned - label), **_errors("ideal", best - label),
                     "learned_sigma_xy_m": float(np.sqrt(var_dm2[:2].max()) / 10.0)})
    return rows


def _table_axes(error: np.ndarray, up: np.ndarray) -> np.ndarray:
    """A world error (3,) as (two horizontal components, the component along the table normal `up`)."""
    up = np.asarray(up, dtype=float) / np.linalg.norm(up)
    vertical = float(error @ up)
    horizontal = error - vertical * up
    return np.array([float(np.linalg.norm(horizontal)), 0.0, vertical])


def scene_rows(paths: list[Path], views: int, learned: LearnedComPredictor) -> list[dict]:
    geometric = TableCompletionComPredictor()
    rows = []
    for path in paths:
        scene = Scene.load(path)
        obj = scene.object
        start = obj.start
        truth = start[:3, :3] @ true_center_of_mass(obj) + start[:3, 3]
        camera = head_camera_pose(scene, start[:3, 3])
        plane = table_plane_from_spec(scene.table)
        for seed in range(views):
            obs = simulate_depth_camera(scene.spec, camera, np.random.default_rng(seed))
            g = geometric(obs.object_cloud, plane)
            est = learned.estimate(obs.object_cloud, plane)
            up = plane.normal
            rows.append({"scene": path.stem, "seed": seed, "uniform": is_uniform(obj),
                         **_errors("geometric", _table_axes(g - truth, up)),
                         **_errors("learned", _table_axes(est.com_world - truth, up)),
                         "learned_sigma_xy_m": est.horizontal_sigma_m})
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cache", type=Path, default=Path("/tmp/regrasp-com-data2"),
                        help="training data cache (benchmarks/train_com.py data); regenerated when absent")
    parser.add_argument("--held-out", type=int, default=600)
    parser.add_argument("--views", type=int, default=3, help="noise seeds per scene")
    default_shared = ROOT / "tests" / "data" / "scenes"  # the repository's copy of the shared scenes
    parser.add_argument("--shared", type=Path, default=default_shared, help="folder of the shared sample scenes")
    args = parser.parse_args()

    learned = LearnedComPredictor()
    sets = {"held_out": procedural_rows(args.cache, "held-out", args.held_out, learned.network),
            "val_in_distribution": procedural_rows(args.cache, "val", 400, learned.network),
            "benchmark": scene_rows(sorted((ROOT / "benchmarks/scenes").glob("*.json")), args.views, learned)}
    if args.shared is not None:
        sets["shared"] = scene_rows(sorted(args.shared.glob("*.json")), args.views, learned)
    summary = {name: _summary(rows) for name, rows in sets.items()}
    per_family: dict[str, dict] = {}
    for fam in sorted({r["family"] for r in sets["held_out"]}):
        for group, keep in (("uniform", True), ("non_uniform", False)):
            sel = [r for r in sets["held_out"] if r["family"] == fam and r["uniform"] == keep]
            if sel:
                per_family[f"{fam}/{group}"] = {n: _stats(np.array([r[f"{n}_err_m"] for r in sel]))
                                                for n in _names(sel)}
    per_scene: dict[str, dict] = {}
    for name in ("benchmark", "shared"):
        for r in sets.get(name, []):
            s = per_scene.setdefault(r["scene"], {"uniform": r["uniform"], "geometric_err_m": [], "learned_err_m": [],
                                                  "learned_sigma_xy_m": []})
            for k in ("geometric_err_m", "learned_err_m", "learned_sigma_xy_m"):
                s[k].append(round(r[k], 5))
    out = ROOT / "benchmarks/results/com_bench.json"
    out.write_text(json.dumps({"summary": summary, "held_out_per_family": per_family, "per_scene": per_scene},
                              indent=1) + "\n")
    for name, s in per_scene.items():
        print(f"{name:24s} uniform={s['uniform']!s:5s} geometric {max(s['geometric_err_m']) * 100:5.2f} cm   "
              f"learned {max(s['learned_err_m']) * 100:5.2f} cm   sigma_xy {max(s['learned_sigma_xy_m']) * 100:4.2f} cm")
    for fam, s in per_family.items():
        print(f"held-out {fam:24s} n={s['learned']['n']:3d} geometric median {s['geometric']['median_m'] * 100:5.2f} cm"
              f"  learned median {s['learned']['median_m'] * 100:5.2f} max {s['learned']['max_m'] * 100:5.2f} cm"
              f"  ideal median {s['ideal']['median_m'] * 100:5.2f} max {s['ideal']['max_m'] * 100:5.2f} cm")
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
