"""The whole planner, regrasp (the paper's MDP) against the MTG baseline, on the same scenes and seeds.

    PYTHONPATH=src python benchmarks/bench_planner.py [--scenes DIR_OR_FILES] [--planners regrasp,mtg]
        [--seeds 3] [--com oracle|geometric] [--time-limit 60] [--out runs.json]
        [--save-plans DIR] [--compare-src OTHER/src] [--shapes perceived,oracle,cloud]

Scenes: every `regrasp.scene/1` file in `--scenes` (a folder, or comma-separated files; default
the repository's sample scenes, `tests/data/scenes/`). Planners: `regrasp` (the MDP task planner with its
re-planning updates), `mtg` (the mode-transition-graph baseline) and, when asked for, `direct`
(the best reachable grasp at the start, no rearrangement; it may lift with a low-quality grasp,
which shows as `low` in the `grasp` column). Each run is `RegraspPlanner(scene,
settings=RegraspSettings(planner=..., analysis=AnalysisSettings(com=...))).plan(seed=s,
time_limit_s=...)` with seeds 0..N-1.

Fairness: one process, runs strictly one after another (no workers: the machine is small and
shared), the planners interleaved on each (scene, seed) so that changes in machine load hit them
alike, one time limit for all. Every plan is then verified by `regrasp.check.check_plan` (untimed):
a solved plan with a violation is reported as `bad` and counts as a failure in the success rates.

Per run the table gives: status, planning time (`stats.planning_time_s`, grasp analysis included),
the task ⇄ motion loop's share of it (`loop_s`: planning time minus perception and intersection
sampling, which the planners share and which dominate on these scenes), task re-plans, motion queries, the MDP's size (states/actions), the intersection sampling (reachable
(grasp, placement) pairs / pairs tried, and its time), the slides in the plan, the lifting grasp's
quality (`direct`), and the check: `ok`, the violation codes, or `-` for an unsolved plan; `τ!`
marks a plan whose lifting grasp really exceeds the holding limit under the true centre of mass
(perception error, an `Info` of the checker). A summary per scene and planner follows, then per
planner. The last line printed is one JSON object (see benchmarks/README.md); `--out` writes it,
pretty-printed, to a file as well. Exit status: 0, or 1 when a solved plan fails the check, 2 when
no scene was found.

Slides: for every slide of a solved plan, the object's travel in the table plane (the path
length of its frame's origin), its start-to-end distance and the number of waypoints where
its true centre of mass is not over the table top (`regrasp.check`'s `slide_unsupported`),
summarised as the most such waypoints and the median and worst `travel / (start-to-end +
5 cm)`. `--compare-src OTHER/src` plans the same scenes and seeds once more with another
source tree (e.g. a checkout of main before a change), in a subprocess with
`PYTHONPATH=OTHER/src` that only plans and writes the plans (`--plans-only DIR`); this
process then measures both sets of plans with its own checker and prints them side by side
("before" = the other tree, "after" = this one), then the planning times side by side with
the median speed-up. The other tree plans each scene right after this one (one subprocess
per scene), so that changes in machine load hit both alike. `--save-plans DIR` keeps this
tree's plans.

Stages: under each run, where its planning time went (`plan.stats["stage_time_s"]`,
`regrasp.stages`): perception, intersections, task planning, motion and overhead; the per
scene medians follow the summary.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

from _provenance import SAMPLES, machine, median

from regrasp.analysis import AnalysisSettings
from regrasp.check import check_plan
from regrasp.errors import RegraspError
from regrasp.io import load_scene, read_plan, write_plan
from regrasp.planner import RegraspPlanner, RegraspSettings
from regrasp.scene import Scene
from regrasp.trajectory import PlanStatus

PLANNERS = ("regrasp", "mtg", "direct")
DEFAULT_SCENES = SAMPLES / "scenes"


@dataclass
class Run:
    """One (scene, planner, seed) run: what the plan's stats and the checker say."""

    scene: str
    planner: str
    seed: int
    status: str
    reason: str | None = None
    planning_time_s: float | None = None
    wall_s: float = 0.0
    task_replans: int | None = None
    motion_queries: int | None = None
    mdp_states: int | None = None
    mdp_actions: int | None = None
    grasps: int | None = None
    high_quality_grasps: int | None = None
    placements: int | None = None
    reachable_pairs: int | None = None
    pairs_tried: int | None = None
    intersection_time_s: float | None = None
    perception_time_s: float | None = None
    loop_time_s: float | None = None
    stage_time_s: dict[str, float] | None = None
    segments: int = 0
    slides: int = 0
    grasp_quality: str | None = None
    check_ok: bool | None = None
    violations: list[str] = field(default_factory=list)
    true_torque_over_limit: bool = False
    check_time_s: float | None = None
    error: str | None = None
    slide_metrics: list[dict] = field(default_factory=list)

    @property
    def success(self) -> bool:
        """Solved and verified (a solved plan that fails the check is no success)."""
        return self.status == PlanStatus.SOLVED.value and bool(self.check_ok)


