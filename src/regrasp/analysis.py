"""Grasp analysis of a scene: sense, predict grasps and the centre of mass, rank, place.

The planner sees the object only through the perception callables: a depth image from
the Fetch head camera (simulated from the scene's geometry), a `GraspPredictor` and a
`ComPredictor`. It may use the total mass (a robot can weigh an object); it never reads
the parts' true centre of mass, except through the explicitly named oracle predictor.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np

from .com_uncertainty import ComUncertaintySettings, reported_sigma, robust_high_quality, support_margin
from .deadline import Deadline
from .errors import InvalidArgumentError
from .geometry import Transform
from .grasps import contact_torques, holding_torques, is_high_quality, pad_contact_points
from .kinematics import frame_pose
from .learning.predictor import LearnedComPredictor
from .perception import (AntipodalGraspPredictor, AntipodalSettings, ComPredictor, DepthCamera, GraspPredictor, Grasps,
                         GripperGeometry, OracleComPredictor, Plane, PointCloud, TableCompletionComPredictor,
                         default_camera_pose, simulate_depth_camera, table_plane_from_spec,
                         true_center_of_mass, world_to_object)
from .perception.object_model import ObjectModel, ObjectModelSettings, build_object_model
from .placements import PlacementSettings, footprint_from_cloud, sample_placements
from .scene import Scene

log = logging.getLogger(__name__)

ComChoice = Literal["geometric", "oracle", "learned"]
CONTACT_CHUNK = 128
"""Grasps whose pad contacts are found between two deadline checks."""


@dataclass(frozen=True, kw_only=True)
class AnalysisSettings:
    """What the grasp analysis uses.

    com: "geometric" (the table-completed cloud's centroid), "learned" (that centroid
        corrected for uneven density by the shipped network,
        `regrasp.learning.LearnedComPredictor`) or "oracle" (the true centre of mass plus
        `oracle_sigma_m` of seeded Gaussian noise, for benchmarks).
    camera: the simulated depth camera.
    placements: placement sampling.
    grasps_ignore_obstacles: predict grasps on the object alone. A regrasp planner needs
        grasps that are blocked where the object lies now (they become free after a
        slide); obstacles are checked per placement, on the exact model, by the
        intersection sampling. False also rejects grasps against the observed clutter.
    contact_aware_quality: a grasp is high-quality only when the torque at the grasp
        origin (FORMATS.md's τ) and the torque at the point where its pads press on the
        table-completed cloud (`grasps.pad_contact_points`) are both within the limit.
        Grasps shifted along the fingers press away from their origin, and the object
        turns about where it is held; False classifies by FORMATS.md's τ alone.
    com_uncertainty: what a COM predictor's reported σ does (`regrasp.com_uncertainty`):
        it sets the placements' (and the planner's slides') support margin and makes the
        quality test cover a disc of COM positions. A predictor without σ changes nothing.
    """

    com: ComChoice = "geometric"
    oracle_sigma_m: float = 0.005
    grasps_ignore_obstacles: bool = True
    camera: DepthCamera = field(default_factory=DepthCamera)
    placements: PlacementSettings = field(default_factory=PlacementSettings)
    contact_aware_quality: bool = True
    object_model: ObjectModelSettings = field(default_factory=ObjectModelSettings)
    antipodal: AntipodalSettings | None = None
    """Settings of the default grasp predictor; None: `AntipodalSettings(friction=object.friction)`."""
    com_uncertainty: ComUncertaintySettings = field(default_factory=ComUncertaintySettings)

    def __post_init__(self) -> None:
        if self.com not in ("geometric", "oracle", "learned"):
            raise InvalidArgumentError("com", "must be 'geometric', 'learned' or 'oracle'", value=self.com)
        if not (np.isfinite(self.oracle_sigma_m) and self.oracle_sigma_m >= 0):
            raise InvalidArgumentError("oracle_sigma_m", "must be >= 0 m", value=self.oracle_sigma_m)
        if not isinstance(self.com_uncertainty, ComUncertaintySettings):
            raise InvalidArgumentError("com_uncertainty", "must be a ComUncertaintySettings",
                                       value=type(self.com_uncertainty).__name__)


@dataclass(frozen=True, kw_only=True, eq=False)
class GraspAnalysis:
    """The result: clouds, grasps (object frame), predicted COM, torques, placements.

    `torques` are FORMATS.md's τ (about the closing axis through the grasp origin) for
    the predicted COM; `high_quality` is the planner's verdict (see
    `AnalysisSettings.contact_aware_quality` and `com_uncertainty`).
    """

    camera_pose: Transform
    scene_cloud: PointCloud
    object_cloud: PointCloud
    object_model: ObjectModel
    table_plane: Plane
    grasps: Grasps
    com_object: np.ndarray
    mass_kg: float
    torques: np.ndarray
    high_quality: np.ndarray
    placements: tuple[Transform, ...]
    timings_s: dict[str, float]
    contact_torques: np.ndarray | None = None
    """(K,) τ at where the pads press (N·m; inf: a pad touches nothing), when contact-aware."""
    com_sigma_m: float | None = None
    """The COM predictor's own horizontal standard deviation (m), when it reports one
    (`LearnedComPredictor`: `last_estimate.horizontal_sigma_m`)."""
    com_disc_radius_m: float = 0.0
    """Radius (m) of the horizontal disc of COM positions over which every high-quality
    grasp's torque stays within the limit (0: the point estimate alone; see
    `regrasp.com_uncertainty`)."""
    support_margin_m: float | None = None
    """The slide support margin (m) the placements kept and the planner's slides keep:
    derived from `com_sigma_m` when there is one, else the configured margin."""

    @property
    def effective_torques(self) -> np.ndarray:
        """(K,) the torque the quality test used: the larger of τ and the contact torque
        (τ alone where the pads touch nothing on the cloud; such a grasp is low-quality)."""
        return effective_torques(self.torques, self.contact_torques)


def effective_torques(torques: np.ndarray, contact_tau: np.ndarray | None) -> np.ndarray:
    """(K,) the larger of τ and the contact torque per grasp (τ alone without contact torques
    or where the pads touch nothing)."""
    if contact_tau is None:
        return torques
    return np.where(np.isfinite(contact_tau), np.maximum(torques, contact_tau), torques)


def head_camera_pose(scene: Scene, target: np.ndarray, q: np.ndarray | None = None) -> Transform:
    """The head camera looking at `target`: its position from the robot's FK at `q`
    (default `q_init`; the Fetch head rides on the torso), its orientation pointed at the
    target as the head's pan-tilt would. Robots without a camera frame use a stand-in
    head above the base."""
    robot = scene.robot
    if robot.camera_frame is None:
        return default_camera_pose(target)
    eye = frame_pose(robot, scene.make_data(), scene.q_init if q is None else q, robot.camera_frame)[:3, 3]
    return default_camera_pose(target, eye=eye)


MIN_OBJECT_POINTS = 50
"""Fewest object points the analysis plans from (the cloud files' own minimum)."""


def observe(scene: Scene, rng: np.random.Generator, *, camera: DepthCamera = DepthCamera(),
            object_pose: Transform | None = None, q: np.ndarray | None = None) -> tuple[Transform, PointCloud, PointCloud]:
    """(camera pose, object cloud, scene cloud) of one look at the object.

    A scene with an `object.observation` hands over what its camera saw. Otherwise the
    head camera is simulated on the true parts, with the object at `object_pose`
    (default: its start) and the robot at `q` (default `q_init`), and only what a real
    sensor gives is kept: the points of the
    object's segment, not the mesh normals behind them. Both paths give the planner the
    same thing, points, from which it estimates everything else.
    """
    obj = scene.object
    pose = obj.start if object_pose is None else np.asarray(object_pose, dtype=float)
    if obj.observation is not None and object_pose is None:
        cloud = PointCloud(obj.observation.points, None, obj.observation.camera, pose)
        return obj.observation.camera, cloud, cloud
    if not obj.parts:
        raise InvalidArgumentError("object", "has neither parts to render nor an observation at this pose")
    camera_pose = head_camera_pose(scene, pose[:3, 3], q)
    view = simulate_depth_camera(scene.spec, camera_pose, rng, camera=camera, object_pose=pose)
    object_cloud = PointCloud(view.object_cloud.points, None, camera_pose, pose)
    scene_cloud = PointCloud(view.scene_cloud.points, None, camera_pose, None)
    return camera_pose, object_cloud, scene_cloud


def default_com_predictor(scene: Scene, settings: AnalysisSettings, rng: np.random.Generator) -> ComPredictor:
    """The COM predictor `settings.com` names, for this scene's object at its start."""
    obj = scene.object
    if settings.com == "oracle":
        if not obj.parts:
            raise InvalidArgumentError("com", "'oracle' reads the true centre of mass from the object's parts, "
                                       "and this scene gives only an observation", value=settings.com)
        true_world = obj.start[:3, :3] @ true_center_of_mass(obj) + obj.start[:3, 3]
        return OracleComPredictor(true_world, settings.oracle_sigma_m, rng=rng)
    if settings.com == "learned":
        return LearnedComPredictor()
    return TableCompletionComPredictor()


def analyze(scene: Scene, rng: np.random.Generator, *, settings: AnalysisSettings = AnalysisSettings(),
            grasp_predictor: GraspPredictor | None = None, com_predictor: ComPredictor | None = None,
            deadline: Deadline | None = None) -> GraspAnalysis:
    """Run the perception pipeline on a scene with an object.

    `grasp_predictor` / `com_predictor` default to the geometric ones (or the oracle COM
    when `settings.com == "oracle"`); pass your own callables to plug in learned models.
    `deadline`: checked between the steps (sensing, grasps, centre of mass, contact
    torques, placements); `DeadlineExceeded` names the step that was still to run.
    Every step's effort is fixed, so the result never depends on the clock.
    """
    deadline = deadline if deadline is not None else Deadline()
    if scene.object is None or scene.spec is None or scene.object.start is None:
        raise InvalidArgumentError("scene", "grasp analysis needs a scene file with an object at a start pose")
    if not isinstance(rng, np.random.Generator):
        raise InvalidArgumentError("rng", "must be a numpy.random.Generator", value=type(rng).__name__)
    timings: dict[str, float] = {}
    obj = scene.object
    start = obj.start

    deadline.check("perception (sensing)")
    t = time.perf_counter()
    camera_pose, object_cloud, scene_cloud = observe(scene, rng, camera=settings.camera)
    timings["sensing_s"] = time.perf_counter() - t
    if len(object_cloud.points) < MIN_OBJECT_POINTS:
        raise InvalidArgumentError("object", f"the head camera sees only {len(object_cloud.points)} "
                                   f"points of the object (at least {MIN_OBJECT_POINTS} are needed): it is hidden "
                                   "or out of view")
    plane = table_plane_from_spec(scene.table)
    t = time.perf_counter()
    model = build_object_model(object_cloud, plane, start, name=obj.name, mass_kg=obj.mass, friction=obj.friction,
                               goal=obj.goal, settings=settings.object_model)
    timings["object_model_s"] = time.perf_counter() - t

    deadline.check("perception (grasp prediction)")
    t = time.perf_counter()
    antipodal = settings.antipodal or AntipodalSettings(friction=obj.friction)
    predictor = grasp_predictor or AntipodalGraspPredictor(settings=antipodal, table_plane=plane,
                                                           seed=int(rng.integers(2**31)))
    scene_for_grasps = object_cloud if settings.grasps_ignore_obstacles else scene_cloud
    grasps = predictor(scene_for_grasps, object_cloud)
    timings["grasps_s"] = time.perf_counter() - t

    deadline.check("perception (centre of mass)")
    t = time.perf_counter()
    com_predictor = com_predictor or default_com_predictor(scene, settings, rng)
    com_world = np.asarray(com_predictor(object_cloud, plane), dtype=float)
    com_sigma = reported_sigma(com_predictor)
    if com_world.shape != (3,) or not np.all(np.isfinite(com_world)):
        raise InvalidArgumentError("com_predictor", "must return a finite (3,) world point", value=com_world)
    com_object = world_to_object(com_world, start)
    timings["com_s"] = time.perf_counter() - t

    torques = holding_torques(grasps.poses, com_object, obj.mass)
    high = is_high_quality(torques, scene.gripper.max_holding_torque)
    contact_tau = None
    if settings.contact_aware_quality and len(grasps.poses):
        deadline.check("perception (contact torques)")
        t = time.perf_counter()
        surface_world = model.completed.surface()[0]
        surface = (surface_world - start[:3, 3]) @ start[:3, :3]
        gripper = getattr(predictor, "gripper", None)  # the pads the predictor planned for, else the Fetch's
        gripper = gripper if isinstance(gripper, GripperGeometry) else None
        pads = []
        for k0 in range(0, len(grasps.poses), CONTACT_CHUNK):  # per grasp: the same result in chunks
            deadline.check(f"perception (contact torques, {k0} of {len(grasps.poses)} grasps)")
            pads.append(pad_contact_points(grasps.poses[k0:k0 + CONTACT_CHUNK], surface, gripper))
        contact_tau = contact_torques(grasps.poses, np.concatenate(pads), com_object, obj.mass)
        high &= is_high_quality(np.minimum(contact_tau, 1e300), scene.gripper.max_holding_torque)
        timings["contact_s"] = time.perf_counter() - t
    # an uncertain COM: high-quality only where the torque holds over its disc of likely positions
    high, disc_radius = robust_high_quality(grasps.poses, effective_torques(torques, contact_tau), high, obj.mass,
                                            scene.gripper.max_holding_torque, com_sigma, settings.com_uncertainty)
    margin = support_margin(com_sigma, settings.placements.com_margin_m, settings.com_uncertainty)

    deadline.check("perception (placements)")
    t = time.perf_counter()
    footprint = footprint_from_cloud(object_cloud, plane)
    placement_settings = (settings.placements if margin == settings.placements.com_margin_m
                          else replace(settings.placements, com_margin_m=margin))
    placements = sample_placements(scene.spec, footprint, rng, settings=placement_settings, com_object=com_object)
    timings["placements_s"] = time.perf_counter() - t
    log.info("grasp analysis: %d grasps (%d high-quality), COM %s (object frame), %d placements",
             len(grasps.poses), int(high.sum()), np.round(com_object, 4).tolist(), len(placements))
    if com_sigma is not None and settings.com_uncertainty.use_sigma:
        log.info("COM sigma %.4f m: quality over a %.4f m disc, support margin %.4f m", com_sigma, disc_radius, margin)
        if disc_radius < settings.com_uncertainty.quality_k * com_sigma:
            log.warning("%s: fewer than %d grasps hold over the %.3f m disc the COM sigma asks for; the %d most "
                        "robust are kept (they hold within %.3f m of the predicted COM): a lift may still swing",
                        obj.name, settings.com_uncertainty.min_high_quality,
                        settings.com_uncertainty.quality_k * com_sigma, int(high.sum()), disc_radius)
    return GraspAnalysis(camera_pose=camera_pose, scene_cloud=scene_cloud, object_cloud=object_cloud,
                         object_model=model, table_plane=plane, grasps=grasps,
                         com_object=com_object, mass_kg=obj.mass, torques=torques, high_quality=high,
                         placements=tuple(placements), timings_s=timings, contact_torques=contact_tau,
                         com_sigma_m=com_sigma, com_disc_radius_m=disc_radius, support_margin_m=margin)
