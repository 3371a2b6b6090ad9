"""Training of the COM network with PyTorch (the optional `regrasp[train]` extra).

Nothing at run time imports this module: inference is `regrasp.learning.network`, in
numpy, from the weights this writes. The PyTorch model mirrors that architecture
exactly (`ComNetTorch`); `export_weights` writes float64 copies of its parameters.

Target: not the one rendered object's COM but the geometric median of the COMs its
visible shape has under `dataset.HIDDEN_DRAWS` draws of hidden materials and contents
(`dataset.geometric_median`): the answer with the least expected distance for that
view. A box that is uniform more often than not then has a zero target, so uniform
objects keep the centroid; a hammer's target sits toward its usually-steel head.

Loss: the smoothed Euclidean distance of the offset to that target (decimetres; a
median, not a mean, of what similar views need), plus the Gaussian negative
log-likelihood of the hidden draws around the detached offset under the predicted
log-variance, so the variance head learns how far the truth may sit from the answer
(the draws' spread, plus the network's own error) without pulling the offset. Each
batch is augmented with random flips of canonical (x, y), the symmetry the predictor
averages over at inference.
"""

from __future__ import annotations

import logging
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from .dataset import geometric_median
from .features import CELL_M, INPUT_SCALE, N_POINTS

log = logging.getLogger(__name__)

__all__ = ["ComNetTorch", "TrainSettings", "export_weights", "train_and_export"]


@dataclass(frozen=True, kw_only=True)
class TrainSettings:
    """Optimiser settings: Adam with a cosine-decayed learning rate."""

    seed: int = 0
    epochs: int = 30
    batch_size: int = 64
    learning_rate: float = 3e-3
    weight_decay: float = 1e-5
    point_widths: tuple[int, ...] = (32, 64, 128)
    head_widths: tuple[int, ...] = (64, 32)
    point_stride: int = 2
    """The network reads every `point_stride`-th of the N_POINTS canonical points (2 CPU cores)."""
    nll_weight: float = 0.05
    smooth_dm: float = 0.01
    """Smoothing (decimetres, 1 mm) of the distance loss near zero."""
    jitter_dm: float = 0.005
    """Gaussian jitter (decimetres, i.e. 0.5 mm) added to the input points in training."""
    threads: int = 2


class ComNetTorch(nn.Module):
    """The PointNet of `regrasp.learning.network`, in PyTorch."""

    def __init__(self, point_widths: tuple[int, ...], head_widths: tuple[int, ...]) -> None:
        super().__init__()
        dims = (3, *point_widths)
        self.point = nn.ModuleList(nn.Linear(a, b) for a, b in zip(dims[:-1], dims[1:], strict=True))
        hdims = (point_widths[-1], *head_widths, 6)
        self.head = nn.ModuleList(nn.Linear(a, b) for a, b in zip(hdims[:-1], hdims[1:], strict=True))

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        for layer in self.point:
            x = torch.relu(layer(x))
        x = x.max(dim=1).values
        for i, layer in enumerate(self.head):
            x = layer(x)
            if i + 1 < len(self.head):
                x = torch.relu(x)
        return x[:, :3], x[:, 3:]


_SIGNS = torch.tensor([[1.0, 1.0, 1.0], [-1.0, 1.0, 1.0], [1.0, -1.0, 1.0], [-1.0, -1.0, 1.0]])


def _symmetric_offsets(model: ComNetTorch, points: torch.Tensor) -> torch.Tensor:
    """Offsets (B,3) averaged over the four flips, as the numpy predictor computes them."""
    outs = [model(points * s)[0] * s for s in _SIGNS]
    return torch.stack(outs).mean(dim=0)


def _load(cache: Path, split: str) -> dict[str, np.ndarray]:
    with np.load(cache / f"{split}.npz", allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


def export_weights(model: ComNetTorch, path: Path, meta: dict[str, object]) -> None:
    """Write the model's parameters as float64 arrays (W as (in, out)) plus `meta`."""
    arrays: dict[str, np.ndarray] = {}
    for prefix, layers in (("point", model.point), ("head", model.head)):
        for i, layer in enumerate(layers):
            arrays[f"{prefix}{i}_w"] = layer.weight.detach().double().numpy().T.copy()
            arrays[f"{prefix}{i}_b"] = layer.bias.detach().double().numpy().copy()
    for key, value in meta.items():
        arrays[f"meta_{key}"] = np.asarray(value)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, **arrays)


