"""The closed loop's centre of mass: one estimate per look, fused over the run's looks.

The object is rigid, so its centre of mass in the object frame is the same at every look.
A predictor whose error is drawn independently on each call (`independent_errors = True`,
with its per-axis `sigma_m`: the oracle's 5 mm Gaussian) gives a fresh error at every
look; planning each look from its own draw lets one unlucky draw (3σ, 1.5 cm on
rearrange-hammer-far seed 2) overturn a plan the last look had made, and re-plan the run
into `no_plan`. `ComBelief` keeps the mean of the looks' estimates in the object frame
(registered with the pose each look found), so a later look has less noise, σ/√n, not
fresh noise.

A predictor whose error repeats from look to look (the geometric one answers the same view
the same way; the learned one errs alike on similar views) is not fused: averaging its
answers would claim a certainty it does not have. The loop uses it as it always has.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import InvalidArgumentError
from .geometry import Transform, finite_array
from .perception.clouds import Plane, PointCloud

__all__ = ["BelievedComPredictor", "ComBelief", "fuses_across_looks"]


def fuses_across_looks(com_predictor: object) -> bool:
    """Whether a predictor's error is independent between calls (its class says
    `independent_errors = True` and gives its per-axis `sigma_m`), so that averaging the
    answers of several looks reduces it."""
    return bool(getattr(com_predictor, "independent_errors", False)) and hasattr(com_predictor, "sigma_m")


class ComBelief:
    """The mean (object frame, m) of the looks' COM estimates, and its per-axis σ.

    Each estimate is one independent draw of error `sigma_m` per axis, so the mean of n
    has σ/√n."""

    def __init__(self, sigma_m: float) -> None:
        if isinstance(sigma_m, bool) or not isinstance(sigma_m, (int, float)) or not (
                math.isfinite(sigma_m) and sigma_m >= 0):
            raise InvalidArgumentError("sigma_m", "must be a finite length >= 0 m", value=sigma_m)
        self.per_look_sigma_m = float(sigma_m)
        self._sum = np.zeros(3)
        self.looks = 0

    def add(self, com_object: np.ndarray) -> None:
        """One look's estimate, in the object frame (m)."""
        self._sum += finite_array(com_object, "com_object", (3,))
        self.looks += 1

    @property
    def estimate(self) -> np.ndarray:
        """(3,) the fused COM in the object frame (m)."""
        if self.looks == 0:
            raise InvalidArgumentError("looks", "the belief has no estimate before its first look", value=0)
        return self._sum / self.looks

    @property
    def sigma_m(self) -> float:
        """The fused estimate's per-axis standard deviation (m)."""
        return self.per_look_sigma_m / math.sqrt(max(1, self.looks))


class BelievedComPredictor:
    """A `ComPredictor` that answers a fixed object-frame COM wherever the cloud's object
    is (`object_pose`): what the planner gets for a look whose estimate was fused.

    `sigma_m` is that estimate's per-axis σ; it is not reported as `last_estimate`, so the
    planner's margins and quality test stay the point estimate's, as they were for the
    unfused predictor (the loop's check of a plan in hand uses it; see execution.py)."""

    def __init__(self, com_object: np.ndarray, sigma_m: float) -> None:
        self.com_object = finite_array(com_object, "com_object", (3,))
        if not (math.isfinite(sigma_m) and sigma_m >= 0):
            raise InvalidArgumentError("sigma_m", "must be a finite length >= 0 m", value=sigma_m)
        self.sigma_m = float(sigma_m)

    def __call__(self, object_cloud: PointCloud, table_plane: Plane) -> np.ndarray:
        pose: Transform | None = object_cloud.object_pose
        if pose is None:
            raise InvalidArgumentError("object_cloud.object_pose", "a believed COM is in the object frame: the "
                                       "cloud must say where the object was", value=None)
        return pose[:3, :3] @ self.com_object + pose[:3, 3]
