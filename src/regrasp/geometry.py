"""Rigid transforms as 4x4 homogeneous matrices, and the pose conventions of FORMATS.md.

A pose in a file is ``{"xyz": [...], "rpy": [...]}`` (URDF fixed-axis X, then Y, then Z,
so ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``) or ``{"xyz": [...], "quat": [x, y, z, w]}``.
In code every pose is a float64 4x4 matrix: numpy composes them with ``@`` and nothing
has to remember which rotation convention a tuple is in.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence

import numpy as np

from .errors import InvalidArgumentError

Transform = np.ndarray  # (4, 4) float64, homogeneous


def rpy_to_matrix(rpy: Sequence[float]) -> np.ndarray:
    """Rotation matrix of URDF roll-pitch-yaw (fixed axes X, Y, Z)."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def matrix_to_rpy(rot: np.ndarray) -> np.ndarray:
    """URDF roll-pitch-yaw of a rotation matrix; at pitch = ±π/2 roll is set to 0.

    Pitch comes from ``atan2(sin, cos)``, not ``asin``: near ±π/2 `asin` loses half the
    digits, and a pose written as rpy must read back as the same matrix (to ~1e-15).
    """
    rot = np.asarray(rot, dtype=float)
    cp = math.hypot(rot[0, 0], rot[1, 0])
    pitch = math.atan2(-rot[2, 0], cp)
    if cp < 1e-12:  # gimbal lock: only roll - yaw (or roll + yaw) is defined
        return np.array([0.0, pitch, math.atan2(-rot[0, 1], rot[1, 1])])
    roll = math.atan2(rot[2, 1], rot[2, 2])
    yaw = math.atan2(rot[1, 0], rot[0, 0])
    return np.array([roll, pitch, yaw])


def quat_to_matrix(quat: Sequence[float]) -> np.ndarray:
    """Rotation matrix of a quaternion ``[x, y, z, w]`` (normalised first)."""
    x, y, z, w = (float(v) for v in quat)
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if n == 0.0:
        raise ValueError("quaternion has zero norm")
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quat(rot: np.ndarray) -> np.ndarray:
    """Quaternion ``[x, y, z, w]`` with ``w >= 0`` of a rotation matrix."""
    m = np.asarray(rot, dtype=float)
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2]) * 2
        q = [0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif m[1, 1] > m[2, 2]:
        s = math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2]) * 2
        q = [(m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1]) * 2
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s, (m[1, 0] - m[0, 1]) / s]
    q = np.array(q)
    q /= np.linalg.norm(q)
    return -q if q[3] < 0 else q


def make_transform(xyz: Sequence[float] = (0.0, 0.0, 0.0), rot: np.ndarray | None = None) -> Transform:
    """Homogeneous transform from a translation and an optional 3x3 rotation."""
    t = np.eye(4)
    if rot is not None:
        t[:3, :3] = rot
    t[:3, 3] = np.asarray(xyz, dtype=float)
    return t


def pose_from_xyz_rpy(xyz: Sequence[float], rpy: Sequence[float]) -> Transform:
    return make_transform(xyz, rpy_to_matrix(rpy))


def pose_from_xyz_quat(xyz: Sequence[float], quat: Sequence[float]) -> Transform:
    return make_transform(xyz, quat_to_matrix(quat))


def pose_to_dict(t: Transform) -> dict[str, list[float]]:
    """The file form ``{"xyz", "rpy"}`` of a transform (rpy per URDF)."""
    return {"xyz": [float(v) for v in t[:3, 3]], "rpy": [float(v) for v in matrix_to_rpy(t[:3, :3])]}


def invert(t: Transform) -> Transform:
    """Inverse of a rigid transform, without a general matrix inverse."""
    out = np.eye(4)
    rt = t[:3, :3].T
    out[:3, :3] = rt
    out[:3, 3] = -rt @ t[:3, 3]
    return out


def rotation_angle(rot: np.ndarray) -> float:
    """Angle (rad) of a rotation matrix, robust near 0 and π."""
    c = (np.trace(rot) - 1.0) / 2.0
    return float(math.acos(max(-1.0, min(1.0, c))))


