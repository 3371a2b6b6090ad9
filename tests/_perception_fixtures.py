"""Scene loading and hand-built specs for the perception tests.

Uses `regrasp.io.load_scene` when it exists; until then a minimal reader of the
`regrasp.scene/1` fields these tests need (no validation: the sample scenes are valid).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from regrasp.geometry import pose_from_xyz_quat, pose_from_xyz_rpy
from regrasp.specs import (Box, Cylinder, GripperSpec, Mesh, ObjectSpec, Obstacle, Part, RobotSpec,
                           SceneSpec, Sphere, TableSpec)


def _find_scenes_dir() -> Path:
    here = Path(__file__).resolve()
    candidates = [Path(os.environ["REGRASP_SCENES"])] if "REGRASP_SCENES" in os.environ else []
    candidates += [p / "shared" / "scenes" for p in here.parents] + [here.parents[1] / "scenes"]
    for c in candidates:
        if (c / "direct-can.json").is_file():
            return c
    return here.parents[2] / "shared" / "scenes"


SCENES_DIR = _find_scenes_dir()
SAMPLE_SCENES = ("direct-can", "direct-cereal", "rearrange-bar-box", "rearrange-hammer-far")
UNIFORM_SCENES = ("direct-can", "direct-cereal", "rearrange-bar-box")


def _pose(d: dict) -> np.ndarray:
    if "quat" in d:
        return pose_from_xyz_quat(d["xyz"], d["quat"])
    return pose_from_xyz_rpy(d["xyz"], d.get("rpy", (0, 0, 0)))


def _shape(d: dict, base: Path):
    kind = d["shape"]
    if kind == "box":
        return Box(size=tuple(float(v) for v in d["size"]))
    if kind == "cylinder":
        return Cylinder(radius=float(d["radius"]), length=float(d["length"]))
    if kind == "sphere":
        return Sphere(radius=float(d["radius"]))
    scale = d.get("scale", 1.0)
    scale = (float(scale),) * 3 if np.isscalar(scale) else tuple(float(v) for v in scale)
    return Mesh(file=base / d["file"], scale=scale)


def scene_from_json(path: Path) -> SceneSpec:
    doc = json.loads(Path(path).read_text())
    base = Path(path).parent
    obj = doc["object"]
    return SceneSpec(
        name=doc["name"],
        robot=RobotSpec(name=doc["robot"]["name"]),
        table=TableSpec(size=tuple(doc["table"]["size"]), pose=_pose(doc["table"]["pose"])),
        obstacles=tuple(Obstacle(name=o["name"], shape=_shape(o, base), pose=_pose(o["pose"]))
                        for o in doc["obstacles"]),
        object=ObjectSpec(name=obj["name"],
                          parts=tuple(Part(shape=_shape(p, base), mass=float(p["mass"]), pose=_pose(p["pose"]))
                                      for p in obj["parts"]),
                          friction=float(obj["friction"]), start=_pose(obj["start"]), goal=_pose(obj["goal"])),
        gripper=GripperSpec(max_holding_torque=float(doc["gripper"]["max_holding_torque"]),
                            force=float(doc["gripper"].get("force", 100.0))),
        source=Path(path),
    )


def load_sample_scene(name: str) -> SceneSpec:
    """A sample scene; the calling test is skipped when shared/scenes is not beside the repo."""
    path = SCENES_DIR / f"{name}.json"
    if not path.is_file():
        import pytest

        pytest.skip(f"sample scene {path} not found (shared/ is checked out beside the repo)")
    try:
        from regrasp.io import load_scene  # type: ignore[attr-defined]
    except ImportError:
        return scene_from_json(path)
    return load_scene(path)
