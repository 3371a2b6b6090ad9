"""What the planner does with a COM predictor's reported uncertainty.

A predictor that knows how sure it is (`LearnedComPredictor`: `last_estimate.
horizontal_sigma_m`, σ, the standard deviation along the worst horizontal direction)
tells the planner two things the point estimate cannot:

- **The slide support margin.** A slide keeps the *predicted* centre of mass inside the
  table top inset by a margin, so that the true one stays over the table. Without σ the
  margin is the fixed `placements.SUPPORT_MARGIN_M` (9 cm: the geometric predictor's
  worst error on the sample scenes plus 1 cm). With σ it is `margin_k`·σ + `motion_m`,
  at most `margin_max_m`: a can the predictor is sure of may slide to within 2 cm of the
  edge, a hammer it is unsure of keeps 12 cm or more.
- **Robust grasp quality.** A grasp is high-quality only when its holding torque stays
  within the limit for every centre of mass in the horizontal disc of radius r =
  `quality_k`·σ about the prediction. Gravity's lever on a grasp with closing axis a is
  (a × ẑ)·(c − p), so moving c by δ in the table plane changes the torque by at most
  m·g·|δ|·|a_xy|: the worst case over the disc is τ + m·g·r·|a_xy| (exact, not a bound).
  An uncertain prediction therefore keeps the grasps nearest the likely COM. When so
  few grasps survive the full disc that the planner would have nothing to lift with,
  the disc shrinks until `min_high_quality` of the point estimate's high-quality grasps
  remain: those that tolerate the largest COM error (see `robust_radius`).

A predictor without σ (the geometric and oracle ones, or any callable of your own that
keeps no `last_estimate`) changes nothing: the margin is the configured one and the
quality test is the point estimate's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import InvalidArgumentError
from .grasps import GRAVITY_M_S2

__all__ = ["ComUncertaintySettings", "reported_sigma", "robust_high_quality", "robust_radius", "support_margin"]


@dataclass(frozen=True, kw_only=True)
class ComUncertaintySettings:
    """How a reported COM σ (m) sets the support margin and the quality test.

    use_sigma: False ignores any reported σ (the planner behaves as with a predictor
        that reports none).
    quality_k: radius of the COM disc the quality test covers, in σ (0: the point
        estimate's test). Default 2: on held-out procedural objects the learned
        predictor's horizontal error is within 2σ for 86 % of non-uniform and 98.5 %
        of uniform views.
    min_high_quality: the disc shrinks (never grows past `quality_k`·σ) so that at least
        this many of the point estimate's high-quality grasps stay high-quality. Default
        16: on rearrange-hammer-far (σ 3.8 cm, a 2 cm lever limit) the 4 most robust
        grasps are none of them reachable at the goal, 16 are.
    margin_k: the support margin's σ factor. Default 3: held-out horizontal errors are
        within 3σ for 94 % of non-uniform and 98.5 % of uniform views, and every sample
        and benchmark scene's within 3.3σ (the tissue box, a mirror twin); `motion_m`
        covers the rest.
    motion_m: added to `margin_k`·σ: the motion between two checked waypoints of a
        slide (the same 1 cm `SUPPORT_MARGIN_M` keeps).
    margin_max_m: the widest margin σ may ask for. 15 cm keeps slides possible on a
        0.8 m deep table (the sample scenes' starts lie 10-37 cm inside its edges).
    """

    use_sigma: bool = True
    quality_k: float = 2.0
    min_high_quality: int = 16
    margin_k: float = 3.0
    motion_m: float = 0.01
    margin_max_m: float = 0.15

    def __post_init__(self) -> None:
        if not isinstance(self.use_sigma, bool):
            raise InvalidArgumentError("use_sigma", "must be True or False", value=self.use_sigma)
        for name in ("quality_k", "margin_k", "motion_m", "margin_max_m"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value)
                                                                                     and value >= 0):
                raise InvalidArgumentError(name, "must be a finite number >= 0", value=value)
        if self.motion_m > self.margin_max_m:
            raise InvalidArgumentError("margin_max_m", f"must be at least motion_m ({self.motion_m:g} m)",
                                       value=self.margin_max_m)
        n = self.min_high_quality
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise InvalidArgumentError("min_high_quality", "must be an integer >= 1", value=n)


def reported_sigma(com_predictor: object) -> float | None:
    """The σ (m) a predictor reported for its last answer (`last_estimate.horizontal_sigma_m`),
    or None when it keeps no such estimate. A reported σ that is not a finite length >= 0
    is refused: the planner would size its margins from it."""
    estimate = getattr(com_predictor, "last_estimate", None)
    if estimate is None or not hasattr(estimate, "horizontal_sigma_m"):
        return None
    sigma = estimate.horizontal_sigma_m
    try:
        sigma = float(sigma)
    except (TypeError, ValueError):
        raise InvalidArgumentError("com_predictor.last_estimate.horizontal_sigma_m", "must be a length (m)",
                                   value=sigma) from None
    if not (math.isfinite(sigma) and sigma >= 0):
        raise InvalidArgumentError("com_predictor.last_estimate.horizontal_sigma_m", "must be a finite length >= 0 m",
                                   value=sigma)
    return sigma


def support_margin(sigma_m: float | None, fixed_margin_m: float, settings: ComUncertaintySettings) -> float:
    """The slide support margin (m): `fixed_margin_m` without σ, else margin_k·σ + motion_m
    (at most margin_max_m)."""
    if sigma_m is None or not settings.use_sigma:
        return float(fixed_margin_m)
    return float(min(settings.margin_k * sigma_m + settings.motion_m, settings.margin_max_m))


def lever_slack_m(grasp_poses: np.ndarray, torques_nm: np.ndarray, mass_kg: float, max_torque_nm: float,
                  gravity_m_s2: float = GRAVITY_M_S2) -> np.ndarray:
    """(K,) the largest horizontal COM shift (m) each grasp tolerates before its torque
    passes the limit: (limit − τ) / (m·g·|a_xy|); +inf when the closing axis is vertical
    (no horizontal shift adds a lever), negative when τ is over the limit already."""
    poses = np.asarray(grasp_poses, dtype=float).reshape(-1, 4, 4)
    axis_xy = np.linalg.norm(poses[:, :2, 1], axis=1)       # |a × ẑ| for the closing axis a
    headroom = max_torque_nm - np.asarray(torques_nm, dtype=float)
    per_m = mass_kg * gravity_m_s2 * axis_xy
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(per_m > 0, headroom / np.where(per_m > 0, per_m, 1.0),
                        np.where(headroom >= 0, np.inf, -np.inf))


def robust_radius(slack_m: np.ndarray, nominal_high: np.ndarray, sigma_m: float | None,
                  settings: ComUncertaintySettings) -> float:
    """The radius (m) of the COM disc the quality test covers: quality_k·σ, shrunk to the
    `min_high_quality`-th largest slack of the point estimate's high-quality grasps when
    fewer would survive the full disc (0 without σ)."""
    if sigma_m is None or not settings.use_sigma or settings.quality_k == 0:
        return 0.0
    full = settings.quality_k * sigma_m
    slack = np.sort(np.asarray(slack_m, dtype=float)[np.asarray(nominal_high, dtype=bool)])[::-1]
    if len(slack) == 0:
        return float(full)
    keep = slack[min(settings.min_high_quality, len(slack)) - 1]
    return float(max(0.0, min(full, keep)))


def robust_high_quality(grasp_poses: np.ndarray, torques_nm: np.ndarray, nominal_high: np.ndarray, mass_kg: float,
                        max_torque_nm: float, sigma_m: float | None,
                        settings: ComUncertaintySettings) -> tuple[np.ndarray, float]:
    """((K,) high-quality over the COM disc, the disc's radius m). `torques_nm` is the
    torque the point estimate's test used (the larger of τ and the contact torque);
    without σ the result is `nominal_high` and radius 0."""
    nominal = np.asarray(nominal_high, dtype=bool)
    if sigma_m is None or not settings.use_sigma or settings.quality_k == 0 or len(nominal) == 0:
        return nominal.copy(), 0.0
    slack = lever_slack_m(grasp_poses, torques_nm, mass_kg, max_torque_nm)
    radius = robust_radius(slack, nominal, sigma_m, settings)
    return nominal & (slack >= radius), radius
