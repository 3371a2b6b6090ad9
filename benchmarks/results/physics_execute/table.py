"""The done-when rows of one directory of `regrasp execute --physics` runs.

    python benchmarks/results/physics_execute/table.py DIR [CODE]

DIR holds, per run NAME (SCENE-sSEED, or u-SCENE-sSEED for a scene from `720d751/scenes`),
NAME.run.json (`regrasp.run/1`) and NAME.check.txt (`regrasp check`'s output); a
walls.txt whose lines start "SCENE SEED wall=SECONDS" gives the wall times. CODE labels the
rows (default: DIR's name). Done when: placed within 2 cm and 0.1 rad of the goal, never
dropped, tilted at most 0.05 rad in the hand while lifted, and `regrasp check` OK.
"""

from __future__ import annotations

import glob
import json
import os
import re
import sys


def rows(directory: str, code: str) -> list[str]:
    walls = {}
    path = os.path.join(directory, "walls.txt")
    if os.path.exists(path):
        for line in open(path):
            m = re.match(r"(\S+) (\d+) wall=(\d+)", line)
            if m:
                walls[f"{m.group(1)}-s{m.group(2)}"] = m.group(3)
    out = []
    for run_path in sorted(glob.glob(os.path.join(directory, "*.run.json"))):
        name = os.path.basename(run_path)[: -len(".run.json")]
        d = json.load(open(run_path))
        ge = d["goal_error"] or {"xyz_m": float("nan"), "yaw_rad": float("nan")}
        jumps = d["executed"].get("stats", {}).get("observed_jumps") or []
        check = open(os.path.join(directory, f"{name}.check.txt")).readline().strip()
        ok = "): OK" in check
        verdict = "OK" if ok else check.split("): ", 1)[-1].split(" (")[0]
        met = (d["status"] == "placed" and ge["xyz_m"] <= 0.02 and ge["yaw_rad"] <= 0.1 and not d["dropped"]
               and (d["max_tilt_in_hand_rad"] or 0.0) <= 0.05 and ok)
        scene, seed = name.removeprefix("u-").rsplit("-s", 1)
        tilt = d["max_tilt_in_hand_rad"]
        out.append(f"| {code} | {scene} | {seed} | {d['status']} | {ge['xyz_m'] * 1000:.1f} mm / {ge['yaw_rad']:.4f} rad | "
                   f"{'–' if tilt is None else f'{tilt:.4f}'} | {d['dropped']} | {d['observations']} / {d['replans']} | "
                   f"{jumps or '–'} | {verdict} | {walls.get(name.removeprefix('u-'), '–')} | {'met' if met else 'not met'} |")
    return out


if __name__ == "__main__":
    directory = sys.argv[1]
    code = sys.argv[2] if len(sys.argv) > 2 else os.path.basename(os.path.normpath(directory))
    print("| code | scene | seed | status | goal error | max tilt in hand (rad) | dropped | looks / re-plans | "
          "observed jumps | `regrasp check` | wall (s) | done-when |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    print("\n".join(rows(directory, code)))
