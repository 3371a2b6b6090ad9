"""The jobs of `regrasp.planner.RegraspPlanner`, one module each.

- `loop`: one planning run: perception, the ladder of sampling levels, and the task ⇄
  motion loop that refines a task sequence into a plan.
- `refine`: one task action made a plan segment (a stored intersection motion or a
  motion query), and the place and release that end a plan.
- `near_placements`: the placements a short slide from the start, sampled per level.
- `goal_check`: whether the goal placement is free of obstacles.
- `lifts`: the straight Cartesian lift of a grasp the intersections did not lift.
- `direct`: the paper's no-rearrangement baseline (`planner="direct"`).
"""
