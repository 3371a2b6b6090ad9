"""Seeded dataset of partial head-camera views of procedural objects with their true COMs.

One sample: draw an object (`objects.make_object`), a table height, a pose on the table
(position in front of the robot, any yaw) and a head-camera eye near the Fetch's; render
the depth image with the library's own camera (`perception.camera.simulate_depth_camera`, the
object segment only as the planner gets it); complete it on the table and express it
canonically (`features.canonical_view`); the label is the true COM as an offset from
the uniform centroid in that frame (m). Sample `i` of a split depends only on
(seed, split, i), so any subset regenerates bit for bit.

Each view also carries `label_draws_m`: the offsets the same visible shape would have
with `HIDDEN_DRAWS` other draws of its hidden materials and contents (draw 0 is the
object actually rendered). Their spread is what the view cannot tell; training aims at
their geometric median, which no shape-only predictor can beat on expected distance,
and the benchmark reports the error of that ideal answer beside the network's.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from ..errors import InvalidArgumentError
from ..geometry import pose_from_xyz_rpy
from ..perception import table_plane_from_spec, true_center_of_mass
from ..perception.camera import OBJECT_LABEL, DepthCamera, default_camera_pose, simulate_depth_camera
from ..specs import GripperSpec, ObjectSpec, RobotSpec, SceneSpec, TableSpec
from .features import N_POINTS, canonical_view
from .objects import FAMILIES, HELD_OUT_FAMILIES, HELD_OUT_SIZE, TRAIN_FAMILIES, TRAIN_SIZE, make_object

log = logging.getLogger(__name__)

__all__ = ["FETCH_HEAD_EYE", "Dataset", "Sample", "geometric_median", "make_dataset", "make_sample", "view_scene"]

FETCH_HEAD_EYE = (0.1638, 0.0, 1.3609)
"""World position (m) of the Fetch head camera at the sample scenes' `q_init` (from FK)."""

SPLITS = {"train": 0, "val": 1, "held-out": 2}
HIDDEN_DRAWS = 32
"""Hidden-material draws per view (`Sample.label_draws_m`)."""
CROP_PX = 320
"""Side (px) of the central crop rendered first (see `_render`)."""


@dataclass(frozen=True, eq=False)
class Sample:
    """One view: network input (N,3), label offset (3,) in m, the offsets (HIDDEN_DRAWS, 3)
    of the same shape under other hidden materials (row 0 is `label_m`), and what it came from."""

    points: np.ndarray
    label_m: np.ndarray
    label_draws_m: np.ndarray
    family: str
    uniform: bool
    spec: SceneSpec


@dataclass(frozen=True, eq=False)
class Dataset:
    """Stacked samples: points (S,N,3) float64, labels (S,3) m, label draws (S,D,3) m,
    families (S,), uniform (S,)."""

    points: np.ndarray
    labels_m: np.ndarray
    label_draws_m: np.ndarray
    families: np.ndarray
    uniform: np.ndarray


def view_scene(obj: ObjectSpec, rng: np.random.Generator) -> SceneSpec:
    """A scene with `obj` at a random pose on a table of random height in front of the Fetch."""
    top = float(rng.uniform(0.70, 0.78))
    table = TableSpec(size=(0.8, 1.4, top), pose=pose_from_xyz_rpy((float(rng.uniform(0.97, 1.03)), 0.0, top / 2),
                                                                   (0.0, 0.0, 0.0)))
    start = pose_from_xyz_rpy((float(rng.uniform(0.65, 1.08)), float(rng.uniform(-0.32, 0.32)), top),
                              (0.0, 0.0, float(rng.uniform(-math.pi, math.pi))))
    placed = ObjectSpec(name=obj.name, parts=obj.parts, friction=obj.friction, start=start)
    return SceneSpec(name=f"view-{obj.name}", robot=RobotSpec(name="fetch"), table=table, obstacles=(),
                     object=placed, gripper=GripperSpec(max_holding_torque=1.0))


def crop_camera(camera: DepthCamera, size_px: int) -> DepthCamera:
    """The central `size_px` square of `camera`: the very same pixel rays (same focal
    length), fewer of them. The camera looks at the object, so it is in the middle."""
    width, height = min(size_px, camera.width_px), min(size_px, camera.height_px)
    hfov = 2.0 * math.atan(0.5 * width / camera.focal_px)
    return DepthCamera(width_px=width, height_px=height, hfov_rad=hfov, min_range_m=camera.min_range_m,
                       max_range_m=camera.max_range_m, depth_noise_m=camera.depth_noise_m)