def yaw_of(t: Transform) -> float:
    """Heading (rad) of a transform's x axis projected on the world xy plane."""
    return float(math.atan2(t[1, 0], t[0, 0]))


def wrap_angle(a: float) -> float:
    """Angle wrapped to [-π, π)."""
    return float((a + math.pi) % (2 * math.pi) - math.pi)


RIGID_TOL = 1e-6
"""How far a rotation block may be from orthonormal (max |RᵀR - I|), and the bottom row
from ``[0, 0, 0, 1]``: poses from files and from Pinocchio are rigid to ~1e-15, so this
only refuses shears and scales, never rounding."""


def real_array(value: object, name: str) -> np.ndarray:
    """`value` as a float64 array, refusing what numpy would silently coerce.

    numpy turns a complex array into its real part (with a warning), strings into the
    numbers they spell and booleans into 0/1; each of those is a caller's mistake, so
    only integer and floating-point data pass.
    """
    try:
        arr = np.asarray(value)
        if arr.dtype == object:  # mixed Python values: each must be a real number itself
            if not all(isinstance(x, numbers.Real) and not isinstance(x, (bool, np.bool_)) for x in arr.flat):
                raise TypeError("it holds values that are not real numbers")
            arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError) as exc:
        raise InvalidArgumentError(name, f"is not an array of real numbers ({exc})", value=value) from None
    if arr.dtype.kind not in "iuf":
        raise InvalidArgumentError(name, f"must hold real numbers, not {arr.dtype} data", value=arr.dtype.name)
    try:
        return np.asarray(arr, dtype=np.float64)
    except OverflowError:  # integers beyond float64
        raise InvalidArgumentError(name, "holds integers too large for float64", value=value) from None


def check_transform(value: object, name: str) -> Transform:
    """A finite, rigid 4x4 homogeneous transform as a fresh float64 array.

    The one check every pose argument of the library goes through: real data, shape
    (4, 4), finite, a proper rotation (orthonormal, det +1) and bottom row [0, 0, 0, 1].
    Raises `InvalidArgumentError` naming `name` otherwise.
    """
    arr = np.array(real_array(value, name), dtype=np.float64)
    if arr.shape != (4, 4):
        raise InvalidArgumentError(name, "must be a 4x4 homogeneous transform", value=arr.shape)
    if not np.all(np.isfinite(arr)):
        raise InvalidArgumentError(name, "must be finite (a transform holds NaN or infinity)")
    rot = arr[:3, :3]
    err = float(np.max(np.abs(rot.T @ rot - np.eye(3))))
    if not err <= RIGID_TOL or not np.linalg.det(rot) > 0:
        raise InvalidArgumentError(name, f"is not rigid: its rotation must be orthonormal with det +1 "
                                   f"(|RᵀR - I| = {err:.3g}, allowed <= {RIGID_TOL:g})")
    if not np.max(np.abs(arr[3] - (0.0, 0.0, 0.0, 1.0))) <= RIGID_TOL:
        raise InvalidArgumentError(name, "bottom row must be [0, 0, 0, 1]", value=arr[3].tolist())
    return arr


def readonly_transform(value: object, name: str) -> Transform:
    """`check_transform`'s answer made read-only: a pose a frozen record keeps."""
    arr = check_transform(value, name)
    arr.setflags(write=False)
    return arr


def finite_array(value: object, name: str, shape: tuple[int | None, ...]) -> np.ndarray:
    """A read-only float64 copy of `value`, checked for shape (None = any) and finiteness."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(name, f"is not a numeric array ({exc})") from None
    if arr.ndim != len(shape) or any(s is not None and s != d for s, d in zip(shape, arr.shape, strict=True)):
        want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
        raise InvalidArgumentError(name, f"must have shape {want}", value=arr.shape)
    if not np.all(np.isfinite(arr)):
        raise InvalidArgumentError(name, "contains NaN or infinite values")
    arr.setflags(write=False)
    return arr
