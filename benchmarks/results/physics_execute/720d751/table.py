"""The done-when table of this directory's runs: PYTHONPATH=src python benchmarks/results/physics_execute/720d751/table.py (from the repository root)."""
import json, glob, re, os
R = "benchmarks/results/physics_execute/720d751"
order = ["random-dispenser-s0", "random-dispenser-s2", "rearrange-pan-s1", "random-can-s0",
         "direct-can-s0", "direct-cereal-s0", "rearrange-bar-box-s0", "rearrange-hammer-far-s0",
         "direct-can-s1", "direct-cereal-s1", "rearrange-bar-box-s1", "rearrange-hammer-far-s1",
         "direct-can-s2", "direct-cereal-s2", "rearrange-bar-box-s2", "rearrange-hammer-far-s2",
         "rearrange-caliper-s2", "rearrange-wrench-s0", "random-remote-s1", "random-tissue-box-s2"]
order = [n for n in order if os.path.exists(f"{R}/{n}.check.txt")]
for name in order:
    d = json.load(open(f"{R}/{name}.run.json"))
    ge = d["goal_error"]; jumps = d["executed"].get("stats", {}).get("observed_jumps") or []
    chk = open(f"{R}/{name}.check.txt").readline()
    verdict = "OK" if ": OK" in chk else re.search(r"\): (.*?) \(|\): (.*)$", chk).group(0)[3:].strip(" (")
    wall = float(open(f"{R}/{name}.execute.txt").read().split("wall_s")[-1])
    met = (d["status"] == "placed" and ge["xyz_m"] <= 0.02 and ge["yaw_rad"] <= 0.1 and not d["dropped"]
           and d["max_tilt_in_hand_rad"] <= 0.05 and ": OK" in chk)
    scene, seed = name.rsplit("-s", 1)
    print(f"| 720d751 | {scene} | {seed} | {d['status']} | {ge['xyz_m']*1000:.1f} mm / {ge['yaw_rad']:.4f} rad | "
          f"{d['max_tilt_in_hand_rad']:.4f} | {d['dropped']} | {d['observations']} / {d['replans']} | "
          f"{jumps or '–'} | {'OK' if ': OK' in chk else chk.split(': ',1)[1].split(' (')[0]} | {wall:.0f} | {'met' if met else 'not met'} |")
