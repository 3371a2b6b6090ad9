"""Where a plan's time goes: wall-clock seconds per stage of `RegraspPlanner.plan`.

The stages are perception (the grasp analysis of one look), intersections (placements
and the intersection sampling), task planning (building the MDP, choosing sequences,
reporting motion outcomes) and motion (the motion queries and the stored motions put
together into segments); what is left of the planning time is overhead (checker set-up,
occlusion and goal tests, the worker thread). The planner keeps one `StageClock` and
writes its `breakdown` into `plan.stats["stage_time_s"]`; `bench_planner` prints it.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["STAGES", "StageClock"]

STAGES = ("perception", "intersections", "task_planning", "motion")
"""The timed stages, in the order a plan runs them (overhead is the rest)."""


class StageClock:
    """Accumulates wall time per stage; stages do not nest (an inner one would count twice)."""

    def __init__(self) -> None:
        self.totals = dict.fromkeys(STAGES, 0.0)

    @contextmanager
    def __call__(self, stage: str) -> Iterator[None]:
        if stage not in self.totals:
            raise KeyError(f"unknown stage {stage!r}; stages: {', '.join(STAGES)}")
        t = time.perf_counter()
        try:
            yield
        finally:
            self.totals[stage] += time.perf_counter() - t

    def breakdown(self, total_s: float) -> dict[str, float]:
        """Seconds per stage and `overhead` = `total_s` minus their sum (never below 0), rounded to 0.1 ms."""
        out = {k: round(v, 4) for k, v in self.totals.items()}
        out["overhead"] = round(max(total_s - sum(self.totals.values()), 0.0), 4)
        return out
