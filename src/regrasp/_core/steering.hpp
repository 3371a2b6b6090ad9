// Single states and the pieces between them, on the manifold: Newton projection within
// the joint limits (and the support rule), uniform samples, and the local planner that
// joins two states by waypoints checked exactly as a path is checked. It knows no graph:
// the roadmap, the trees, the escapes and shortcutting are built on it.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "clearance.hpp"
#include "constraint.hpp"
#include "settings.hpp"
#include "world.hpp"

namespace regrasp {

class Steering {
 public:
  World* world;
  Constraint constraint;
  PlannerSettings settings;
  std::vector<double> lower, upper;
  int nq;
  std::mt19937_64 rng{0};          // seeded by each query: every random draw of the planner
  std::vector<double> scratch_;    // edge-check scratch
  Clearance clearance;             // states spared a check by a distance certificate

  Steering(World* w, const double* lo, const double* hi, const PlannerSettings& s)
      : world(w), settings(s), nq(w->chain.nq), clearance(w) {
    lower.assign(lo, lo + nq);
    upper.assign(hi, hi + nq);
  }

  double dist(const double* a, const double* b) const {
    double s = 0.0;
    for (int i = 0; i < nq; ++i) {
      const double d = a[i] - b[i];
      s += d * d;
    }
    return std::sqrt(s);
  }

  // ---------------------------------------------------------------- states
  std::vector<Tf> bodies_;
  std::vector<double> F_, J_;
  Eigen::MatrixXd JJt_;            // Newton scratch, sized once (the constraint's dim)
  Eigen::LDLT<Eigen::MatrixXd> ldlt_;
  Eigen::VectorXd y_, dq_;

  bool within_limits(const double* q) const {
    for (int i = 0; i < nq; ++i)
      if (q[i] < lower[i] || q[i] > upper[i]) return false;
    return true;
  }

  double residual(const double* q) {
    const int m = constraint.dim();
    if (m == 0) return 0.0;
    F_.resize(m);
    J_.resize((size_t)m * nq);
    if (!constraint.eval(world->chain, q, world->gripper, bodies_, F_.data(), J_.data()))
      return std::numeric_limits<double>::infinity();
    double s = 0.0;
    for (double f : F_) s += f * f;
    return std::sqrt(s);
  }

  // Newton: q <- q - J^T (J J^T + eps)^-1 F, clipped to the joint limits. On a slide with
  // support, the state it converges to must keep the predicted centre of mass over the
  // table top (inset): every sampled, interpolated, extended or escaping state comes here.
  bool project(double* q) {
    const int m = constraint.dim();
    if (m == 0) return within_limits(q);
    for (int it = 0; it <= settings.max_newton; ++it) {
      const double r = residual(q);
      if (!std::isfinite(r)) return false;
      if (r < settings.tolerance) return within_limits(q) && constraint.supported(bodies_);  // bodies_ are at q
      if (it == settings.max_newton) break;
      Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> J(J_.data(), m, nq);
      Eigen::Map<Eigen::VectorXd> F(F_.data(), m);
      JJt_.resize(m, m);  // no allocation once sized
      JJt_.noalias() = J * J.transpose();
      JJt_.diagonal().array() += 1e-10;
      ldlt_.compute(JJt_);
      y_.resize(m);
      y_ = ldlt_.solve(F);
      dq_.resize(nq);
      dq_.noalias() = J.transpose() * y_;
      for (int i = 0; i < nq; ++i) q[i] = std::min(std::max(q[i] - dq_(i), lower[i]), upper[i]);
    }
    return false;
  }

  // Whether `q` keeps the constraint's support rule (always true without one).
  // One state a path check checks on a densified segment: the waypoint ending piece
  // `piece` (step 0), or step `step` of the piece's `steps` at the check resolution.
  struct LineState {
    int piece, step, steps;
  };
  std::vector<double> line_ts_;        // each state's place on the segment, t in (0, 1]
  std::vector<LineState> line_states_;

