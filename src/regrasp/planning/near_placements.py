"""Placements a short slide from the start: where the task planner may rearrange the object.

Half slide the predicted centre of mass toward the robot (where grasps near it become
reachable), half go anywhere within `RegraspSettings.near_radius_m`; each keeps the
predicted COM over the table top inset by the slides' support margin.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ..analysis import GraspAnalysis
from ..geometry import Transform
from ..placements import footprint_from_cloud, obstacle_footprints, placements_clear
from ..scene import Scene

if TYPE_CHECKING:
    from ..planner import RegraspSettings

__all__ = ["near_placements"]


def near_placements(scene: Scene, analysis: GraspAnalysis, settings: RegraspSettings,
                    rng: np.random.Generator, support_margin_m: float) -> list[Transform]:
    """Up to `settings.near_placements` clear placements a short slide from the start, drawn
    from `rng`, each keeping the predicted COM `support_margin_m` inside the table top (the
    run's margin: `Run.support_margin_m`)."""
    spec = scene.spec
    start = spec.object.start
    footprint = footprint_from_cloud(analysis.object_cloud, analysis.table_plane)
    obstacles = obstacle_footprints(spec.obstacles)
    st = settings
    n = st.near_placements
    if not n:
        return []
    # half slide the predicted centre of mass toward the robot's shoulder (where
    # grasps near it become reachable), half anywhere nearby
    com_world = start[:3, :3] @ analysis.com_object + start[:3, 3]
    base = scene.robot_base_xy()
    toward = base - com_world[:2]
    toward /= max(np.linalg.norm(toward), 1e-9)
    k = max(4 * n, 32)
    candidates = []
    for i in range(k):
        T = start.copy()
        if i % 2 == 0:
            d = st.near_radius_m * rng.uniform(0.15, 1.0)
            side = rng.normal(0.0, 0.25) * d
            shift = d * toward + side * np.array([-toward[1], toward[0]])
            yaw = rng.normal(0.0, 0.5 * st.near_yaw_rad)
        else:
            r = st.near_radius_m * math.sqrt(rng.uniform(0.05, 1.0))
            a = rng.uniform(-math.pi, math.pi)
            shift = r * np.array([math.cos(a), math.sin(a)])
            yaw = rng.uniform(-st.near_yaw_rad, st.near_yaw_rad)
        # rotate about the predicted COM, then shift: the slide moves the COM by `shift`
        R = _rz(yaw)
        T[:3, :3] = R @ start[:3, :3]
        com_new = com_world[:2] + shift
        T[:2, 3] = com_new - (R[:2, :2] @ (com_world[:2] - start[:2, 3]))
        candidates.append(T)
    ok = placements_clear(np.array(candidates), footprint, spec.table, obstacles, com_object=analysis.com_object,
                          com_margin_m=support_margin_m)
    return [c for c, keep in zip(candidates, ok) if keep][:n]


def _rz(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
