"""One exception hierarchy for the whole library.

Every error a user can cause is a `RegraspError`; input errors carry where the bad
value is (a JSON pointer for files, an argument name for calls) and what was allowed.
"""

from __future__ import annotations

from typing import Any


class RegraspError(Exception):
    """Base of every error regrasp raises on purpose."""


def _short(value: Any, limit: int = 80) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


class SceneError(RegraspError, ValueError):
    """A scene, query, plan or path document is invalid.

    `pointer` is the JSON pointer of the offending field (``/object/parts/1/mass``),
    `value` what was found there and `allowed` what would have been accepted.
    """

    def __init__(self, pointer: str, message: str, *, value: Any = None, allowed: str | None = None,
                 source: str | None = None) -> None:
        self.pointer = pointer or "/"
        self.value = value
        self.allowed = allowed
        self.source = source
        text = f"{self.pointer}: {message}"
        if value is not None:
            text += f" (got {_short(value)})"
        if allowed:
            text += f"; allowed: {allowed}"
        if source:
            text = f"{source}: {text}"
        super().__init__(text)


class RobotModelError(RegraspError):
    """A robot model cannot be built: unknown robot, missing joint or frame, bad URDF."""


class InvalidArgumentError(RegraspError, ValueError):
    """A function argument is out of its domain (wrong shape, NaN, outside limits)."""

    def __init__(self, name: str, message: str, *, value: Any = None) -> None:
        self.name = name
        self.value = value
        text = f"{name}: {message}"
        if value is not None:
            text += f" (got {_short(value)})"
        super().__init__(text)


class KinematicsError(RegraspError):
    """IK or a Cartesian path could not be solved within its limits."""