def _render(spec: SceneSpec, camera_pose: np.ndarray, rng: np.random.Generator, camera: DepthCamera):
    """The object's view through the central crop, or the whole image when the object
    reaches the crop's border (a rendering shortcut: the pixels are the camera's own)."""
    crop = crop_camera(camera, CROP_PX)
    state = rng.bit_generator.state
    obs = simulate_depth_camera(spec, camera_pose, rng, camera=crop)
    obj = obs.labels == OBJECT_LABEL
    if obj[0].any() or obj[-1].any() or obj[:, 0].any() or obj[:, -1].any():
        rng.bit_generator.state = state
        obs = simulate_depth_camera(spec, camera_pose, rng, camera=camera)
    return obs


def make_sample(seed: int, split: str, index: int, *, n_points: int = N_POINTS,
                camera: DepthCamera = DepthCamera()) -> Sample:
    """Sample `index` of `split` ("train", "val": training's families and sizes; "held-out":
    the held-out families and the larger sizes)."""
    if split not in SPLITS:
        raise InvalidArgumentError("split", f"must be one of {sorted(SPLITS)}", value=split)
    rng = np.random.default_rng([int(seed), SPLITS[split], int(index)])
    if split == "held-out":
        if rng.uniform() < 0.4:
            family = HELD_OUT_FAMILIES[int(rng.integers(len(HELD_OUT_FAMILIES)))]
            size = float(rng.uniform(*TRAIN_SIZE))
        else:
            family = TRAIN_FAMILIES[int(rng.integers(len(TRAIN_FAMILIES)))]
            size = float(rng.uniform(*HELD_OUT_SIZE))
    else:
        family = TRAIN_FAMILIES[int(rng.integers(len(TRAIN_FAMILIES)))]
        size = float(rng.uniform(*TRAIN_SIZE))
    def shape(k: int) -> tuple[ObjectSpec, bool]:
        return make_object(family, np.random.default_rng([int(seed), SPLITS[split], int(index), 1]), size,
                           hidden_rng=np.random.default_rng([int(seed), SPLITS[split], int(index), 2, k]))

    obj, uniform = shape(0)
    for _ in range(20):
        spec = view_scene(obj, rng)
        eye = np.asarray(FETCH_HEAD_EYE) + rng.uniform([-0.05, -0.05, -0.12], [0.05, 0.05, 0.08])
        start = spec.object.start
        obs = _render(spec, default_camera_pose(start[:3, 3], eye=eye), rng, camera)
        plane = table_plane_from_spec(spec.table)
        if int((plane.signed_distance(obs.object_cloud.points) > 0.002).sum()) >= 30:
            break
    else:  # pragma: no cover - every family is taller than the completion's floor
        raise InvalidArgumentError("family", "no visible view in 20 poses", value=family)
    view = canonical_view(obs.object_cloud, plane, n_points=n_points)
    draws = np.stack([view.to_canonical(start[:3, :3] @ true_center_of_mass(o) + start[:3, 3])
                      for o in [obj] + [shape(k)[0] for k in range(1, HIDDEN_DRAWS)]])
    return Sample(points=view.points, label_m=draws[0], label_draws_m=draws, family=family, uniform=uniform,
                  spec=spec)


def make_dataset(seed: int, split: str, count: int, *, start: int = 0, n_points: int = N_POINTS) -> Dataset:
    """Samples start .. start+count-1 of `split`, stacked."""
    if count < 0:
        raise InvalidArgumentError("count", "must be >= 0", value=count)
    samples = [make_sample(seed, split, i, n_points=n_points) for i in range(start, start + count)]
    if not samples:
        return Dataset(np.zeros((0, n_points, 3)), np.zeros((0, 3)), np.zeros((0, HIDDEN_DRAWS, 3)),
                       np.zeros(0, dtype="<U16"), np.zeros(0, bool))
    return Dataset(points=np.stack([s.points for s in samples]), labels_m=np.stack([s.label_m for s in samples]),
                   label_draws_m=np.stack([s.label_draws_m for s in samples]),
                   families=np.array([s.family for s in samples]), uniform=np.array([s.uniform for s in samples]))




def geometric_median(draws: np.ndarray, *, iterations: int = 64, eps_m: float = 1e-6) -> np.ndarray:
    """The point (..., 3) nearest on average, in Euclidean distance, to the draws (..., D, 3)
    (Weiszfeld's iteration from the mean): the best answer for a view whose hidden
    materials are those draws. When more than half the draws coincide (a box that is
    uniform more often than not) it is that point."""
    x = np.asarray(draws, dtype=np.float64)
    est = x.mean(axis=-2)
    for _ in range(iterations):
        dist = np.maximum(np.linalg.norm(x - est[..., None, :], axis=-1), eps_m)
        w = 1.0 / dist
        est = (w[..., None] * x).sum(axis=-2) / w.sum(axis=-1)[..., None]
    return est
