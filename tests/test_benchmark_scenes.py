"""The generated benchmark scenes (benchmarks/scenes/): they load, carry the paper's objects and
masses, and the generator reproduces them byte for byte. No planning here: `make_scenes.py
--verify` plans them."""

from __future__ import annotations

import importlib.util
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from regrasp.io import load_scene
from regrasp.perception import true_center_of_mass

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"
SCENE_DIR = BENCH / "scenes"


def _load_module(name: str):
    if name in sys.modules:
        return sys.modules[name]
    sys.path.insert(0, str(BENCH))
    try:
        spec = importlib.util.spec_from_file_location(name, BENCH / f"{name}.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
        return module
    finally:
        sys.path.remove(str(BENCH))


objects = _load_module("objects")
make_scenes = _load_module("make_scenes")

PAPER = {"hammer": 0.10, "pan": 0.16, "candy-bar": 0.16, "microphone": 0.10, "level": 0.51, "wrench": 0.12,
         "tissue-box": 0.80, "cereal": 0.12, "can": 0.10, "caliper": 0.18, "dispenser": 0.25, "remote": 0.23}
FILES = sorted(SCENE_DIR.glob("*.json"))


def test_twelve_scene_files() -> None:
    assert len(FILES) == 12
    names = [f.stem for f in FILES]
    assert sum(n.startswith("rearrange-") for n in names) == 6
    assert sum(n.startswith("random-") for n in names) == 6


@pytest.mark.parametrize("path", FILES, ids=[f.stem for f in FILES])
def test_scene_parses_with_paper_mass(path: Path) -> None:
    spec = load_scene(path)
    doc = json.loads(path.read_text())
    assert spec.name == doc["name"] == path.stem
    name = spec.object.name
    assert path.stem.split("-", 1)[1] == name
    assert math.isclose(spec.object.mass, PAPER[name], abs_tol=1e-9)
    assert math.isclose(sum(p["mass"] for p in doc["object"]["parts"]), PAPER[name], abs_tol=1e-9)
    top = doc["table"]["size"][2]
    assert 0.72 <= top <= 0.75
    for key in ("start", "goal"):
        pose = doc["object"][key]
        assert pose["xyz"][2] == top and pose["rpy"][:2] == [0.0, 0.0]
    assert 2 <= len(doc["obstacles"]) <= 3
    assert all(o["shape"] in ("box", "cylinder") for o in doc["obstacles"])
    assert math.isclose(spec.gripper.max_holding_torque, objects.max_holding_torque(name))


def test_twelve_distinct_objects() -> None:
    names = [load_scene(f).object.name for f in FILES]
    assert sorted(names) == sorted(PAPER)


@pytest.mark.parametrize("name", sorted(PAPER))
def test_objects(name: str) -> None:
    obj = objects.make_object(name)
    assert obj["name"] == name
    assert math.isclose(sum(p["mass"] for p in obj["parts"]), PAPER[name], abs_tol=1e-12)
    # the origin lies on the bottom face: the lowest part touches z = 0, none goes below
    bottoms = []
    for p in obj["parts"]:
        z = p["pose"]["xyz"][2]
        if p["shape"] == "box":
            half = p["size"][2] / 2
        elif p["shape"] == "sphere" or abs(p["pose"]["rpy"][1]) > 1e-9:
            half = p["radius"]
        else:
            half = p["length"] / 2
        bottoms.append(z - half)
        # graspable somewhere: some horizontal extent within the 10 cm opening
        widths = ([p["size"][0], p["size"][1]] if p["shape"] == "box" else [2 * p["radius"]])
        assert min(widths) < 0.10, p
    assert min(bottoms) == pytest.approx(0.0, abs=1e-12)
    assert min(bottoms) >= -1e-12
    # the limit is m·g·d with d in 1.5..3 cm
    lever = objects.max_holding_torque(name) / (PAPER[name] * 9.81)
    assert 0.0149 <= lever <= 0.0301


def test_center_of_mass_matches_regrasp() -> None:
    for f in FILES:
        spec = load_scene(f)
        doc = json.loads(f.read_text())
        np.testing.assert_allclose(true_center_of_mass(spec.object), objects.center_of_mass(doc["object"]), atol=1e-9)


def test_heavy_parts_make_the_com_off_centre() -> None:
    """The hammer's head, the pan's body and the microphone's head pull the COM their way."""
    assert objects.center_of_mass(objects.hammer())[0] > 0.07
    assert objects.center_of_mass(objects.microphone())[0] > 0.04
    assert objects.center_of_mass(objects.pan())[0] < 0.03


def test_generator_is_deterministic(tmp_path: Path) -> None:
    make_scenes.write(tmp_path, seed=0)
    written = sorted(tmp_path.glob("*.json"))
    assert [p.name for p in written] == [p.name for p in FILES]
    for mine, stored in zip(written, FILES):
        assert mine.read_bytes() == stored.read_bytes(), mine.name
    again = tmp_path / "again"
    make_scenes.write(again, seed=0)
    assert all((again / p.name).read_bytes() == p.read_bytes() for p in written)


def test_other_seed_differs(tmp_path: Path) -> None:
    a = make_scenes.generate(seed=1)
    b = make_scenes.generate(seed=1)
    assert a == b
    assert a != make_scenes.generate(seed=0)