def scene_files(arg: str | None) -> list[Path]:
    """The scene files: a folder's *.json (sorted) or comma-separated files."""
    if arg is None:
        return sorted(DEFAULT_SCENES.glob("*.json")) if DEFAULT_SCENES.is_dir() else []
    files: list[Path] = []
    for part in (p for p in arg.split(",") if p):
        path = Path(part)
        files.extend(sorted(path.glob("*.json")) if path.is_dir() else [path])
    return files


SLIDE_SLACK_M = 0.05
"""The slack (m) of the slide-length ratio: travel / (start-to-end + 5 cm)."""


def plan_file(folder: Path, scene: str, planner: str, seed: int) -> Path:
    return folder / f"{scene}--{planner}--s{seed}.plan.json"


SHAPES = ("perceived", "oracle", "cloud")
"""What the planner knows of the object's shape: `perceived` (modelled from the simulated
head camera's view of the parts, the default), `oracle` (the true parts themselves) or
`cloud` (the scene's observed twin, `observed/NAME-observed.json` beside it: a camera's
cloud and no parts at all). Every plan is checked against the full scene."""


def observed_twin(path: Path) -> Path:
    """The observed form of a scene file (`observed/NAME-observed.json` beside it)."""
    return path.parent / "observed" / f"{path.stem}-observed.json"


def plan_once(scene: Scene, planner_name: str, seed: int, com: str, time_limit_s: float, shape: str = "perceived",
              observed: Path | None = None):
    """(plan, wall s) of one run. With the default shape it uses only what every version of
    regrasp offers, so that `--plans-only` also runs against an older source tree."""
    extra = {} if shape == "perceived" else {"object_model": "oracle"} if shape == "oracle" else {}
    target, com_predictor = scene, None
    if shape == "cloud":
        target = Scene.load(observed)
        if com == "oracle":  # the cloud has no parts: the oracle's truth comes from the full scene
            from regrasp.perception import OracleComPredictor, true_center_of_mass  # noqa: PLC0415
            import numpy as np  # noqa: PLC0415

            start = scene.object.start
            com_predictor = OracleComPredictor(start[:3, :3] @ true_center_of_mass(scene.object) + start[:3, 3],
                                               rng=np.random.default_rng(seed))
            com = "geometric"
    settings = RegraspSettings(planner=planner_name, analysis=AnalysisSettings(com=com), **extra)
    t0 = time.perf_counter()
    plan = RegraspPlanner(target, settings=settings, com_predictor=com_predictor).plan(
        seed=seed, time_limit_s=time_limit_s, progress=lambda _msg: None)
    return plan, time.perf_counter() - t0


def slide_metrics(report) -> list[dict]:
    """Per slide of a checked plan: travel and start-to-end distance (m) in the table plane,
    and the waypoints with the true centre of mass off the table top."""
    out = []
    for s in report.segments:
        if s.action != "slide":
            continue
        travel, ends = s.travel_xy_m, s.start_to_end_xy_m
        out.append({"segment": s.index, "travel_m": round(travel, 4), "start_to_end_m": round(ends, 4),
                    "com_off_table": int(s.unsupported_waypoints or 0),
                    "ratio": round(travel / (ends + SLIDE_SLACK_M), 3)})
    return out


