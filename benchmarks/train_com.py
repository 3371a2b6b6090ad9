"""Train the learned centre-of-mass network and ship its weights (needs `regrasp[train]`).

    PYTHONPATH=src python benchmarks/train_com.py data      # render the datasets (cached)
    PYTHONPATH=src python benchmarks/train_com.py train     # train, write weights and log

`data` renders the seeded train / val / held-out views (`regrasp.learning.dataset`) with
two worker processes into `--cache` (not committed: it regenerates bit for bit from the
seed). `train` fits `regrasp.learning.train` on train, picks the epoch with the best
val error, writes the weights to `src/regrasp/data/com_net.npz` and the settings and
per-epoch log to `benchmarks/results/com_train_log.json`.
"""

from __future__ import annotations

import argparse
import json
import logging
import multiprocessing
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from regrasp.learning.dataset import make_dataset  # noqa: E402

SETTINGS = {"seed": 0, "train": 6000, "val": 400, "held-out": 600, "chunk": 100}


def _chunk(job: tuple[int, str, int, int]) -> tuple[str, int, dict[str, np.ndarray]]:
    seed, split, start, count = job
    ds = make_dataset(seed, split, count, start=start)
    return split, start, {"points": ds.points, "labels_m": ds.labels_m, "label_draws_m": ds.label_draws_m, "families": ds.families,
                          "uniform": ds.uniform}


def generate(cache: Path, workers: int) -> None:
    cache.mkdir(parents=True, exist_ok=True)
    jobs = [(SETTINGS["seed"], split, start, min(SETTINGS["chunk"], SETTINGS[split] - start))
            for split in ("train", "val", "held-out") for start in range(0, SETTINGS[split], SETTINGS["chunk"])]
    parts: dict[str, list[tuple[int, dict[str, np.ndarray]]]] = {}
    t0 = time.perf_counter()
    with multiprocessing.Pool(workers) as pool:
        for split, start, arrays in pool.imap_unordered(_chunk, jobs):
            parts.setdefault(split, []).append((start, arrays))
            print(f"{split} {start}: {time.perf_counter() - t0:.0f} s", flush=True)
    for split, chunks in parts.items():
        chunks.sort(key=lambda c: c[0])
        merged = {k: np.concatenate([c[1][k] for c in chunks]) for k in chunks[0][1]}
        np.savez_compressed(cache / f"{split}.npz", **merged)
    print(json.dumps({"generated": {s: int(SETTINGS[s]) for s in ("train", "val", "held-out")},
                      "seconds": round(time.perf_counter() - t0, 1)}))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("stage", choices=("data", "train"))
    parser.add_argument("--cache", type=Path, default=Path("/tmp/regrasp-com-data2"))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--epochs", type=int, default=None, help="default: TrainSettings().epochs")
    parser.add_argument("--seed", type=int, default=None, help="training seed (default: TrainSettings().seed)")
    parser.add_argument("--point-widths", type=str, default=None, help="e.g. 32,64,128 (default: TrainSettings)")
    parser.add_argument("--head-widths", type=str, default=None, help="e.g. 64,32 (default: TrainSettings)")
    parser.add_argument("--weights", type=Path, default=ROOT / "src/regrasp/data/com_net.npz")
    parser.add_argument("--log", type=Path, default=ROOT / "benchmarks/results/com_train_log.json")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s", stream=sys.stdout)
    if args.stage == "data":
        generate(args.cache, args.workers)
    else:
        from regrasp.learning.train import TrainSettings, train_and_export  # noqa: PLC0415 - needs torch

        chosen = {"epochs": args.epochs, "seed": args.seed,
                  "point_widths": None if args.point_widths is None else tuple(int(w) for w in args.point_widths.split(",")),
                  "head_widths": None if args.head_widths is None else tuple(int(w) for w in args.head_widths.split(","))}
        settings = TrainSettings(**{k: v for k, v in chosen.items() if v is not None})
        log = train_and_export(args.cache, args.weights, settings)
        log["data"] = SETTINGS
        args.log.write_text(json.dumps(log, indent=1) + "\n")
        print(json.dumps({k: log[k] for k in ("best_epoch", "best_val_median_m", "params", "seconds")}))


if __name__ == "__main__":
    main()
