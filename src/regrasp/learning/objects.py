"""Procedural objects of the kinds people regrasp, built from parts of different materials.

Each family draws an object's dimensions and its parts' materials from a seeded
generator and returns an `ObjectSpec` (object frame: x along the long axis, z up, the
origin on the bottom face; every part rests on or above z = 0). A part's mass is its
material's density times its volume, so the centre of mass follows the materials: a
steel hammer head, an aluminium pan body, a wooden handle, a plastic shell.

`size` scales every dimension of a family. Training draws it from `TRAIN_SIZE`; the
held-out set draws it from `HELD_OUT_SIZE` (larger objects than training ever saw) and
also uses the families in `HELD_OUT_FAMILIES`, which training never sees at all.

Parts never overlap (a part's mass sits where its volume is), except the contents of a
box or bottle, which are modelled as a denser part inside a light shell: the shell's
own part then covers only the empty rest, so volumes still do not double count.

Two random streams: `rng` draws the shape (every dimension a camera could see) and
`hidden_rng` what no camera sees: the materials, a bottle's fill level, whether and
where a box's contents have settled. Re-running a family with the same shape stream
and other hidden streams gives the same outer shape with other masses; that is how the
dataset labels each view with the spread of centres of mass its shape allows
(`dataset.make_sample`), the part of the error no predictor that sees only the shape
can remove.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import InvalidArgumentError
from ..geometry import pose_from_xyz_rpy
from ..specs import Box, Cylinder, ObjectSpec, Part, Sphere

__all__ = [
    "FAMILIES",
    "HELD_OUT_FAMILIES",
    "HELD_OUT_SIZE",
    "MATERIALS",
    "TRAIN_FAMILIES",
    "TRAIN_SIZE",
    "make_object",
]

TRAIN_SIZE = (0.85, 1.10)
"""Range of the size factor training draws from."""
HELD_OUT_SIZE = (1.10, 1.25)
"""Range of the size factor of held-out objects: beyond anything training saw."""

#: Density ranges (kg/m³) of the materials; a draw is uniform within the range.
MATERIALS: dict[str, tuple[float, float]] = {
    "steel": (7750.0, 7950.0),
    "aluminium": (2650.0, 2750.0),
    "wood": (450.0, 850.0),
    "plastic": (900.0, 1400.0),
    "rubber": (1000.0, 1300.0),
    "fibreglass": (1700.0, 2000.0),
    "foam": (60.0, 200.0),
    "liquid": (950.0, 1050.0),
    "cardboard-fill": (120.0, 600.0),
}

_HALF_PI = math.pi / 2


@dataclass
class _Builder:
    """Collects parts with their densities; `rng` draws the visible shape, `hidden` the
    materials and contents."""

    rng: np.random.Generator
    hidden: np.random.Generator
    parts: list[Part]
    densities: list[float]

    def density(self, material: str, hollow: tuple[float, float] = (1.0, 1.0)) -> float:
        lo, hi = MATERIALS[material]
        return float(self.hidden.uniform(lo, hi) * self.hidden.uniform(*hollow))

    def hidden_u(self, lo: float, hi: float) -> float:
        """A draw of something the camera cannot see (a fill level, a contents split)."""
        return float(self.hidden.uniform(lo, hi))

    def box(self, size: tuple[float, float, float], rho: float, x: float = 0.0, y: float = 0.0,
            z: float | None = None) -> None:
        zc = size[2] / 2 if z is None else z
        self._add(Box(size=tuple(float(s) for s in size)), rho * size[0] * size[1] * size[2],
                  pose_from_xyz_rpy((x, y, zc), (0.0, 0.0, 0.0)), rho)

    def cylinder(self, radius: float, length: float, rho: float, x: float = 0.0, y: float = 0.0,
                 z: float | None = None, axis: str = "z") -> None:
        rpy = {"z": (0.0, 0.0, 0.0), "x": (0.0, _HALF_PI, 0.0), "y": (_HALF_PI, 0.0, 0.0)}[axis]
        zc = (length / 2 if axis == "z" else radius) if z is None else z
        self._add(Cylinder(radius=float(radius), length=float(length)), rho * math.pi * radius**2 * length,
                  pose_from_xyz_rpy((x, y, zc), rpy), rho)

    def sphere(self, radius: float, rho: float, x: float = 0.0, y: float = 0.0, z: float | None = None) -> None:
        self._add(Sphere(radius=float(radius)), rho * 4.0 / 3.0 * math.pi * radius**3,
                  pose_from_xyz_rpy((x, y, radius if z is None else z), (0.0, 0.0, 0.0)), rho)

    def _add(self, shape: Box | Cylinder | Sphere, mass: float, pose: np.ndarray, rho: float) -> None:
        self.parts.append(Part(shape=shape, mass=float(mass), pose=pose))
        self.densities.append(rho)

    def u(self, lo: float, hi: float) -> float:
        return float(self.rng.uniform(lo, hi))

    def pick(self, options: list[str], weights: list[float]) -> str:
        """A hidden choice (a material, a contents mode) with the given weights."""
        w = np.asarray(weights, dtype=float)
        return options[int(self.hidden.choice(len(options), p=w / w.sum()))]


# ----------------------------------------------------------------------------- families
# Each takes the builder and the size factor s and adds its parts.


def _hammer(b: _Builder, s: float) -> None:
    length, width, height = b.u(0.18, 0.30) * s, b.u(0.022, 0.032) * s, b.u(0.022, 0.034) * s
    head_x, head_y = b.u(0.025, 0.04) * s, b.u(0.08, 0.12) * s
    head_z = height + b.u(0.0, 0.008) * s
    head = b.density(b.pick(["steel", "rubber"], [0.9, 0.1]))  # soft-faced heads are the mallet's
    handle = b.density(b.pick(["wood", "fibreglass", "steel"], [0.6, 0.3, 0.1]))
    b.box((length, width, height), handle)
    b.box((head_x, head_y, head_z), head, x=0.5 * (length + head_x))


def _mallet(b: _Builder, s: float) -> None:
    radius, length = b.u(0.011, 0.016) * s, b.u(0.18, 0.28) * s
    head_r, head_len = b.u(0.025, 0.04) * s, b.u(0.08, 0.12) * s
    head = b.density(b.pick(["rubber", "wood", "steel"], [0.5, 0.3, 0.2]))
    handle = b.density(b.pick(["wood", "fibreglass", "plastic"], [0.6, 0.2, 0.2]))
    b.cylinder(radius, length, handle, axis="x")
    b.cylinder(head_r, head_len, head, x=0.5 * length + head_r, axis="y")


def _pan(b: _Builder, s: float) -> None:
    radius, height = b.u(0.05, 0.10) * s, b.u(0.03, 0.06) * s
    h_len, h_width, h_height = b.u(0.10, 0.18) * s, b.u(0.018, 0.03) * s, b.u(0.01, 0.02) * s
    body_material = b.pick(["steel", "aluminium"], [0.5, 0.5])
    body = b.density(body_material, (0.04, 0.12) if body_material == "steel" else (0.08, 0.3))
    handle = b.density(b.pick(["plastic", "wood", "steel"], [0.4, 0.3, 0.3]),
                       (0.5, 1.0))
    b.cylinder(radius, height, body)
    b.box((h_len, h_width, h_height), handle, x=radius + 0.5 * h_len, z=height - 0.5 * h_height)


def _wrench(b: _Builder, s: float) -> None:
    length, width, height = b.u(0.12, 0.22) * s, b.u(0.016, 0.026) * s, b.u(0.008, 0.016) * s
    head_x, head_y = b.u(0.03, 0.05) * s, b.u(0.04, 0.06) * s
    ring_r = b.u(0.014, 0.022) * s
    steel = b.density("steel")
    grip = b.density(b.pick(["steel", "plastic"], [0.7, 0.3]))  # a plastic-dipped shaft, sometimes
    b.box((length, width, height), grip)
    b.box((head_x, head_y, height), steel, x=0.5 * (length + head_x))
    b.cylinder(ring_r, height, steel, x=-0.5 * length - ring_r + 0.002 * s)


def _screwdriver(b: _Builder, s: float) -> None:
    h_r, h_len = b.u(0.012, 0.02) * s, b.u(0.08, 0.12) * s
    shaft_r, shaft_len = b.u(0.003, 0.005) * s, b.u(0.06, 0.15) * s
    handle = b.density(b.pick(["plastic", "wood"], [0.7, 0.3]), (0.6, 1.0))
    b.cylinder(h_r, h_len, handle, axis="x")
    b.cylinder(shaft_r, shaft_len, b.density("steel"), x=0.5 * (h_len + shaft_len), z=h_r, axis="x")


def _knife(b: _Builder, s: float) -> None:
    blade_len, blade_w, blade_t = b.u(0.10, 0.20) * s, b.u(0.02, 0.045) * s, b.u(0.004, 0.008) * s
    h_len, h_w, h_t = b.u(0.09, 0.13) * s, b.u(0.016, 0.026) * s, b.u(0.014, 0.022) * s
    handle = b.density(b.pick(["wood", "plastic", "steel"], [0.5, 0.4, 0.1]), (0.7, 1.0))
    b.box((h_len, h_w, h_t), handle)
    b.box((blade_len, blade_w, blade_t), b.density("steel"), x=0.5 * (h_len + blade_len))


def _brush(b: _Builder, s: float) -> None:
    head_x, head_y, head_z = b.u(0.06, 0.10) * s, b.u(0.04, 0.065) * s, b.u(0.015, 0.025) * s
    bristle_z = b.u(0.015, 0.03) * s
    h_len, h_w, h_t = b.u(0.10, 0.16) * s, b.u(0.018, 0.028) * s, b.u(0.012, 0.02) * s
    block = b.density(b.pick(["wood", "plastic"], [0.6, 0.4]))
    b.box((head_x, head_y, head_z), block)
    b.box((head_x * 0.9, head_y * 0.9, bristle_z), b.density("plastic", (0.15, 0.35)), z=head_z + 0.5 * bristle_z)
    b.box((h_len, h_w, h_t), b.density(b.pick(["wood", "plastic"], [0.5, 0.5])), x=0.5 * (head_x + h_len))


def _spatula(b: _Builder, s: float) -> None:
    blade_x, blade_y, blade_t = b.u(0.07, 0.11) * s, b.u(0.06, 0.09) * s, b.u(0.004, 0.008) * s
    h_len, h_w, h_t = b.u(0.14, 0.22) * s, b.u(0.016, 0.026) * s, b.u(0.012, 0.02) * s
    blade = b.density(b.pick(["steel", "plastic"], [0.5, 0.5]))
    handle = b.density(b.pick(["wood", "plastic"], [0.5, 0.5]), (0.6, 1.0))
    b.box((blade_x, blade_y, blade_t), blade)
    b.box((h_len, h_w, h_t), handle, x=0.5 * (blade_x + h_len))


def _bottle(b: _Builder, s: float) -> None:
    radius, height = b.u(0.028, 0.045) * s, b.u(0.12, 0.22) * s
    neck_r, neck_len = radius * b.u(0.3, 0.5), b.u(0.02, 0.05) * s
    pump = b.rng.uniform() < 0.3  # a soap dispenser's pump: a nozzle reaching out sideways on top
    nozzle = (b.u(0.03, 0.06) * s, b.u(0.012, 0.02) * s, b.u(0.012, 0.02) * s)
    fill = b.pick(["full", "part"], [0.4, 0.6])
    level = 1.0 if fill == "full" else b.hidden_u(0.2, 0.95)
    shell = b.density("plastic", (0.03, 0.08))
    b.cylinder(radius, height * level, b.density("liquid", (0.4, 1.0)), z=0.5 * height * level)
    if level < 1.0:
        b.cylinder(radius, height * (1 - level), shell, z=height * level + 0.5 * height * (1 - level))
    b.cylinder(neck_r, neck_len, shell * 3, z=height + 0.5 * neck_len)
    if pump:
        b.box(nozzle, b.density("plastic", (0.3, 0.8)), x=0.5 * nozzle[0] + 0.5 * neck_r,
              z=height + neck_len + 0.5 * nozzle[2])


def _box(b: _Builder, s: float) -> None:
    sx, sy, sz = b.u(0.08, 0.22) * s, b.u(0.04, 0.09) * s, b.u(0.03, 0.22) * s
    rho = b.density("cardboard-fill")
    contents = b.pick(["uniform", "settled", "one-end"], [0.6, 0.2, 0.2])
    if contents == "settled":  # settled to the bottom (cereal): a denser lower part
        fill = b.hidden_u(0.3, 0.8)
        b.box((sx, sy, sz * fill), rho)
        b.box((sx, sy, sz * (1 - fill)), rho * b.hidden_u(0.15, 0.5), z=sz * fill + 0.5 * sz * (1 - fill))
    elif contents == "one-end":  # heavier at one end (a half-used tissue box, a remote's batteries)
        split = b.hidden_u(0.25, 0.6) * sx
        side = 1.0 if b.hidden_u(0.0, 1.0) < 0.5 else -1.0
        b.box((split, sy, sz), rho, x=side * 0.5 * (sx - split))
        b.box((sx - split, sy, sz), rho * b.hidden_u(0.2, 0.6), x=-side * 0.5 * split)
    else:
        b.box((sx, sy, sz), rho)


def _can(b: _Builder, s: float) -> None:
    radius, height = b.u(0.026, 0.045) * s, b.u(0.07, 0.16) * s
    b.cylinder(radius, height, b.density("liquid", (0.75, 1.0)))


def _microphone(b: _Builder, s: float) -> None:
    radius, length = b.u(0.014, 0.022) * s, b.u(0.11, 0.18) * s
    head_r = b.u(0.022, 0.032) * s
    head = b.density(b.pick(["steel", "aluminium", "plastic"], [0.5, 0.3, 0.2]), (0.1, 0.4))  # a grille, hollow
    handle = b.density(b.pick(["aluminium", "plastic"], [0.5, 0.5]), (0.2, 0.6))
    b.cylinder(radius, length, handle, axis="x")
    b.sphere(head_r, head, x=0.5 * length + head_r, z=head_r)


FAMILIES: dict[str, Callable[[_Builder, float], None]] = {
    "hammer": _hammer, "mallet": _mallet, "pan": _pan, "wrench": _wrench, "screwdriver": _screwdriver,
    "knife": _knife, "brush": _brush, "spatula": _spatula, "bottle": _bottle, "box": _box, "can": _can,
    "microphone": _microphone,
}
HELD_OUT_FAMILIES: tuple[str, ...] = ("mallet", "spatula")
"""Families training never sees."""
TRAIN_FAMILIES: tuple[str, ...] = tuple(f for f in FAMILIES if f not in HELD_OUT_FAMILIES)


def make_object(family: str, rng: np.random.Generator, size: float = 1.0, *,
                hidden_rng: np.random.Generator | None = None) -> tuple[ObjectSpec, bool]:
    """One object of `family`, its shape drawn from `rng` and its materials and contents
    from `hidden_rng` (default: `rng` too), scaled by `size`; and whether its density is
    uniform (every part of one density, to 2 %)."""
    if family not in FAMILIES:
        raise InvalidArgumentError("family", f"must be one of {sorted(FAMILIES)}", value=family)
    if not (math.isfinite(size) and 0.2 <= size <= 5.0):
        raise InvalidArgumentError("size", "must be a factor in [0.2, 5]", value=size)
    builder = _Builder(rng, rng if hidden_rng is None else hidden_rng, [], [])
    FAMILIES[family](builder, float(size))
    rho = np.asarray(builder.densities)
    uniform = bool(rho.max() <= 1.02 * rho.min())
    return ObjectSpec(name=family, parts=tuple(builder.parts), friction=0.6), uniform