def slide_summary(runs: Sequence[Run]) -> dict:
    """Over every slide of the solved plans: count, most waypoints off the table, ratios."""
    slides = [m for r in runs if r.status == "solved" for m in r.slide_metrics]
    ratios = [m["ratio"] for m in slides]
    return {"slides": len(slides), "max_com_off_table": max((m["com_off_table"] for m in slides), default=0),
            "slides_off_table": sum(m["com_off_table"] > 0 for m in slides),
            "median_ratio": round(statistics.median(ratios), 3) if ratios else None,
            "worst_ratio": max(ratios) if ratios else None,
            "median_travel_m": round(statistics.median([m["travel_m"] for m in slides]), 4) if slides else None}


def run_one(scene: Scene, planner_name: str, seed: int, com: str, time_limit_s: float,
            save: Path | None = None, shape: str = "perceived", observed: Path | None = None,
            label: str | None = None) -> Run:
    """Plan once, then check the plan (untimed) against the full scene."""
    t0 = time.perf_counter()
    planner_name_in = planner_name
    planner_name = label or planner_name
    try:
        plan, wall = plan_once(scene, planner_name_in, seed, com, time_limit_s, shape=shape, observed=observed)
    except RegraspError as exc:  # a scene the planner refuses: recorded, not fatal for the benchmark
        return Run(scene=scene.name, planner=planner_name, seed=seed, status="error",
                   wall_s=round(time.perf_counter() - t0, 3), error=f"{type(exc).__name__}: {exc}")
    if save is not None:
        write_plan(plan, plan_file(save, scene.name, planner_name, seed))
    return measure(scene, planner_name, seed, plan, wall)


def measure(scene: Scene, planner_name: str, seed: int, plan, wall: float) -> Run:
    """The run's record from its plan: the plan's stats, then the checker's verdict."""
    st = plan.stats
    inter = st.get("intersections") or {}
    mdp = st.get("mdp") or {}
    run = Run(scene=scene.name, planner=planner_name, seed=seed, status=plan.status.value, reason=plan.reason,
              planning_time_s=st.get("planning_time_s"), wall_s=round(wall, 3),
              task_replans=st.get("task_replans"), motion_queries=st.get("motion_queries"),
              mdp_states=mdp.get("states"), mdp_actions=mdp.get("actions"),
              grasps=st.get("grasps"), high_quality_grasps=st.get("high_quality_grasps"),
              placements=inter.get("placements"), reachable_pairs=inter.get("reachable"),
              pairs_tried=inter.get("pairs_tried"), intersection_time_s=inter.get("time_s"),
              segments=len(plan.segments), slides=sum(s.action == "slide" for s in plan.segments),
              grasp_quality=st.get("grasp_quality"))
    stages = st.get("stage_time_s")
    run.stage_time_s = dict(stages) if stages else None
    perception = st.get("perception_time_s") or {}
    if perception:
        run.perception_time_s = round(sum(float(v) for v in perception.values()), 3)
    if run.planning_time_s is not None and run.intersection_time_s is not None and run.perception_time_s is not None:
        run.loop_time_s = round(run.planning_time_s - run.intersection_time_s - run.perception_time_s, 3)
    t1 = time.perf_counter()
    report = check_plan(scene.spec, plan, robot=scene.robot)
    run.check_time_s = round(time.perf_counter() - t1, 3)
    if report.checked:
        run.check_ok = report.ok
        run.violations = sorted(report.codes)
        run.true_torque_over_limit = any(i.code == "true_torque_over_limit" for i in report.infos)
        run.slide_metrics = slide_metrics(report)
    elif not report.ok:  # structural problems of an unsolved plan (e.g. no reason given)
        run.check_ok = False
        run.violations = sorted(report.codes)
    return run


