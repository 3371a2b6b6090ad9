"""Physics checks of regrasp's answers in MuJoCo (optional extra: ``pip install regrasp[sim]``).

- `stability`: the paper's grasp-stability test — grasp the object, take the table
  away, and measure how far it turns in the gripper (ΔR; stability = 1/ΔR).
- `replay`: kinematic replay of a plan, reporting object–obstacle contacts.

The implementations live in `regrasp.sim.hold` and `regrasp.sim.playback` (named
apart from the functions, which the package re-exports). `mujoco` is imported only
when these run, so ``import regrasp.sim`` works without it.
"""

from .playback import ReplayContact, ReplayReport, SegmentReplay, replay
from .hold import STABILITY_CAP, StabilityResult, build_model, gravity_torque, stability

__all__ = ["STABILITY_CAP", "ReplayContact", "ReplayReport", "SegmentReplay", "StabilityResult", "build_model",
           "gravity_torque", "replay", "stability"]
