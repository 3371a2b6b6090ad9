"""Did the camera see the whole object? Occlusion by the scene's known obstacles.

The object model extrudes what the camera saw down to the table; it cannot know what
an obstacle hid. When the visible object runs into a region the camera could not see
because an obstacle stood in the way (a board over a hammer's head, a box in front of a
bottle), the object may go on there, and nothing predicted from the cloud, grasps or
the centre of mass, can be trusted to lift it. `occlusion` finds that border: around the
completed footprint, table-level and object-level points are tested against the camera
by ray casting on the known scene (table and obstacles, never the object's truth); a
ring point whose ray meets an obstacle first is hidden, and hidden points touching the
footprint mean the view is partial.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy import ndimage

from ..geometry import Transform
from .object_model import ObjectModel
from .camera import TABLE_LABEL, cast_first, scene_mesh
from ..specs import SceneSpec

__all__ = ["Occlusion", "occlusion", "PARTIAL_MIN_M"]

PARTIAL_MIN_M = 0.02
"""A view is partial when at least this much of the footprint's border (m) lies against
space an obstacle hid from the camera: a handle that runs under a board shows as a
short hidden border (its width) on a long outline, so the length counts, not the share;
a hidden cell or two at a corner is noise."""
RING_CELLS = 2
"""How far outside the footprint (in grid cells) the border is tested."""


@dataclass(frozen=True, kw_only=True, eq=False)
class Occlusion:
    """The border of the object's footprint that an obstacle hid.

    `hidden_fraction` is the share of border points hidden, `hidden_length_m` roughly
    how long that border is, `occluders` the obstacles in the way, `direction_xy` the
    unit vector (world) from the hidden border toward the visible object: sliding the
    object that way brings what was hidden out from behind the occluder.
    """

    hidden_fraction: float
    hidden_length_m: float
    occluders: tuple[str, ...]
    direction_xy: np.ndarray
    hidden_points: np.ndarray

    @property
    def partial(self) -> bool:
        return self.hidden_length_m >= PARTIAL_MIN_M

    def describe(self) -> str:
        who = ", ".join(self.occluders) if self.occluders else "an obstacle"
        return (f"{who} hides the object's surroundings along {100 * self.hidden_length_m:.0f} cm of its visible "
                f"outline ({100 * self.hidden_fraction:.0f} %): the object may go on behind it")


def occlusion(spec: SceneSpec, model: ObjectModel, camera_pose: Transform) -> Occlusion:
    """Which border of the perceived object's footprint the known obstacles hid from the
    camera at `camera_pose` (world, optical frame)."""
    shape = model.completed
    inside = shape.heights_m > 0
    padded = np.pad(inside, RING_CELLS + 1)
    ring = ndimage.binary_dilation(padded, iterations=RING_CELLS) & ~padded
    ii, jj = np.nonzero(ring)
    if not len(ii):
        return Occlusion(hidden_fraction=0.0, hidden_length_m=0.0, occluders=(), direction_xy=np.zeros(2),
                         hidden_points=np.zeros((0, 3)))
    off = RING_CELLS + 1
    cx, cy = shape.cell_m
    local_xy = np.column_stack([(ii - off + 0.5) * cx, (jj - off + 0.5) * cy])
    # the height the object would have there: its nearest visible column's
    _, (ni, nj) = ndimage.distance_transform_edt(~padded, return_indices=True)
    near_h = np.pad(shape.heights_m, off)[ni[ii, jj], nj[ii, jj]]
    points = []
    for z in (np.full(len(ii), 0.004), np.maximum(near_h, 0.004)):
        points.append(shape.to_world(np.column_stack([local_xy, z])))
    env = scene_mesh(_without_object(spec), spec.object.start)
    eye = np.asarray(camera_pose, dtype=float)[:3, 3]
    hidden = np.zeros(len(ii), bool)
    who: set[int] = set()
    for target in points:
        ray = target - eye
        length = np.linalg.norm(ray, axis=1)
        tri, dist = cast_first(env.mesh, eye, ray / length[:, None])
        blocked = (tri >= 0) & (dist < length - 0.01)
        labels = np.where(tri >= 0, env.face_labels[np.maximum(tri, 0)], TABLE_LABEL)
        by_obstacle = blocked & (labels >= 0)
        hidden |= by_obstacle
        who.update(int(k) for k in labels[by_obstacle])
    border = len(ii)
    # ring cells along the outline, per unit length: one cell per cell edge, RING_CELLS deep
    length = float(hidden.sum()) * math.sqrt(cx * cy) / RING_CELLS
    hidden_world = points[0][hidden]
    if hidden.any():
        centre = shape.to_world(np.array([[*(np.array(inside.shape) * [cx, cy] / 2), 0.0]]))[0]
        away = centre[:2] - hidden_world[:, :2].mean(axis=0)
        norm = float(np.linalg.norm(away))
        direction = away / norm if norm > 1e-9 else np.zeros(2)
    else:
        direction = np.zeros(2)
    names = tuple(sorted(spec.obstacles[k].name for k in who))
    return Occlusion(hidden_fraction=float(hidden.mean()) if border else 0.0, hidden_length_m=length,
                     occluders=names, direction_xy=direction, hidden_points=hidden_world)


def _without_object(spec: SceneSpec) -> SceneSpec:
    return replace(spec, object=replace(spec.object, parts=()))