  // The states a path check checks on the waypoints `out` after a, in order along the line.
  void line_states(const double* a, const std::vector<double>& out) {
    const int n = (int)out.size() / nq;
    line_ts_.clear();
    line_states_.clear();
    for (int k = 0; k < n; ++k) {
      const double* from = k == 0 ? a : &out[(size_t)(k - 1) * nq];
      const int steps = world->edge_steps(from, &out[(size_t)k * nq], settings.resolution_m);
      for (int j = 1; j < steps; ++j) {
        line_ts_.push_back((k + (double)j / steps) / n);
        line_states_.push_back({k, j, steps});
      }
      line_ts_.push_back((double)(k + 1) / n);
      line_states_.push_back({k, 0, 1});
    }
  }

  // The exact values of state `idx`, as World::edge_valid and the waypoint check compute them.
  void line_state(const double* a, const std::vector<double>& out, int idx, double* q) const {
    const LineState& s = line_states_[idx];
    const double* to = &out[(size_t)s.piece * nq];
    if (s.step == 0) {
      std::copy(to, to + nq, q);
      return;
    }
    const double* from = s.piece == 0 ? a : &out[(size_t)(s.piece - 1) * nq];
    const double t = (double)s.step / s.steps;
    for (int i = 0; i < nq; ++i) q[i] = from[i] + t * (to[i] - from[i]);
  }

  bool supported_at(const double* q) {
    if (!constraint.support || constraint.type != CONSTRAINT_SLIDE) return true;
    world->chain.forward(q, world->gripper, bodies_);
    return constraint.supported(bodies_);
  }

  // Support slack (m) at `q`: how far inside the inset table top the predicted COM lies.
  double support_slack_at(const double* q) {
    if (!constraint.support || constraint.type != CONSTRAINT_SLIDE) return std::numeric_limits<double>::infinity();
    world->chain.forward(q, world->gripper, bodies_);
    return constraint.support_slack(bodies_);
  }

  bool sample(std::vector<double>& q) {
    std::uniform_real_distribution<double> U(0.0, 1.0);
    q.resize(nq);
    for (int i = 0; i < nq; ++i) q[i] = lower[i] + U(rng) * (upper[i] - lower[i]);
    return project(q.data());
  }

  // ---------------------------------------------------------------- pieces between states
  // Waypoints of the straight segment a->b (excluding a, including b), <= max_step apart.
  void densify(const double* a, const double* b, std::vector<double>& out) const {
    double worst = 0.0;
    for (int i = 0; i < nq; ++i) worst = std::max(worst, std::abs(b[i] - a[i]));
    // counted in double and bounded before the cast: a tiny max_step or a huge joint range
    // must not wrap the count (a wrapped count once returned waypoints far apart)
    const double steps = std::ceil(worst / settings.max_step - 1e-12);
    if (!(steps <= kMaxSegmentSteps))
      throw std::invalid_argument("an edge needs " + std::to_string(steps) +
                                  " waypoints at this max_step (limit 2^24): max_step too small or edge too long");
    const int n = std::max(1, (int)steps);
    for (int k = 1; k <= n; ++k)
      for (int i = 0; i < nq; ++i) out.push_back(a[i] + (b[i] - a[i]) * k / n);
  }

  // The straight segment a->b as path waypoints (densify), checked as a path is checked:
  // every waypoint, and each piece between two at the check resolution (the states
  // World::edge_valid checks), so that a path the planner returns passes check_path on the
  // same states. All of them lie on the line a->b: they are checked as one line, coarse to
  // fine, where a distance certificate spares the states around each checked one.
  // The endpoint a is the caller's to check.
  bool free_segment(const double* a, const double* b, std::vector<double>& out) {
    out.clear();
    densify(a, b, out);
    line_states(a, out);
    return clearance.line_free(a, b, line_ts_, [&](int idx, double* q) { line_state(a, out, idx, q); });
  }