def summarize(runs: Sequence[Run]) -> dict:
    """Success rate and medians over some runs (planning time over all runs and over the solved)."""
    ok = [r for r in runs if r.success]
    return {
        "runs": len(runs),
        "solved": sum(r.status == "solved" for r in runs),
        "verified": len(ok),
        "success_rate": round(len(ok) / len(runs), 4) if runs else None,
        "bad_plans": sum(r.status == "solved" and not r.check_ok for r in runs),
        "statuses": {s: sum(r.status == s for r in runs) for s in sorted({r.status for r in runs})},
        "median_planning_time_s": median([r.planning_time_s for r in runs]),
        "median_solved_time_s": median([r.planning_time_s for r in ok]),
        "median_task_replans": median([r.task_replans for r in runs]),
        "median_motion_queries": median([r.motion_queries for r in runs]),
        "median_mdp_states": median([r.mdp_states for r in runs]),
        "median_mdp_actions": median([r.mdp_actions for r in runs]),
        "median_reachable_pairs": median([r.reachable_pairs for r in runs]),
        "median_intersection_time_s": median([r.intersection_time_s for r in runs]),
        "median_loop_time_s": median([r.loop_time_s for r in runs]),
        "median_stage_time_s": {k: median([(r.stage_time_s or {}).get(k) for r in runs if r.stage_time_s])
                                for k in stage_columns()},
        "plans_with_slides": sum(r.slides > 0 for r in ok),
        "true_torque_over_limit": sum(r.true_torque_over_limit for r in ok),
    }


def stage_columns() -> tuple[str, ...]:
    """Where a plan's time goes (`plan.stats["stage_time_s"]`, `regrasp.stages`); imported
    here, not at the top, so that `--plans-only` still runs against an older source tree."""
    from regrasp.stages import STAGES  # noqa: PLC0415

    return (*STAGES, "overhead")


def stages_text(stages: dict | None) -> str:
    """`perception 0.41 intersections 0.62 ...` (s), or `-` for a plan without the breakdown."""
    if not stages:
        return "-"
    return " ".join(f"{k} {_f(stages.get(k))}" for k in stage_columns())


def _f(value, spec: str = ".2f") -> str:
    return "-" if value is None else format(value, spec)


ROW = ("{scene:<22} {planner:<18} {seed:>4} {status:<10} {time:>7} {loop:>7} {replans:>7} {queries:>7} {mdp:>10} "
       "{pairs:>9} {inter:>7} {slides:>6} {grasp:>5}  {check}")


def print_header() -> None:
    print(ROW.format(scene="scene", planner="planner", seed="seed", status="status", time="time_s", loop="loop_s",
                     replans="replans", queries="queries", mdp="mdp s/a", pairs="pairs", inter="inter_s",
                     slides="slides", grasp="grasp", check="check"), flush=True)


def print_run(r: Run) -> None:
    if r.check_ok is None:
        check = "-"
    elif r.check_ok:
        check = "ok"
    else:
        check = "bad: " + ",".join(r.violations)
    if r.true_torque_over_limit:
        check += " τ!"
    if r.status not in ("solved",) and (r.reason or r.error):
        check += f"  ({(r.reason or r.error)[:70]})"
    mdp = "-" if r.mdp_states is None else f"{r.mdp_states}/{r.mdp_actions}"
    pairs = "-" if r.reachable_pairs is None else f"{r.reachable_pairs}/{r.pairs_tried}"
    print(ROW.format(scene=r.scene[:22], planner=r.planner, seed=r.seed, status=r.status,
                     time=_f(r.planning_time_s), loop=_f(r.loop_time_s), replans=_f(r.task_replans, "d"), queries=_f(r.motion_queries, "d"),
                     mdp=mdp, pairs=pairs, inter=_f(r.intersection_time_s), slides=r.slides,
                     grasp=r.grasp_quality or "-", check=check), flush=True)
    print(f"{'':<22} stages (s): {stages_text(r.stage_time_s)}", flush=True)


