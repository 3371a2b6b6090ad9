"""The foliation model of the regrasp problem: foliations, manifolds, the motions between
them, and the constraints a motion on a manifold keeps.

The package's top level is that vocabulary alone (the plan's segments import it, and the
compiled core imports the plan); the intersections where the manifolds meet are sampled
by `regrasp.foliation.intersections`.
"""

from .constraints import ConstraintKind, ManifoldConstraint, UserConstraint, object_width_along
from .manifolds import ActionKind, Foliation, Manifold

__all__ = ["ActionKind", "ConstraintKind", "Foliation", "Manifold", "ManifoldConstraint", "UserConstraint",
           "object_width_along"]
