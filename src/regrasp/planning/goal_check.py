"""Whether the goal placement is free: an object goal inside an obstacle makes every plan fail."""

from __future__ import annotations

from ..collision import Situation
from ..motion import MotionPlanner
from ..scene import Scene

__all__ = ["goal_obstructions"]


def goal_obstructions(scene: Scene, motion: MotionPlanner) -> set[str]:
    """Obstacles the object would intersect at its goal (exact geometry; the table is allowed)."""
    checker = motion.fresh_checker()
    obj = scene.object
    checker.set_object(obj.parts, obj.name)
    checker.place_object(obj.goal)
    checker.set_situation(Situation.GRASPING)  # fingers may touch the object; only object-env matters here
    return {c.second for c in checker.contacts(scene.q_init) if c.kind == "object-env"}
