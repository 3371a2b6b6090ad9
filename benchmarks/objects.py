"""The paper's twelve benchmark objects, built from primitives (FORMATS.md object dicts).

Each function returns ``{"name", "parts", "friction"}`` with the parts (boxes, cylinders,
spheres) in the object frame: x along the object's long axis, z up, the origin on the
bottom face (every object rests on its parts' lowest faces at z = 0). The total masses
are the paper's (kg); the split between parts follows the real object's density, so the
centre of mass sits where it does on the real thing (a hammer's steel head, a pan's
body, a microphone's head, a spray bottle's liquid, a remote's batteries...). Every part
is at most 10 cm across in some horizontal direction, so the Fetch's 10 cm parallel
gripper can close on it somewhere.

Holding limits (`HOLDING_LEVER_M`, `max_holding_torque`): a grasp is high-quality when the
gravitational torque about its closing axis, m·g·d (d the horizontal distance from the
centre of mass to the closing axis), is at most the gripper's limit. We set the limit per
object to ``m·g·d_max`` with a lever ``d_max`` of 1.5–3 cm: a grasp within a couple of
centimetres of the centre of mass line holds, most grasps on an elongated object (the
handle of a hammer or a pan, the ends of a level or a wrench) do not. Compact objects (can,
dispenser) get the shortest lever so that off-centre chords still count as low-quality;
the long, heavy level and tissue box get the longest so that more than a sliver of them is
high-quality.
"""

from __future__ import annotations

import math
from collections.abc import Callable

GRAVITY_M_S2 = 9.81
FRICTION = 0.6

#: The paper's masses (kg).
PAPER_MASSES_KG: dict[str, float] = {
    "hammer": 0.10, "pan": 0.16, "candy-bar": 0.16, "microphone": 0.10, "level": 0.51, "wrench": 0.12,
    "tissue-box": 0.80, "cereal": 0.12, "can": 0.10, "caliper": 0.18, "dispenser": 0.25, "remote": 0.23,
}

#: The largest lever (m) from the centre of mass to a high-quality grasp's closing axis.
HOLDING_LEVER_M: dict[str, float] = {
    "hammer": 0.02, "pan": 0.02, "candy-bar": 0.02, "microphone": 0.02, "level": 0.03, "wrench": 0.02,
    "tissue-box": 0.025, "cereal": 0.02, "can": 0.015, "caliper": 0.02, "dispenser": 0.015, "remote": 0.02,
}

_HALF_PI = math.pi / 2


