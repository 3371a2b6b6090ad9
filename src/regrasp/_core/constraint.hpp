// The manifold a query plans on: the equations F(q) = 0 that hold the object's height
// and/or tilt, their Jacobian for Newton's projection, and a slide's support rule. Kept
// apart from the planner because it is pure geometry on the chain: no roadmap, no search.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "world.hpp"

namespace regrasp {

enum ConstraintType : int { CONSTRAINT_NONE = 0, CONSTRAINT_SLIDE = 1, CONSTRAINT_UPRIGHT = 2, CONSTRAINT_USER = 3 };

// A user constraint evaluated outside (Python): fills F (m) and J (m x nq, row-major); returns 0 on success.
typedef int (*UserConstraintFn)(void* ctx, const double* q, double* F, double* J);

// The held object's height and/or tilt fixed: F(q) = [z - z0, (R u)_x, (R u)_y] for slide,
// [(R u)_x, (R u)_y] for upright, where R is the object's world rotation and u the world
// up axis seen in the object frame on the manifold (so R u = z-hat there).
//
// A slide is a push across the table, which carries the object's weight: with `support`
// set, a state of the manifold is admitted only when the object's predicted centre of mass
// (`com_object`, object frame) lies over a rectangle of the table top (centre, unit axis
// (cos, sin) of its first side, half sizes), the top already inset by the caller's margin.
// This is an inequality, not an equation: Newton projects onto F = 0, and `supported`
// accepts or refuses the state it lands on.
struct Constraint {
  int type = CONSTRAINT_NONE;
  int body = 0;      // chain body the object rides on
  Tf body_object;    // object frame in that body
  double z0 = 0.0;   // slide: object-frame origin height (m)
  Vec3 u = Vec3::UnitZ();
  int user_dim = 0;
  UserConstraintFn user_fn = nullptr;
  void* user_ctx = nullptr;
  bool support = false;
  Vec3 com_object = Vec3::Zero();
  double support_cx = 0.0, support_cy = 0.0;  // rectangle centre (world xy, m)
  double support_ax = 1.0, support_ay = 0.0;  // unit direction of its first side
  double support_hx = 0.0, support_hy = 0.0;  // half sizes (m)
  mutable std::vector<double> full_;          // frame Jacobian scratch (6 x nq), kept between calls

  int dim() const {
    switch (type) {
      case CONSTRAINT_SLIDE: return 3;
      case CONSTRAINT_UPRIGHT: return 2;
      case CONSTRAINT_USER: return user_dim;
      default: return 0;
    }
  }

  // How far (m) the predicted centre of mass lies inside the support rectangle at the body
  // poses `bodies` (negative: outside by that much along the worse side). +inf without support.
  double support_slack(const std::vector<Tf>& bodies) const {
    if (!support || type != CONSTRAINT_SLIDE) return std::numeric_limits<double>::infinity();
    const Tf obj = bodies[body] * body_object;
    const Vec3 c = obj.R * com_object + obj.p;
    const double dx = c.x() - support_cx, dy = c.y() - support_cy;
    const double along = dx * support_ax + dy * support_ay;
    const double across = -dx * support_ay + dy * support_ax;
    return std::min(support_hx - std::abs(along), support_hy - std::abs(across));
  }

  bool supported(const std::vector<Tf>& bodies) const { return support_slack(bodies) >= 0.0; }

  // F (dim) and J (dim x nq row-major). Returns false if a user callback failed.
  bool eval(const Chain& chain, const double* q, double gripper, std::vector<Tf>& bodies, double* F, double* J) const {
    if (type == CONSTRAINT_USER) return user_fn(user_ctx, q, F, J) == 0;
    if (type == CONSTRAINT_NONE) return true;
    chain.forward(q, gripper, bodies);
    const Tf obj = bodies[body] * body_object;
    const Vec3 w = obj.R * u;
    const int nq = chain.nq;
    if ((int)full_.size() != 6 * nq) full_.assign(6 * nq, 0.0);  // once per planner, not per Newton step
    chain.point_jacobian(bodies, body, obj.p, full_.data());
    const double* full = full_.data();
    int row = 0;
    if (type == CONSTRAINT_SLIDE) {
      F[row] = obj.p.z() - z0;
      for (int i = 0; i < nq; ++i) J[row * nq + i] = full[2 * nq + i];
      ++row;
    }
    // d w = omega x w
    F[row] = w.x();
    F[row + 1] = w.y();
    for (int i = 0; i < nq; ++i) {
      const double ox = full[3 * nq + i], oy = full[4 * nq + i], oz = full[5 * nq + i];
      J[row * nq + i] = oy * w.z() - oz * w.y();
      J[(row + 1) * nq + i] = oz * w.x() - ox * w.z();
    }
    return true;
  }
};

}  // namespace regrasp