  // The longest free start of the straight segment a->b, as path waypoints: `out` keeps the
  // waypoints (densify) up to the last one that it and every state before it (as a path
  // check checks them) are free; returns false when none is. The states are walked in
  // order from a (the caller's to check), certificates sparing what they can.
  bool free_start(const double* a, const double* b, std::vector<double>& out) {
    out.clear();
    densify(a, b, out);
    line_states(a, out);
    const int first_hit = clearance.line_prefix(a, b, line_ts_, [&](int idx, double* q) { line_state(a, out, idx, q); });
    int kept = 0;  // waypoints wholly before the first colliding state
    for (int idx = 0; idx < first_hit; ++idx)
      if (line_states_[idx].step == 0) kept = line_states_[idx].piece + 1;
    out.resize((size_t)kept * nq);
    return kept > 0;
  }

  // Waypoints from a to b (excluding a, including b), each step <= max_step in every
  // joint, on the manifold and collision-checked. Returns false when the manifold path
  // strays, stalls or collides.
  bool steer(const double* a, const double* b, std::vector<double>& out, const TimePoint& deadline) {
    out.clear();
    bool cur_inside = false;  // cur lies inside the clearance certificate last computed
    std::vector<double> cur(a, a + nq), next(nq);
    if (constraint.dim() == 0) {
      // straight segment, densified for the max_step rule and checked as its pieces
      return free_segment(a, b, out);
    }
    double remaining = dist(a, b);
    int guard = 0;
    const int max_steps = (int)std::min(std::ceil(remaining / (0.25 * settings.interp_step)), kMaxSegmentSteps) + 20;
    while (true) {
      if (++guard > max_steps) return false;
      if ((guard & 7) == 0 && Clock::now() > deadline) return false;
      double d = dist(cur.data(), b);
      bool last = d <= settings.interp_step;
      double step = settings.interp_step;
      bool accepted = false;
      for (int tries = 0; tries < 4 && !accepted; ++tries) {
        const double t = last ? 1.0 : step / d;
        for (int i = 0; i < nq; ++i) next[i] = cur[i] + t * (b[i] - cur[i]);
        if (!project(next.data())) { step *= 0.5; last = false; continue; }
        const double moved = dist(cur.data(), next.data());
        double worst = 0.0;
        for (int i = 0; i < nq; ++i) worst = std::max(worst, std::abs(next[i] - cur[i]));
        if (moved > settings.stray_factor * std::max(step, 1e-9) && !last) { step *= 0.5; continue; }
        if (worst > settings.max_step) { step *= 0.5; last = false; continue; }
        accepted = true;
      }
      if (!accepted) return false;
      const double nd = dist(next.data(), b);
      if (!last && nd >= d - 1e-9) return false;  // no progress: the manifold bends away
      if (!(cur_inside && clearance.certified(next.data()))) {
        // next is checked; its certificate, bounded along the way still to go, spares the
        // piece from cur when cur lies inside it, and the next steps while they do
        if (!world->valid(next.data())) return false;
        clearance.direction(next.data(), b);
        const double ahead = std::max(nd, 1e-12);
        clearance.try_certify(next.data(), 1.0, std::min(1.0, settings.interp_step / ahead));
        cur_inside = clearance.certified(cur.data());
        if (!cur_inside && !clearance.edge_free(cur.data(), next.data(), settings.resolution_m)) return false;
      }
      out.insert(out.end(), next.begin(), next.end());
      cur = next;
      if (nd < 1e-9) break;
      if (last) {
        // projection of b landed elsewhere: only accept if it is b itself
        if (nd > 1e-6) return false;
        break;
      }
    }
    // snap the final waypoint exactly onto b
    for (int i = 0; i < nq; ++i) out[out.size() - nq + i] = b[i];
    return true;
  }
};

}  // namespace regrasp
