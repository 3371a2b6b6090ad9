"""The holding limit the simulated Fetch pads give, beside the scenes' `gripper.max_holding_torque`.

    PYTHONPATH=src python benchmarks/bench_holding.py [--forces 25,50,100] [--output benchmarks/results/holding.json]

For each object (the shared can, cereal box and hammer; each rests upright on the table, in
reach, obstacles removed: `regrasp.sim.holding.rig_scene`) and each grip force, the whole Fetch
grasps it from above over its true centre of mass with the closing axis horizontal, lifts it 5 cm,
and a couple about the closing axis grows on top of gravity's torque until the object turns 0.02
rad in the hand (`regrasp.sim.holding.measure_holding_limit`). Reported per run: the measured limit
(N·m), the pad model's nominal limit Σ μ·torsion_arm·F over both pads (from each pad's contact
patch, `regrasp.sim.pads.PadPatch`), the scene's `max_holding_torque`, and the ratios; per object
the grip force at which the pads would hold just `max_holding_torque` (the measured limit is
linear in F). Deterministic (no random choice). Last line: one JSON object.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from _provenance import emit, machine

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT / "tests" / "data" / "scenes"  # the repository's copy of the shared scenes
OBJECTS = (  # scene file, grasp height above the object frame (m), where it rests (x, y)
    ("direct-can.json", 0.10, (0.72, 0.0)),
    ("direct-cereal.json", 0.25, (0.72, 0.0)),
    ("rearrange-hammer-far.json", 0.04, (0.62, 0.0)),
)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--forces", default="25,50,100", help="grip forces (N), comma-separated")
    parser.add_argument("--scenes", default=str(SHARED), help="directory of the shared scenes")
    parser.add_argument("--output", default=str(ROOT / "benchmarks" / "results" / "holding.json"))
    args = parser.parse_args(argv)

    from regrasp.io import load_scene
    from regrasp.sim.holding import com_grasp, measure_holding_limit, rig_scene

    forces = [float(f) for f in args.forces.split(",")]
    start = time.perf_counter()
    runs, objects = [], []
    for file, height, xy in OBJECTS:
        spec = load_scene(Path(args.scenes) / file)
        tau_max = float(spec.gripper.max_holding_torque)
        per_newton = []
        for force in forces:
            m = measure_holding_limit(rig_scene(spec, xy=xy, force_n=force), com_grasp(spec, height))
            patch = next((p for p in m.patches if p is not None), None)
            run = {"object": spec.object.name, "scene": spec.name, "force_n": force, "mass_kg": spec.object.mass,
                   "friction": spec.object.friction, "measured_limit_nm": m.limit_nm,
                   "model_limit_nm": round(m.predicted_nm, 5), "max_holding_torque_nm": tau_max,
                   "measured_over_model": None if m.limit_nm is None else round(m.limit_nm / m.predicted_nm, 4),
                   "measured_over_max_holding": None if m.limit_nm is None else round(m.limit_nm / tau_max, 2),
                   "patch_area_cm2": None if patch is None else round(1e4 * patch.area_m2, 2),
                   "torsion_arm_mm": None if patch is None else round(1e3 * patch.torsion_arm_m, 2),
                   "rolling_arm_mm": None if patch is None else round(1e3 * patch.rolling_arm_m, 2),
                   "dropped": m.dropped}
            runs.append(run)
            if m.limit_nm is not None:
                per_newton.append(m.limit_nm / force)
            print(f"{spec.object.name:10s} F={force:5.0f} N  measured {m.limit_nm if m.limit_nm is None else round(m.limit_nm, 4)} "
                  f"N·m, pad model {m.predicted_nm:.4f}, scene max_holding_torque {tau_max:.4f} "
                  f"(patch {run['patch_area_cm2']} cm², arm {run['torsion_arm_mm']} mm)", flush=True)
        slope = sum(per_newton) / len(per_newton) if per_newton else None
        objects.append({"object": spec.object.name, "limit_per_newton_m": None if slope is None else round(slope, 6),
                        "force_matching_max_holding_n": None if not slope else round(tau_max / slope, 2),
                        "scene_force_n": float(spec.gripper.force)})
    ratios_model = [r["measured_over_model"] for r in runs if r["measured_over_model"] is not None]
    ratios_scene = [r["measured_over_max_holding"] for r in runs if r["measured_over_max_holding"] is not None]
    summary = {"benchmark": "holding", "runs": runs, "objects": objects,
               "measured_over_model_range": [min(ratios_model), max(ratios_model)] if ratios_model else None,
               "measured_over_max_holding_range": [min(ratios_scene), max(ratios_scene)] if ratios_scene else None,
               "wall_s": round(time.perf_counter() - start, 1), "machine": machine(("mujoco", "toppra"))}
    emit(summary, args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
