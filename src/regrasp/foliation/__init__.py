"""The foliation model of the regrasp problem: foliations, manifolds and their constraints,
and the intersections where the manifolds meet."""

from .constraints import ConstraintKind, ManifoldConstraint, UserConstraint, object_width_along
from .intersections import IntersectionSettings, sample_intersections
from .manifolds import ActionKind, Foliation, Manifold

__all__ = ["ActionKind", "ConstraintKind", "Foliation", "IntersectionSettings", "Manifold", "ManifoldConstraint",
           "UserConstraint", "object_width_along", "sample_intersections"]
