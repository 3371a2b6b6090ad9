"""Fixtures shared by the robot, kinematics and collision tests.

Models are built once per session (a Fetch takes ~0.3 s); each test makes its own
mutable workspaces (`model.createData()`, a `CollisionChecker`), as the library asks.
The shared scene and query files live in ``shared/`` beside the repository (CI checks
it out there); tests that need them skip with the reason when it is absent.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from regrasp.robots import RobotModel, build_fetch, build_panda

SHARED = Path(__file__).resolve().parents[2] / "shared"
NO_SHARED_REASON = f"shared scenes/queries not found at {SHARED} (CI checks shared/ out beside the repo)"

FORMATS_FETCH_JOINTS = (
    "torso_lift_joint", "shoulder_pan_joint", "shoulder_lift_joint", "upperarm_roll_joint",
    "elbow_flex_joint", "forearm_roll_joint", "wrist_flex_joint", "wrist_roll_joint",
)
"""The Fetch planning joints, in the order FORMATS.md gives them."""

FORMATS_TUCK = (0.3, 1.32, 1.40, -0.2, 1.72, 0.0, 1.66, 0.0)
"""FORMATS.md's default `q_init` for the Fetch (the tuck), in planning order."""


def shared_path(*parts: str) -> Path:
    """A file under shared/, or skip the calling test when shared/ is absent."""
    path = SHARED.joinpath(*parts)
    if not path.exists():
        pytest.skip(NO_SHARED_REASON if not SHARED.is_dir() else f"{path} is missing from shared/")
    return path


def shared_files(pattern: str) -> list[Path]:
    """Sorted shared files matching a glob under shared/ (empty when shared/ is absent)."""
    return sorted(SHARED.glob(pattern)) if SHARED.is_dir() else []


def file_params(files: list[Path]) -> list:
    """pytest params over files, named relative to shared/; one skipped param when none exist."""
    if not files:
        return [pytest.param(None, marks=pytest.mark.skip(reason=NO_SHARED_REASON))]
    return [pytest.param(f, id=str(f.relative_to(SHARED))) for f in files]


def uniform_configs(robot: RobotModel, n: int, seed: int) -> np.ndarray:
    """`n` planning vectors drawn uniformly within the joint limits by a seeded generator."""
    return np.random.default_rng(seed).uniform(robot.lower, robot.upper, size=(n, robot.nq))


@pytest.fixture(scope="session")
def fetch() -> RobotModel:
    return build_fetch()


@pytest.fixture(scope="session")
def panda() -> RobotModel:
    return build_panda()
