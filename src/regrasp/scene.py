"""`Scene`: the immutable models of one problem (robot, table, obstacles, object).

A scene is built once from a scene or query file and shared; everything mutable lives in
the workspaces it makes: `make_data()` for kinematics, `make_checker()` for collision.
Two planners in two threads each make their own.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pinocchio as pin

from .collision import DEFAULT_RESOLUTION_M, CollisionChecker, Situation, built_checker
from .errors import InvalidArgumentError
from .robots import RobotModel, load_robot
from .specs import GripperSpec, ObjectSpec, Obstacle, QuerySpec, SceneSpec, TableSpec


@dataclass(frozen=True, kw_only=True, eq=False)
class Scene:
    """Robot, environment and (optionally) the object to manipulate."""

    name: str
    robot: RobotModel
    table: TableSpec | None
    obstacles: tuple[Obstacle, ...]
    object: ObjectSpec | None = None
    gripper: GripperSpec | None = None
    q_init: np.ndarray | None = None
    spec: SceneSpec | None = None

    # ---- construction
    @classmethod
    def from_spec(cls, spec: SceneSpec, robot: RobotModel | None = None) -> "Scene":
        robot = robot or load_robot(spec.robot)
        q_init = robot.q_default.copy()
        q_init.setflags(write=False)
        return cls(name=spec.name, robot=robot, table=spec.table, obstacles=tuple(spec.obstacles),
                   object=spec.object, gripper=spec.gripper, q_init=q_init, spec=spec)

    @classmethod
    def from_query(cls, query: QuerySpec, robot: RobotModel | None = None) -> "Scene":
        robot = robot or load_robot(query.robot)
        held = query.constraint.object if query.constraint is not None else None
        return cls(name=query.name, robot=robot, table=query.table, obstacles=tuple(query.obstacles),
                   object=held, q_init=robot.q_default.copy())

    @classmethod
    def load(cls, path: str | Path) -> "Scene":
        """A scene from a `regrasp.scene/1` file."""
        from .io import load_scene  # noqa: PLC0415 - io imports specs only

        return cls.from_spec(load_scene(path))

    def with_object(self, obj: ObjectSpec) -> "Scene":
        """The same scene with another model of its object (the perceived one, for
        planning); `spec` still holds the file's truth, for checkers and simulators."""
        return replace(self, object=obj)

    # ---- workspaces
    def make_data(self) -> pin.Data:
        """A kinematics workspace for this scene's robot."""
        return self.robot.model.createData()

    def make_checker(self, *, resolution_m: float = DEFAULT_RESOLUTION_M, place_object: bool = True) -> CollisionChecker:
        """A collision checker for this scene; the object (if any) rests at its start pose."""
        checker = built_checker(self.robot, self.table, self.obstacles, resolution_m=resolution_m)
        if self.object is not None and self.object.parts:  # an observed object has no parts to check
            checker.set_object(self.object.parts, self.object.name)
            if place_object and self.object.start is not None:
                checker.place_object(self.object.start)
            else:
                checker.remove_object()
        checker.set_situation(Situation.FREE)
        return checker

    def robot_base_xy(self) -> np.ndarray:
        """World xy of the robot's first movable joint (the Fetch torso; the arm's root)."""
        data = self.make_data()
        import pinocchio as pin  # noqa: PLC0415

        pin.forwardKinematics(self.robot.model, data, self.robot.configuration(self.q_init))
        return np.array(data.oMi[1].translation[:2])

    def joint_vector(self, values: Mapping[str, float] | Sequence[float], name: str = "q") -> np.ndarray:
        """A planning vector from a joint map or a full vector (see `RobotModel.vector_from`)."""
        return self.robot.vector_from(values, name)

    def check_q_init(self) -> list[str]:
        """Problems with `q_init`: outside the joint limits or in collision (empty when valid)."""
        problems = []
        q = self.q_init if self.q_init is not None else self.robot.q_default
        try:
            self.robot.check_vector(q, "q_init")
        except InvalidArgumentError as exc:
            problems.append(str(exc))
        checker = self.make_checker()
        problems += [f"{c.kind} contact {c.first} / {c.second}" for c in checker.contacts(q)]
        return problems