def train_and_export(cache: Path, weights_path: Path, settings: TrainSettings = TrainSettings()) -> dict:
    """Train on `cache`/train.npz, select on val.npz, write the best epoch's weights; the log."""
    torch.manual_seed(settings.seed)
    torch.set_num_threads(settings.threads)
    rng = np.random.default_rng(settings.seed)
    train, val = _load(cache, "train"), _load(cache, "val")
    stride = settings.point_stride
    x_train = torch.tensor(train["points"][:, ::stride], dtype=torch.float32)
    y_train = torch.tensor(geometric_median(train["label_draws_m"]) * INPUT_SCALE, dtype=torch.float32)
    draws_train = torch.tensor(train["label_draws_m"] * INPUT_SCALE, dtype=torch.float32)
    x_val = torch.tensor(val["points"][:, ::stride], dtype=torch.float32)
    y_val_m = val["labels_m"]
    model = ComNetTorch(settings.point_widths, settings.head_widths)
    opt = torch.optim.Adam(model.parameters(), lr=settings.learning_rate, weight_decay=settings.weight_decay)
    steps_per_epoch = int(np.ceil(len(x_train) / settings.batch_size))
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=settings.epochs * steps_per_epoch)
    history: list[dict[str, float]] = []
    best: tuple[float, int, dict[str, torch.Tensor]] | None = None
    t0 = time.perf_counter()
    for epoch in range(settings.epochs):
        model.train()
        order = rng.permutation(len(x_train))
        total = 0.0
        for start in range(0, len(order), settings.batch_size):
            idx = torch.as_tensor(order[start:start + settings.batch_size])
            flips = torch.as_tensor(rng.choice([-1.0, 1.0], size=(len(idx), 1, 2)), dtype=torch.float32)
            signs = torch.cat([flips, torch.ones(len(idx), 1, 1)], dim=2)
            x = x_train[idx] * signs
            x = x + settings.jitter_dm * torch.randn_like(x)
            y = y_train[idx] * signs[:, 0, :]
            draws = draws_train[idx] * signs
            mean, log_var = model(x)
            dist = torch.sqrt(((mean - y) ** 2).sum(dim=1) + settings.smooth_dm**2).mean()
            err2 = ((mean.detach()[:, None, :] - draws) ** 2).mean(dim=1)
            nll = 0.5 * (log_var + err2 * torch.exp(-log_var)).sum(dim=1).mean()
            loss = dist + settings.nll_weight * nll
            mse = ((mean.detach() - y) ** 2).sum(dim=1).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            total += float(mse.detach()) * len(idx)
        model.eval()
        with torch.no_grad():
            pred = _symmetric_offsets(model, x_val).double().numpy() / INPUT_SCALE
        err = np.linalg.norm(pred - y_val_m, axis=1)
        row = {"epoch": epoch, "train_mse_dm2": total / len(x_train), "val_median_m": float(np.median(err)),
               "val_p90_m": float(np.quantile(err, 0.9)), "val_max_m": float(err.max()),
               "seconds": round(time.perf_counter() - t0, 1)}
        history.append(row)
        log.info("epoch %d: %s", epoch, row)
        if best is None or row["val_median_m"] + row["val_p90_m"] < best[0]:
            best = (row["val_median_m"] + row["val_p90_m"], epoch,
                    {k: v.detach().clone() for k, v in model.state_dict().items()})
    assert best is not None
    model.load_state_dict(best[2])
    params = sum(p.numel() for p in model.parameters())
    meta = {"n_points": N_POINTS, "point_stride": stride, "cell_m": CELL_M, "input_scale": INPUT_SCALE, "epoch": best[1],
            "torch_version": torch.__version__}
    export_weights(model, weights_path, meta)
    return {"settings": asdict(settings), "history": history, "best_epoch": best[1],
            "best_val_median_m": history[best[1]]["val_median_m"], "params": int(params),
            "seconds": round(time.perf_counter() - t0, 1), "weights": weights_path.name}
