"""Foliations of the regrasp problem and their manifold constraints."""

from .constraints import ConstraintKind, ManifoldConstraint, UserConstraint, object_width_along

__all__ = ["ConstraintKind", "ManifoldConstraint", "UserConstraint", "object_width_along"]
