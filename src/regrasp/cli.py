"""Command line: `regrasp demo | plan | check | motion | inspect | grasps`.

Only this module prints; the library logs. `-q` silences progress, `-v` shows debug logs.
Exit codes: 0 success, 1 the problem has no answer (unsolved query), 2 bad input (one
line on stderr naming it), 3 an internal error (a bug; -v shows its traceback).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import NoReturn

import numpy as np

from .errors import RegraspError


def _inspect(args: argparse.Namespace) -> int:
    from .data import resolve_scene  # noqa: PLC0415
    from .io import load_document  # noqa: PLC0415
    from .scene import Scene  # noqa: PLC0415
    from .specs import QuerySpec  # noqa: PLC0415

    spec = load_document(resolve_scene(args.file))  # the loader decodes: BOM, bad bytes, depth, digits
    is_query = isinstance(spec, QuerySpec)
    scene = Scene.from_query(spec) if is_query else Scene.from_spec(spec)
    robot = scene.robot
    summary: dict = {
        "name": scene.name,
        "kind": "query" if is_query else "scene",
        "robot": {"name": robot.name, "planning_joints": list(robot.planning_joints),
                  "lower": robot.lower.round(5).tolist(), "upper": robot.upper.round(5).tolist(),
                  "end_effector": robot.end_effector, "collision_geometries": len(robot.collision_model.geometryObjects),
                  "self_collision_pairs": len(robot.self_collision_pairs),
                  "gripper_max_opening_m": None if robot.gripper is None else round(robot.gripper.max_opening_m, 5)},
        "table": None if scene.table is None else {"size": list(scene.table.size), "top_height_m": round(scene.table.top_height, 5)},
        "obstacles": [{"name": o.name, "shape": type(o.shape).__name__.lower()} for o in scene.obstacles],
    }
    if scene.object is not None:
        obj = scene.object
        summary["object"] = {"name": obj.name, "parts": len(obj.parts), "mass_kg": round(obj.mass, 6),
                             "friction": obj.friction,
                             "observed_points": None if obj.observation is None else len(obj.observation.points)}
    problems = scene.check_q_init()
    summary["q_init"] = {"values": np.round(scene.q_init, 6).tolist(), "valid": not problems, "problems": problems}
    if args.json:
        print(json.dumps(summary, indent=1))
    else:
        print(f"{summary['kind']} {scene.name}: robot {robot.name}, {robot.nq} planning joints")
        for name, lo, hi in zip(robot.planning_joints, robot.lower, robot.upper):
            print(f"  {name:24s} [{lo:+.4f}, {hi:+.4f}]")
        if scene.table is not None:
            print(f"table: {scene.table.size} m, top at {scene.table.top_height:.3f} m")
        print(f"obstacles: {len(scene.obstacles)}" + "".join(f"\n  {o['name']} ({o['shape']})" for o in summary["obstacles"]))
        if scene.object is not None:
            o = summary["object"]
            seen = "" if o["observed_points"] is None else f", observed as {o['observed_points']} points"
            print(f"object: {o['name']}, {o['parts']} part(s){seen}, {o['mass_kg']} kg, friction {o['friction']}")
        print("q_init: " + ("valid (within limits, collision-free)" if not problems else "INVALID: " + "; ".join(problems)))
    return 0 if not problems else 1


def _motion(args: argparse.Namespace) -> int:
    from .io import load_query, write_path  # noqa: PLC0415
    from .motion import MotionPlanner  # noqa: PLC0415
    from .scene import Scene  # noqa: PLC0415

    query = load_query(args.query)
    scene = Scene.from_query(query)
    planner = MotionPlanner(scene)
    time_limit = args.time_limit if args.time_limit is not None else query.time_limit_s
    seed = args.seed if args.seed is not None else query.seed
    result = planner.plan(query.start, query.goal, constraint=query.constraint,
                          gripper_opening_m=query.gripper_opening, time_limit_s=time_limit, seed=seed)
    out = result.to_path_result(query.name, scene.robot.planning_joints)
    write_path(out, args.output)
    if not args.quiet:
        print(f"{query.name}: {result.status.value} in {result.stats.planning_time_s:.3f} s, "
              f"{len(result.path)} waypoints" + (f" ({result.reason})" if result.reason else ""))
    return 0 if result.solved else 1


def _settings(args: argparse.Namespace):
    from .analysis import AnalysisSettings  # noqa: PLC0415
    from .planner import RegraspSettings  # noqa: PLC0415

    return RegraspSettings(planner=args.planner, analysis=AnalysisSettings(com=args.com))


def _plan_scene(scene_path: Path, output: Path, args: argparse.Namespace) -> int:
    from .io import load_scene, write_plan  # noqa: PLC0415
    from .planner import RegraspPlanner  # noqa: PLC0415

    spec = load_scene(scene_path)
    planner = RegraspPlanner(spec, settings=_settings(args))
    progress = None if args.quiet else (lambda msg: print(f"  {msg}", file=sys.stderr))
    plan = planner.plan(seed=args.seed, time_limit_s=args.time_limit, progress=progress)
    if getattr(args, "timed", False) and plan.status.value == "solved":
        from .timing import time_plan  # noqa: PLC0415

        plan = time_plan(plan, planner.scene.robot)
    write_plan(plan, output)
    st = plan.stats
    if not args.quiet:
        kinds = " ".join(seg.action for seg in plan.segments)
        print(f"{spec.name}: {plan.status.value} in {st['planning_time_s']:.2f} s, "
              f"{st['task_replans']} task re-plans, {st['motion_queries']} motion queries -> {output}")
        if plan.reason:
            print(f"  reason: {plan.reason}")
        if kinds:
            print(f"  segments: {kinds}")
        if "duration_s" in st:
            print(f"  timed: {st['duration_s']:.2f} s")
        for warning in st.get("warnings", ()):
            print(f"  warning: {warning}")
    return 0 if plan.status.value == "solved" else 1


def _plan(args: argparse.Namespace) -> int:
    from .data import resolve_scene  # noqa: PLC0415

    return _plan_scene(resolve_scene(args.scene), Path(args.output), args)


def _demo(args: argparse.Namespace) -> int:
    from .check import check_files  # noqa: PLC0415
    from .data import BUILTIN_SCENES  # noqa: PLC0415

    scene = BUILTIN_SCENES["demo"]
    output = Path(args.output)
    code = _plan_scene(scene, output, args)
    if code == 0:
        report = check_files(scene, output)
        print(f"check: {'no violation' if report.ok else f'{len(report.violations)} violation(s)'}")
        if not report.ok:
            print(report.format())
            return 1
    return code


def _check(args: argparse.Namespace) -> int:
    from .check import check_files  # noqa: PLC0415
    from .data import resolve_scene  # noqa: PLC0415

    report = check_files(resolve_scene(args.scene), args.plan, true_com=not args.no_true_com)
    print(report.format())
    return 0 if report.ok else 1


def _grasps(args: argparse.Namespace) -> int:
    from .analysis import AnalysisSettings, analyze  # noqa: PLC0415
    from .data import resolve_scene  # noqa: PLC0415
    from .io import load_scene  # noqa: PLC0415
    from .scene import Scene  # noqa: PLC0415
    from .viz import plot_grasp_analysis  # noqa: PLC0415

    spec = load_scene(resolve_scene(args.scene))
    scene = Scene.from_spec(spec)
    analysis = analyze(scene, np.random.default_rng(args.seed), settings=AnalysisSettings(com=args.com))
    out = plot_grasp_analysis(analysis, spec.object.start, args.output, max_grasps=args.max_grasps,
                              title=scene.name, color_by=args.color_by,
                              max_holding_torque_nm=scene.gripper.max_holding_torque)
    if not args.quiet:
        print(f"{out}: {len(analysis.grasps)} grasps, {int(analysis.high_quality.sum())} high-quality")
    return 0


def _view(args: argparse.Namespace) -> int:
    from .data import resolve_scene  # noqa: PLC0415
    from .io import load_scene, read_plan  # noqa: PLC0415
    from .viz import write_viewer  # noqa: PLC0415

    plan = read_plan(args.plan)
    out = write_viewer(load_scene(resolve_scene(args.scene)), plan, args.output)
    if not args.quiet:
        frames = sum(len(s.path) for s in plan.segments)
        print(f"{out}: {len(plan.segments)} segments, {frames} waypoints, {out.stat().st_size / 1e6:.2f} MB")
    return 0


def _observe(args: argparse.Namespace) -> int:
    from .analysis import observe  # noqa: PLC0415
    from .perception.clouds import write_ply  # noqa: PLC0415
    from .data import resolve_scene  # noqa: PLC0415
    from .geometry import pose_to_dict  # noqa: PLC0415
    from .scene import Scene  # noqa: PLC0415

    scene = Scene.load(resolve_scene(args.scene))
    if not scene.object.parts:
        raise RegraspError(f"{args.scene}: the scene gives no parts to render (it is already an observation)")
    camera, cloud, _ = observe(scene, np.random.default_rng(args.seed))
    out = write_ply(cloud.points, args.output)
    if not args.quiet:
        print(f"{out}: {len(cloud.points)} points of {scene.object.name}; camera (optical frame) "
              f"{json.dumps(pose_to_dict(camera))}")
    return 0


def _execute(args: argparse.Namespace) -> int:
    from .data import resolve_scene  # noqa: PLC0415
    from .execution import RigidSimulation, RunStatus, run  # noqa: PLC0415
    from .io import load_scene, write_run  # noqa: PLC0415

    spec = load_scene(resolve_scene(args.scene))
    if args.physics:
        from .sim.robot import PhysicsSimulation  # noqa: PLC0415

        robot = PhysicsSimulation(spec, seed=args.seed)
    else:
        robot = RigidSimulation(spec, seed=args.seed, slip_m=args.slip_m, slip_rad=args.slip_rad)
    progress = None if args.quiet else (lambda msg: print(f"  {msg}", file=sys.stderr))
    report = run(spec, robot, settings=_settings(args), seed=args.seed, time_limit_s=args.time_limit,
                 max_replans=args.max_replans, progress=progress)
    write_run(report, args.output)
    if args.replay:
        from .io import write_plan  # noqa: PLC0415

        write_plan(robot.replay_plan(report.executed) if args.physics else report.executed, args.replay)
    if not args.quiet:
        err = report.goal_error or {}
        print(f"{spec.name}: {report.status} after {report.observations} observation(s), {report.replans} re-plan(s); "
              f"goal error {err.get('xyz_m', float('nan')) * 100:.1f} cm / {err.get('yaw_rad', float('nan')):.3f} rad"
              f" -> {args.output}" + (f"\n  reason: {report.reason}" if report.reason else ""))
    return 0 if report.status == RunStatus.PLACED else 1


def _planning_flags(p: argparse.ArgumentParser, *, time_limit_help: str = "seconds for the whole plan") -> None:
    p.add_argument("--planner", choices=("regrasp", "direct", "mtg"), default="regrasp",
                   help="regrasp (the MDP), direct (no rearrangement baseline) or mtg (mode transition graph)")
    p.add_argument("--com", choices=("geometric", "learned", "oracle"), default="geometric",
                   help="centre-of-mass predictor: geometric (table-completed cloud), learned (its centroid "
                        "corrected by the shipped network) or oracle (truth + 5 mm noise)")
    p.add_argument("--seed", type=_seed, default=0, help="random seed in [0, 2**64) (the same seed gives the same plan)")
    p.add_argument("--time-limit", type=_seconds, default=60.0, help=time_limit_help)


MAX_SEED = 2**64 - 1


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line (and exit code 2) like every other bad input."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


def _integer(text: str, lo: int, hi: int, allowed: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text[:40]!r}") from None
    if not lo <= value <= hi:
        raise argparse.ArgumentTypeError(f"{text[:40]} is outside {allowed}")
    return value


def _seed(text: str) -> int:
    return _integer(text, 0, MAX_SEED, "[0, 2**64 - 1]")


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text[:40]!r}") from None
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"{text[:40]} is not a positive finite number of seconds")
    return value


def _count(text: str) -> int:
    return _integer(text, 0, 10**6, "[0, 1000000]")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="regrasp", description="Multi-modal regrasp planning for stable manipulation.")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress output")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("demo", help="plan the built-in demo scene end to end, write and check the plan")
    p.add_argument("-o", "--output", default="demo.plan.json")
    _planning_flags(p)
    p.set_defaults(run=_demo)
    p = sub.add_parser("plan", help="plan a regrasp.scene/1 file into a regrasp.plan/1 file")
    p.add_argument("scene", help="a scene file, or a built-in scene name (demo)")
    p.add_argument("-o", "--output", required=True)
    _planning_flags(p)
    p.add_argument("--timed", action="store_true",
                   help="add time_from_start: fastest within the joints' velocity and acceleration limits (TOPP-RA)")
    p.set_defaults(run=_plan)
    p = sub.add_parser("observe", help="write the cloud the simulated head camera sees of a scene's object (PLY)")
    p.add_argument("scene", help="a scene file with parts, or a built-in scene name (demo)")
    p.add_argument("-o", "--output", required=True, help="PLY file to write (world frame, m)")
    p.add_argument("--seed", type=_seed, default=0, help="random seed of the depth noise")
    p.set_defaults(run=_observe)
    p = sub.add_parser("execute", help="run the closed loop in simulation: observe, plan, move, look again after "
                                       "each slide; write a regrasp.run/1 report")
    p.add_argument("scene", help="a scene file with parts, or a built-in scene name (demo)")
    p.add_argument("-o", "--output", required=True, help="run report to write (regrasp.run/1)")
    _planning_flags(p, time_limit_help="seconds of planning for the whole run, re-plans and looks included; the "
                                       "robot's motions and camera do not count (default 120)")
    p.set_defaults(time_limit=120.0)
    p.add_argument("--slip-m", type=float, default=0.0, help="std. dev. of the slip (m) at the end of each slide")
    p.add_argument("--slip-rad", type=float, default=0.0, help="std. dev. of the turn (rad) at the end of each slide")
    p.add_argument("--max-replans", type=_count, default=4, help="most re-plans after the first plan (at most 100)")
    p.add_argument("--physics", action="store_true",
                   help="execute on the whole Fetch in MuJoCo (timed segments, servoed arm, squeezing fingers)")
    p.add_argument("--replay", default=None,
                   help="also write the executed plan (regrasp.plan/1; with --physics timed on the simulation's "
                        "clock) for regrasp view")
    p.set_defaults(run=_execute)
    p = sub.add_parser("grasps", help="draw a scene's grasp analysis (cloud, predicted COM, grasps by quality)")
    p.add_argument("scene", help="a scene file, or a built-in scene name (demo)")
    p.add_argument("-o", "--output", required=True, help="image file: .png, .svg or .pdf")
    p.add_argument("--com", choices=("geometric", "learned", "oracle"), default="geometric", help="centre-of-mass predictor")
    p.add_argument("--seed", type=_seed, default=0, help="random seed of the simulated camera and grasp sampling")
    p.add_argument("--max-grasps", type=_count, default=150, help="at most this many grasp glyphs")
    p.add_argument("--color-by", choices=("quality", "torque"), default="quality")
    p.set_defaults(run=_grasps)
    p = sub.add_parser("view", help="write a self-contained HTML file that animates a plan in 3-D (offline)")
    p.add_argument("scene", help="a scene file, or a built-in scene name (demo)")
    p.add_argument("plan")
    p.add_argument("-o", "--output", required=True, help="HTML file to write")
    p.set_defaults(run=_view)
    p = sub.add_parser("check", help="verify every FORMATS.md property of a plan against its scene")
    p.add_argument("scene")
    p.add_argument("plan")
    p.add_argument("--no-true-com", action="store_true", help="do not report the torques the true COM causes")
    p.set_defaults(run=_check)
    p = sub.add_parser("inspect", help="summarise a scene or query file and check its q_init")
    p.add_argument("file", help="a regrasp.scene/1 or regrasp.query/1 file, or a built-in scene name (demo)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(run=_inspect)
    p = sub.add_parser("motion", help="answer a regrasp.query/1 file with a regrasp.path/1 file")
    p.add_argument("query")
    p.add_argument("-o", "--output", required=True)
    p.add_argument("--time-limit", type=_seconds, default=None, help="seconds (default: the query's)")
    p.add_argument("--seed", type=_seed, default=None, help="random seed in [0, 2**64) (default: the query's)")
    p.set_defaults(run=_motion)
    return parser


def _one_line(text: str, limit: int = 2000) -> str:
    line = " ".join(str(text).split())
    return line if len(line) <= limit else line[: limit - 3] + "..."


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command. Bad input of any kind ends with exit code 2 and one line naming
    it; never a traceback (an unexpected exception is exit code 3, one line, and its
    traceback only with -v)."""
    for stream in (sys.stdout, sys.stderr):  # a name with a lone surrogate still prints
        if hasattr(stream, "reconfigure"):
            stream.reconfigure(errors="backslashreplace")
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else (logging.WARNING if args.quiet else logging.INFO),
                        format="%(levelname)s %(name)s: %(message)s")
    log = logging.getLogger("regrasp.cli")
    try:
        with warnings.catch_warnings(record=True) as caught, np.errstate(all="ignore"):
            warnings.simplefilter("always")
            try:
                return int(args.run(args))
            finally:
                for w in caught:  # numeric warnings are no message for a user: debug log only
                    log.debug("warning: %s", w.message)
    except RegraspError as exc:
        print(f"regrasp {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except OSError as exc:  # an output file that cannot be written, a disk that is full
        print(f"regrasp {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"regrasp {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - the last line of defence: no traceback for users
        log.debug("internal error", exc_info=True)
        print(f"regrasp {args.command}: internal error: {type(exc).__name__}: {_one_line(exc)} "
              "(a bug: please report it; -v shows the traceback)", file=sys.stderr)
        return 3


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