def print_summary(per_scene: dict, per_planner: dict) -> None:
    head = (f"{'scene':<22} {'planner':<18} {'success':>8} {'bad':>4} {'med_s':>7} {'solved_s':>8} "
            f"{'loop_s':>7} {'replans':>7} {'queries':>7} {'mdp_states':>10} {'slides':>6}")
    print("\nper scene (medians over seeds; success = solved and verified)")
    print(head)
    for scene, by_planner in per_scene.items():
        for planner, s in by_planner.items():
            print(f"{scene[:22]:<22} {planner:<18} {s['verified']:>3}/{s['runs']:<4} {s['bad_plans']:>4} "
                  f"{_f(s['median_planning_time_s']):>7} {_f(s['median_solved_time_s']):>8} "
                  f"{_f(s['median_loop_time_s']):>7} {_f(s['median_task_replans'], '.1f'):>7} {_f(s['median_motion_queries'], '.1f'):>7} "
                  f"{_f(s['median_mdp_states'], '.0f'):>10} {s['plans_with_slides']:>6}")
    print("\nper scene, median seconds per stage (perception, intersections, task planning, motion, overhead)")
    for scene, by_planner in per_scene.items():
        for planner, s in by_planner.items():
            print(f"{scene[:22]:<22} {planner:<18} {stages_text(s['median_stage_time_s'])}")
    print("\nper planner (all scenes and seeds)")
    print(head)
    for planner, s in per_planner.items():
        print(f"{'(all)':<22} {planner:<18} {s['verified']:>3}/{s['runs']:<4} {s['bad_plans']:>4} "
              f"{_f(s['median_planning_time_s']):>7} {_f(s['median_solved_time_s']):>8} "
              f"{_f(s['median_loop_time_s']):>7} {_f(s['median_task_replans'], '.1f'):>7} {_f(s['median_motion_queries'], '.1f'):>7} "
              f"{_f(s['median_mdp_states'], '.0f'):>10} {s['plans_with_slides']:>6}")


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", default=None,
                        help=f"a folder of scene files or comma-separated files (default: {DEFAULT_SCENES})")
    parser.add_argument("--planners", default="regrasp,mtg", help=f"comma-separated, from {','.join(PLANNERS)}")
    parser.add_argument("--seeds", type=int, default=3, help="seeds 0..N-1 per scene and planner (default 3)")
    parser.add_argument("--com", choices=("oracle", "geometric"), default="oracle",
                        help="centre-of-mass predictor (default oracle: the true COM plus 5 mm noise)")
    parser.add_argument("--time-limit", type=float, default=60.0, help="seconds per plan (default 60)")
    parser.add_argument("--out", type=Path, default=None, help="also write the JSON summary to this file")
    parser.add_argument("--save-plans", type=Path, default=None, help="write every plan to this folder")
    parser.add_argument("--compare-src", type=Path, default=None,
                        help="also plan the same runs with this other source tree (its src/ folder), in a "
                             "subprocess, and show its slides beside this tree's")
    parser.add_argument("--shapes", default="perceived",
                        help="comma-separated, from " + ",".join(SHAPES) + ": what the planner knows of the object's "
                             "shape (the model from the simulated view; the true parts; the observed twin's cloud)")
    parser.add_argument("--plans-only", type=Path, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    args.shapes = [sh for sh in args.shapes.split(",") if sh]
    if not args.shapes or any(sh not in SHAPES for sh in args.shapes):
        parser.error(f"--shapes must name some of {','.join(SHAPES)}")
    args.planners = [p for p in args.planners.split(",") if p]
    bad = [p for p in args.planners if p not in PLANNERS]
    if bad or not args.planners:
        parser.error(f"unknown planners {bad}; allowed: {','.join(PLANNERS)}")
    if args.seeds < 1 or not args.time_limit > 0:
        parser.error("--seeds must be >= 1 and --time-limit > 0")
    return args


def plans_only(args: argparse.Namespace, files: Sequence[Path]) -> int:
    """The subprocess of `--compare-src`: plan every run and write the plans, nothing else."""
    args.plans_only.mkdir(parents=True, exist_ok=True)
    for path in files:
        scene = Scene.from_spec(load_scene(path))
        for seed in range(args.seeds):
            for planner in args.planners:
                try:
                    plan, wall = plan_once(scene, planner, seed, args.com, args.time_limit)
                except RegraspError as exc:
                    print(f"{scene.name} {planner} {seed}: error {exc}", flush=True)
                    continue
                write_plan(plan, plan_file(args.plans_only, scene.name, planner, seed))
                (args.plans_only / f"{scene.name}--{planner}--s{seed}.wall").write_text(f"{wall:.3f}\n")
                print(f"{scene.name} {planner} {seed}: {plan.status.value} in {wall:.1f} s", flush=True)
    return 0


def plan_before(args: argparse.Namespace, files: Sequence[Path], folder: Path) -> None:
    """Plan runs of `files` with `--compare-src` in a subprocess that writes the plans to `folder`."""
    src = args.compare_src.resolve()
    cmd = [sys.executable, str(Path(__file__).resolve()), "--plans-only", str(folder), "--seeds", str(args.seeds),
           "--planners", ",".join(args.planners), "--com", args.com, "--time-limit", str(args.time_limit),
           "--scenes", ",".join(str(f.resolve()) for f in files)]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(src), str(Path(__file__).resolve().parent)]))
    done = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if done.returncode != 0:
        print(done.stdout + done.stderr, file=sys.stderr)