def _pose(x: float = 0.0, y: float = 0.0, z: float = 0.0, rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> dict:
    return {"xyz": [x, y, z], "rpy": list(rpy)}


def box(size: tuple[float, float, float], mass: float, x: float = 0.0, y: float = 0.0,
        z: float | None = None) -> dict:
    """A box part; `z` is its centre height (default: resting on z = 0)."""
    return {"shape": "box", "size": list(size), "mass": mass,
            "pose": _pose(x, y, size[2] / 2 if z is None else z)}


def cylinder(radius: float, length: float, mass: float, x: float = 0.0, y: float = 0.0, z: float | None = None,
             *, lying: bool = False) -> dict:
    """A cylinder part, upright (axis z) or lying along x; `z` defaults to resting on z = 0."""
    if lying:
        return {"shape": "cylinder", "radius": radius, "length": length, "mass": mass,
                "pose": _pose(x, y, radius if z is None else z, (0.0, _HALF_PI, 0.0))}
    return {"shape": "cylinder", "radius": radius, "length": length, "mass": mass,
            "pose": _pose(x, y, length / 2 if z is None else z)}


def sphere(radius: float, mass: float, x: float = 0.0, y: float = 0.0, z: float | None = None) -> dict:
    return {"shape": "sphere", "radius": radius, "mass": mass, "pose": _pose(x, y, radius if z is None else z)}


def _object(name: str, parts: list[dict]) -> dict:
    total = sum(p["mass"] for p in parts)
    if abs(total - PAPER_MASSES_KG[name]) > 1e-9:  # pragma: no cover - a bug in this file
        raise AssertionError(f"{name}: parts weigh {total} kg, the paper says {PAPER_MASSES_KG[name]} kg")
    return {"name": name, "parts": parts, "friction": FRICTION}


# ---------------------------------------------------------------------------- objects

def hammer() -> dict:
    """Wooden handle (30 g) and a steel head (70 g) across its +x end: COM 3.75 cm from the head."""
    return _object("hammer", [
        box((0.22, 0.026, 0.026), 0.03, x=0.0),
        box((0.032, 0.095, 0.032), 0.07, x=0.126),
    ])


def pan() -> dict:
    """A small pan: body (8 cm across, 130 g) at the origin, a light handle (30 g) along +x."""
    return _object("pan", [
        cylinder(0.04, 0.04, 0.13),
        box((0.15, 0.022, 0.014), 0.03, x=0.115, z=0.033),
    ])


def candy_bar() -> dict:
    """A large chocolate bar: dense and uniform, centre of mass at its centre."""
    return _object("candy-bar", [box((0.20, 0.06, 0.022), 0.16)])


def microphone() -> dict:
    """A handheld microphone lying down: handle (40 g) along x, heavy head with its
    capsule and grille (60 g) at +x."""
    return _object("microphone", [
        cylinder(0.018, 0.15, 0.04, lying=True),
        sphere(0.025, 0.06, x=0.095),
    ])


def level() -> dict:
    """A 40 cm aluminium spirit level (450 g) with rubber end caps (20 g each) and a vial block
    (20 g) on top at its centre: symmetric, COM at the centre."""
    return _object("level", [
        box((0.40, 0.028, 0.06), 0.45),
        box((0.02, 0.032, 0.064), 0.02, x=-0.21),
        box((0.02, 0.032, 0.064), 0.02, x=0.21),
        box((0.06, 0.02, 0.012), 0.02, z=0.066),
    ])


def wrench() -> dict:
    """A large combination wrench (2.2 cm thick, as modelled for the 10 cm gripper): shaft (50 g), open-end head (50 g) at +x, ring end (20 g) at -x."""
    return _object("wrench", [
        box((0.15, 0.022, 0.022), 0.05),
        box((0.045, 0.052, 0.024), 0.05, x=0.0975),
        cylinder(0.02, 0.022, 0.02, x=-0.095),
    ])


def tissue_box() -> dict:
    """A full tissue box, 22 x 8.5 x 10 cm; half used: the tissues left (uniform, 800 g in all)
    sit in the -x half, so its COM is off-centre."""
    return _object("tissue-box", [
        box((0.22, 0.085, 0.10), 0.30),
        box((0.11, 0.083, 0.096), 0.50, x=-0.055, z=0.049),
    ])


def cereal() -> dict:
    """A small cereal box standing up, 16 x 5.5 x 22 cm: the cereal settled in the bottom
    (90 g), the rest of the box (30 g) above."""
    return _object("cereal", [
        box((0.16, 0.055, 0.12), 0.09),
        box((0.16, 0.055, 0.10), 0.03, z=0.17),
    ])


def can() -> dict:
    """A soda can, upright and uniform (6.6 cm across)."""
    return _object("can", [cylinder(0.033, 0.122, 0.10)])


def caliper() -> dict:
    """A steel vernier caliper lying flat (its slider 2.6 cm thick): beam (60 g) along x, fixed jaws (50 g) at -x reaching
    toward -y, the slider with its display and jaws (70 g) next to them."""
    return _object("caliper", [
        box((0.22, 0.02, 0.022), 0.06),
        box((0.022, 0.07, 0.022), 0.05, x=-0.099, y=-0.025),
        box((0.05, 0.06, 0.026), 0.07, x=-0.05, y=-0.01),
    ])


def dispenser() -> dict:
    """A soap dispenser: bottle with the liquid (200 g), the pump head's stem (20 g) on top and
    its nozzle (30 g) reaching toward +x."""
    return _object("dispenser", [
        cylinder(0.035, 0.14, 0.20),
        cylinder(0.012, 0.04, 0.02, z=0.16),
        box((0.06, 0.018, 0.018), 0.03, x=0.025, z=0.171),
    ])


def remote() -> dict:
    """A TV remote: case and board (150 g) and the batteries (80 g) in its -x end."""
    return _object("remote", [
        box((0.20, 0.05, 0.025), 0.15),
        box((0.06, 0.035, 0.012), 0.08, x=-0.065, z=0.008),
    ])


OBJECTS: dict[str, Callable[[], dict]] = {
    "hammer": hammer, "pan": pan, "candy-bar": candy_bar, "microphone": microphone, "level": level,
    "wrench": wrench, "tissue-box": tissue_box, "cereal": cereal, "can": can, "caliper": caliper,
    "dispenser": dispenser, "remote": remote,
}


def make_object(name: str) -> dict:
    """The object dict of `name` (a key of `OBJECTS`)."""
    return OBJECTS[name]()


def center_of_mass(obj: dict) -> list[float]:
    """The object's centre of mass (object frame, m): the parts' centres weighted by mass
    (every primitive here is symmetric about its pose)."""
    m = sum(p["mass"] for p in obj["parts"])
    return [sum(p["mass"] * p["pose"]["xyz"][i] for p in obj["parts"]) / m for i in range(3)]


def max_holding_torque(name: str) -> float:
    """The gripper's holding limit for `name` (N·m): m·g·`HOLDING_LEVER_M[name]`, rounded to 0.1 mN·m."""
    return round(PAPER_MASSES_KG[name] * GRAVITY_M_S2 * HOLDING_LEVER_M[name], 5)
