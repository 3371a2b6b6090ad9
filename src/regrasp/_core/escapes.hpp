// Cartesian escapes from a query end shut in a pocket (a pre-grasp inside a shelf): the
// grasp frame backs out along its approach axis and up, and the states hang on the end's
// tree. Kept apart because it is the one part that works in task space (the grasp
// frame's Jacobian), not in joint space.
#pragma once

#include <algorithm>
#include <cmath>
#include <vector>

#include "trees.hpp"

namespace regrasp {

class Escapes : public Trees {
 public:
  using Trees::Trees;

  // The end effector's grasp frame, for Cartesian escape motions (ee_body < 0: unknown).
  int ee_body = -1;
  Tf body_grasp;

  // A query end in a narrow pocket (a pre-grasp inside a shelf) is left most easily the
  // way the gripper came in. From `root`, move the grasp frame along a world direction in
  // small Cartesian steps (damped least squares on the position and approach-axis rows of
  // the frame Jacobian, joints at a limit held there, shorter steps near a singularity),
  // on the manifold, collision-checked, and hang the states on `tree` as a chain.
  void escape(Tree& tree, int root, const Vec3& direction, const TimePoint& deadline) {
    if (ee_body < 0 || settings.escape_distance_m <= 0.0) return;
    std::vector<double> cur(vertex(root), vertex(root) + nq), next(nq), full(6 * nq), buf, ahead;
    bool cur_inside = false;  // cur lies inside the clearance certificate last computed
    std::vector<Tf> bodies;
    std::vector<char> locked(nq);
    int last = root;
    std::vector<double> since(vertex(root), vertex(root) + nq);
    const int steps = (int)std::min(std::ceil(settings.escape_distance_m / settings.escape_step_m), kMaxSegmentSteps);
    Eigen::Matrix<double, 5, Eigen::Dynamic> J(5, nq), Jl(5, nq);  // sized once, not per step
    Eigen::VectorXd dq(nq);
    // Lazy (free space, lazy trees): only the states kept as tree vertices are checked, and
    // the pieces between them become lazy edges, checked when a route takes them. In a
    // pocket every step's check is a dear one (hulls overlap: mesh against mesh), and most
    // escapes are never part of the path.
    const bool lazy = settings.lazy_trees && constraint.dim() == 0;
    // cur becomes a tree vertex below `last`; false (lazy only): cur is not free
    auto keep = [&]() -> bool {
      if (buf.empty()) return true;
      int v;
      if (lazy) {
        buf.clear();
        if (!world->valid(cur.data())) return false;
        v = add_vertex(cur.data(), VALID, false);
        add_lazy_edge(last, v);
      } else {
        // the edge's waypoints are the very steps that were checked (the last one is cur)
        buf.resize(buf.size() - nq);
        v = add_vertex(cur.data(), VALID, false);
        add_valid_edge(last, v, buf);
        buf.clear();
      }
      tree.add(v, last, vertex(v), nq);
      last = v;
      since = cur;
      return true;
    };
    for (int k = 0; k < steps; ++k) {
      if (Clock::now() > deadline) break;
      world->chain.forward(cur.data(), world->gripper, bodies);
      const Tf g = bodies[ee_body] * body_grasp;
      world->chain.point_jacobian(bodies, ee_body, g.p, full.data());
      // the task: the grasp frame's origin moves along `direction` while its approach axis
      // (x) keeps its direction; the roll about that axis is free (5-D), so the arm keeps
      // some redundancy for the joints that sit at their limits
      const Vec3 e1 = g.R.col(1), e2 = g.R.col(2);
      for (int i = 0; i < nq; ++i) {
        for (int r = 0; r < 3; ++r) J(r, i) = full[r * nq + i];
        const Vec3 w(full[3 * nq + i], full[4 * nq + i], full[5 * nq + i]);
        J(3, i) = e1.dot(w);
        J(4, i) = e2.dot(w);
      }
      Eigen::Matrix<double, 5, 1> v;
      v.head<3>() = direction * settings.escape_step_m;
      v.tail<2>().setZero();
      // damped least squares; a joint the step would push past a limit is held there and
      // the step is solved again without it
      std::fill(locked.begin(), locked.end(), 0);
      for (int pass = 0; pass <= nq; ++pass) {
        Jl = J;
        for (int i = 0; i < nq; ++i)
          if (locked[i]) Jl.col(i).setZero();
        Eigen::Matrix<double, 5, 5> JJt = Jl * Jl.transpose();
        JJt.diagonal().array() += 1e-3;
        dq = Jl.transpose() * JJt.ldlt().solve(v);
        bool more = false;
        for (int i = 0; i < nq; ++i) {
          if (locked[i]) continue;
          const double x = cur[i] + dq(i);
          if (x < lower[i] || x > upper[i]) { locked[i] = 1; more = true; }
        }
        if (!more) break;
      }
      // near a singularity the joints would jump: take a shorter step instead
      double biggest = 0.0;
      for (int i = 0; i < nq; ++i) biggest = std::max(biggest, std::abs(dq(i)));
      const double scale = biggest > 0.5 * settings.max_step ? 0.5 * settings.max_step / biggest : 1.0;
      for (int i = 0; i < nq; ++i) next[i] = cur[i] + scale * dq(i);
      if (!within_limits(next.data())) break;
      if (!project(next.data())) break;
      double worst = 0.0;
      for (int i = 0; i < nq; ++i) worst = std::max(worst, std::abs(next[i] - cur[i]));
      if (worst > settings.max_step) break;  // a singularity: the joints jump
      // a checked step's certificate, bounded along the steps still to go (about the same
      // direction), spares the next steps while they stay inside it: the straight piece
      // between two states inside one certificate is free
      if (!lazy && !(cur_inside && clearance.certified(next.data()))) {
        if (!world->valid(next.data())) break;
        ahead.resize(nq);
        for (int i = 0; i < nq; ++i) ahead[i] = next[i] + (steps - 1 - k) * (next[i] - cur[i]);
        clearance.direction(next.data(), ahead.data());
        clearance.try_certify(next.data(), 1.0, 1.0 / std::max(steps - 1 - k, 1));
        cur_inside = clearance.certified(cur.data());
        if (!cur_inside && !clearance.edge_free(cur.data(), next.data(), settings.resolution_m)) break;
      }
      cur = next;
      buf.insert(buf.end(), cur.begin(), cur.end());
      // keep a tree vertex every max_step of joint motion
      double moved = 0.0;
      for (int i = 0; i < nq; ++i) moved = std::max(moved, std::abs(cur[i] - since[i]));
      if (moved >= settings.max_step && !keep()) break;
    }
    keep();  // and where the escape ended
  }

  void seed_escapes(Tree& tree, int root, const TimePoint& deadline) {
    if (ee_body < 0) return;
    std::vector<Tf> bodies;
    world->chain.forward(vertex(root), world->gripper, bodies);
    const Tf g = bodies[ee_body] * body_grasp;
    const Vec3 back = -g.R.col(0);  // out along the approach axis
    const Vec3 up = Vec3::UnitZ();
    const Vec3 dirs[3] = {back, up, (back + up).normalized()};
    for (const Vec3& d : dirs) {
      if (d.norm() < 0.5) continue;
      escape(tree, root, d.normalized(), deadline);
    }
  }
};

}  // namespace regrasp
