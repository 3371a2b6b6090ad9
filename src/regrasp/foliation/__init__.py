"""Foliations of the regrasp problem and their manifold constraints."""

from .constraints import ConstraintKind, ManifoldConstraint, UserConstraint, object_width_along
from .intersections import IntersectionSettings, sample_intersections
from .manifolds import Foliation, Manifold, ManifoldKind, build_foliations

__all__ = ["ConstraintKind", "Foliation", "IntersectionSettings", "Manifold", "ManifoldConstraint", "ManifoldKind",
           "UserConstraint", "build_foliations", "object_width_along", "sample_intersections"]