def compare(args: argparse.Namespace, files: Sequence[Path], runs: Sequence[Run], folder: Path | None = None) -> dict:
    """Measure here the plans of the same runs by `--compare-src` (planned into `folder`
    scene by scene, interleaved with this tree's, or now, in one subprocess, without one)."""
    src = args.compare_src.resolve()
    if folder is None:
        folder = Path(tempfile.mkdtemp(prefix="bench-planner-before-"))
        print(f"\nbefore: planning the same runs with {src} ...", flush=True)
        plan_before(args, files, folder)
    before: list[Run] = []
    for run in runs:
        path = plan_file(folder, run.scene, run.planner, run.seed)
        if not path.is_file():
            before.append(Run(scene=run.scene, planner=run.planner, seed=run.seed, status="error",
                              error="no plan from the other tree"))
            continue
        spec = load_scene(next(f for f in files if load_scene(f).name == run.scene))
        wall_file = path.with_suffix("").with_suffix(".wall")
        wall = float(wall_file.read_text()) if wall_file.is_file() else 0.0
        before.append(measure(Scene.from_spec(spec), run.planner, run.seed, read_plan(path), wall))
    print_comparison(before, runs)
    times = print_time_comparison(before, runs)
    return {"source": str(src), "before": slide_summary(before), "after": slide_summary(runs),
            "times": times, "before_runs": [asdict(r) for r in before]}


def _slides_text(r: Run) -> str:
    if r.status != "solved":
        return r.status
    if not r.slide_metrics:
        return "no slide"
    return "; ".join(f"{m['travel_m']:.3f}/{m['start_to_end_m']:.3f} m off {m['com_off_table']}"
                     for m in r.slide_metrics)


def print_comparison(before: Sequence[Run], after: Sequence[Run]) -> None:
    print("\nslides, before | after: travel / start-to-end (table plane), waypoints with the true COM off the table")
    for b, a in zip(before, after, strict=True):
        print(f"{a.scene[:22]:<22} {a.planner:<8} {a.seed:>4}  {_slides_text(b):<44} | {_slides_text(a)}")
    for name, rs in (("before", before), ("after", after)):
        s = slide_summary(rs)
        print(f"{name:<6}: {s['slides']} slides, {s['slides_off_table']} with the COM off the table (most "
              f"{s['max_com_off_table']} waypoints), travel/(start-to-end + 5 cm) median {_f(s['median_ratio'])} "
              f"worst {_f(s['worst_ratio'])}; solved and verified {sum(r.success for r in rs)}/{len(rs)}")


def print_time_comparison(before: Sequence[Run], after: Sequence[Run]) -> dict:
    """Planning time before | after per run (the same scene, planner and seed), the median
    of each side and their ratio; success (solved and verified) on each side."""
    print("\nplanning time, before | after (s), and the speed-up")
    ratios = []
    for b, a in zip(before, after, strict=True):
        ratio = (b.planning_time_s / a.planning_time_s) if b.planning_time_s and a.planning_time_s else None
        if ratio is not None:
            ratios.append(ratio)
        print(f"{a.scene[:22]:<22} {a.planner:<8} {a.seed:>4}  {_f(b.planning_time_s):>7} {b.status:<8} | "
              f"{_f(a.planning_time_s):>7} {a.status:<8}  x{_f(ratio, '.1f')}")
    mb, ma = median([r.planning_time_s for r in before]), median([r.planning_time_s for r in after])
    out = {"median_before_s": mb, "median_after_s": ma,
           "median_ratio": round(mb / ma, 2) if mb and ma else None,
           "median_per_run_ratio": round(statistics.median(ratios), 2) if ratios else None,
           "success_before": sum(r.success for r in before), "success_after": sum(r.success for r in after),
           "bad_before": sum(r.status == "solved" and not r.check_ok for r in before),
           "bad_after": sum(r.status == "solved" and not r.check_ok for r in after), "runs": len(after)}
    print(f"median planning time: before {_f(mb)} s, after {_f(ma)} s, x{_f(out['median_ratio'], '.1f')} "
          f"(median of per-run ratios x{_f(out['median_per_run_ratio'], '.1f')}); solved and verified before "
          f"{out['success_before']}/{len(before)}, after {out['success_after']}/{len(after)}")
    return out


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    files = scene_files(args.scenes)
    if args.plans_only is not None:
        return plans_only(args, files)
    missing = [str(f) for f in files if not f.is_file()]
    if missing:
        print(f"bench_planner: scene files not found: {', '.join(missing)}", file=sys.stderr)
        return 2
    info = machine()
    print(f"bench_planner: {len(files)} scenes x {args.seeds} seeds, planners {','.join(args.planners)}, "
          f"com {args.com}, time limit {args.time_limit:g} s; machine: {info['nproc']} cpus, "
          f"load {info['load_avg_1m']}, python {info['python']}, regrasp {info['regrasp']}", flush=True)
    if not files:
        print(f"no scene files found (looked in {args.scenes or DEFAULT_SCENES})", file=sys.stderr)
        print(json.dumps({"benchmark": "planner", "error": "no scenes"}))
        return 2
    t0 = time.perf_counter()
    runs: list[Run] = []
    if args.save_plans is not None:
        args.save_plans.mkdir(parents=True, exist_ok=True)
    print_header()
    before_folder = Path(tempfile.mkdtemp(prefix="bench-planner-before-")) if args.compare_src is not None else None
    for path in files:
        spec = load_scene(path)
        scene = Scene.from_spec(spec)
        twin = observed_twin(path)
        for seed in range(args.seeds):
            for planner in args.planners:
                for shape in args.shapes:
                    if shape == "cloud" and not twin.is_file():
                        continue  # no observed form of this scene
                    label = planner if args.shapes == ["perceived"] else f"{planner}:{shape}"
                    run = run_one(scene, planner, seed, args.com, args.time_limit, save=args.save_plans,
                                  shape=shape, observed=twin, label=label)
                    runs.append(run)
                    print_run(run)
        if before_folder is not None:  # the other tree right after this one, so that load changes hit both alike
            plan_before(args, [path], before_folder)
    scenes = list(dict.fromkeys(r.scene for r in runs))
    labels = list(dict.fromkeys(r.planner for r in runs))  # planner, or planner:shape
    per_scene = {s: {p: summarize([r for r in runs if r.scene == s and r.planner == p]) for p in labels}
                 for s in scenes}
    per_planner = {p: summarize([r for r in runs if r.planner == p]) for p in labels}
    print_summary(per_scene, per_planner)
    slides = {p: slide_summary([r for r in runs if r.planner == p]) for p in labels}
    print("\nslides per planner: " + "; ".join(f"{p}: {s}" for p, s in slides.items()))
    summary = {
        "benchmark": "planner", "com": args.com, "time_limit_s": args.time_limit, "seeds": args.seeds,
        "shapes": args.shapes,
        "planners": per_planner, "scenes": per_scene, "slides": slides, "runs": [asdict(r) for r in runs],
        "machine": info, "wall_s": round(time.perf_counter() - t0, 1),
    }
    if args.compare_src is not None:
        summary["compare"] = compare(args, files, runs, before_folder)
    if args.out is not None:
        args.out.write_text(json.dumps(summary, indent=1) + "\n")
    print(json.dumps(summary), flush=True)
    return 1 if any(r.status == "solved" and not r.check_ok for r in runs) else 0


if __name__ == "__main__":
    sys.exit(main())
