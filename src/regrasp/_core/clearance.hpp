// Clearance certificates: lower bounds on the distance between every pair of shapes the
// world checks, at one state, bound how far the robot (and a held object) may move before
// anything can touch; the states inside that bound need no collision check.
//
// Exact, not approximate. Every distance is a lower bound: the gap between the shapes'
// world AABBs, or Coal's distance between the convex hulls that contain the meshes (or
// the primitives themselves), less a slack far above GJK's tolerance. Every motion bound
// is an upper bound: World::reach bounds how far any point below a joint moves per unit of
// it, so a point of body B moves at most w[B] = sum over B's ancestor joints j of
// reach_j |dq_j|, and two shapes move relative to each other at most
// w[A] + w[B] - 2 w[C] (C their deepest common ancestor body: the joints above C move
// both rigidly together). A state q' with that bound below the pair's distance for every
// pair is free; the set of such states is convex (intersections of weighted-L1 balls), so
// the straight segment between two of them is free too.
//
// The states a path check checks (waypoints, and the pieces between them at the check
// resolution) are still each one free: either checked, as before, or inside a certificate.
#pragma once

#include <coal/distance.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "world.hpp"

namespace regrasp {

class Clearance {
 public:
  // Metres held back from every distance: far above Coal's GJK tolerance (1e-6), so a
  // state a certificate calls free is free to Coal's exact narrow phase as well.
  static constexpr double kSlack = 1e-4;
  // A certificate is computed only for a run of at least this many unchecked states: on
  // fewer, it costs about what it could spare.
  static constexpr int kMinSpan = 4;
  // Longest point travel (m) a certificate vouches for: beyond it, pairs farther apart
  // than this are settled by their AABB gap alone, and most pairs are.
  static constexpr double kMaxTravel = 0.2;

  explicit Clearance(World* w) : world_(w) {}

  long long certificates = 0;  // distance certificates computed (each: one FK and the near pairs' distances)

  // ---------------------------------------------------------------- straight lines
  // The interior states a + (k/n)(b - a), k = 1..n-1, at the check resolution, are all
  // free (the same states World::edge_valid checks; the ends are the caller's).
  bool edge_free(const double* a, const double* b, double resolution_m) {
    const int n = world_->edge_steps(a, b, resolution_m);
    ts_.clear();
    for (int k = 1; k < n; ++k) ts_.push_back((double)k / n);
    const int nq = world_->chain.nq;
    return line_free(a, b, ts_, [&](int k, double* q) {
      const double t = (double)(k + 1) / n;
      for (int i = 0; i < nq; ++i) q[i] = a[i] + t * (b[i] - a[i]);
    });
  }

  // The states `state(k, q)` writes (as for line_free), walked in order from `a` (free,
  // the caller's): the index of the first colliding one, or ts.size() when all are free.
  // The states inside a certificate are taken as free instead of checked.
  template <class State>
  int line_prefix(const double* a, const double* b, const std::vector<double>& ts, State state) {
    const int m = (int)ts.size();
    if (m == 0) return 0;
    direction(a, b);
    q_.resize(world_->chain.nq);
    const double grow = 1.0 + 1e-9;
    int k = 0;
    if (m >= kMinSpan) {
      world_->place(a);
      const double r = try_certify(a, ts[m - 1] * grow, ts[0]);
      while (k < m && ts[k] < r) ++k;
    }
    while (k < m) {
      state(k, q_.data());
      if (!world_->valid(q_.data())) return k;
      const int centre = k++;
      if (m - k >= kMinSpan) {
        const double r = try_certify(q_.data(), (ts[m - 1] - ts[centre]) * grow, ts[k] - ts[centre]);
        while (k < m && ts[k] - ts[centre] < r) ++k;
      }
    }
    return m;
  }

  // The states `state(k, q)` writes, k = 0..ts.size()-1, each at a + ts[k] (b - a) (ts
  // ascending in (0, 1]), are all free; `a` is free (the caller's). Checked coarse to fine
  // (bisection order), so a collision in the middle is found early, each checked state's
  // certificate sparing its neighbours. `state` gives the exact values a path check
  // would check; the certificates cover the line, far beyond the values' rounding.
  template <class State>
  bool line_free(const double* a, const double* b, const std::vector<double>& ts, State state) {
    const int m = (int)ts.size();
    if (m == 0) return true;
    const int nq = world_->chain.nq;
    direction(a, b);
    q_.resize(nq);
    int first = 0;
    if (m >= kMinSpan) {
      world_->place(a);
      const double r = try_certify(a, ts[m - 1] * (1.0 + 1e-9), ts[0]);
      while (first < m && ts[first] < r) ++first;
    }
    open_.clear();
    if (first < m) open_.emplace_back(first, m - 1);
    for (size_t head = 0; head < open_.size(); ++head) {  // FIFO: coarse to fine
      const int i = open_[head].first, j = open_[head].second;
      const int mid = (i + j) / 2;
      state(mid, q_.data());
      if (!world_->valid(q_.data())) return false;
      int lo = mid, hi = mid;
      if (j - i + 1 >= kMinSpan) {
        const double cap = std::max(ts[mid] - ts[i], ts[j] - ts[mid]) * (1.0 + 1e-9);
        double floor_t = cap;
        if (mid > i) floor_t = std::min(floor_t, ts[mid] - ts[mid - 1]);
        if (mid < j) floor_t = std::min(floor_t, ts[mid + 1] - ts[mid]);
        const double r = try_certify(q_.data(), cap, floor_t);
        while (lo > i && ts[mid] - ts[lo - 1] < r) --lo;
        while (hi < j && ts[hi + 1] - ts[mid] < r) ++hi;
      }
      if (lo > i) open_.emplace_back(i, lo - 1);
      if (hi < j) open_.emplace_back(hi + 1, j);
    }
    return true;
  }

  // ---------------------------------------------------------------- certificates
  // The certificate at q, which the world was last placed at (World::place or
  // World::valid), with the motion bounds taken along the last direction set (line_free,
  // line_prefix, or `direction`): returns r such that every q + t u, |t| < r, is free,
  // at most `cap_t`; 0 when r would be below `floor_t` (not worth keeping) or q is not
  // free. The distances it found stay for `certified`.
  double certify(const double* q, double cap_t, double floor_t) {
    ++certificates;
    refresh_pairs();
    const int nq = world_->chain.nq;
    cert_ok_ = false;
    cert_q_.assign(q, q + nq);
    cert_d_.resize(pairs_.size());
    const double fastest = w_.empty() ? 0.0 : *std::max_element(w_.begin(), w_.end());
    double best = fastest > 0.0 ? std::min(cap_t, kMaxTravel / fastest) : cap_t;
    if (best < floor_t) return 0.0;
    size_t limiting = first_pair_;
    // from the pair that ended or limited the last certificate: where one was close, the
    // next state mostly is too, and a failing certificate ends at its first failing pair
    const size_t np = pairs_.size();
    for (size_t step = 0; step < np; ++step) {
      const size_t p = (first_pair_ + step) % np;
      const Pair& pr = pairs_[p];
      const double rate = w_[pr.body_a] + w_[pr.body_b] - 2.0 * w_[pr.common];
      const double gap = aabb_gap(box_a(pr), box_b(pr)) - pr.margin - kSlack;
      if (gap >= best * rate) {  // far enough not to shorten the certificate
        cert_d_[p] = std::max(gap, 0.0);
        continue;
      }
      if (!(rate > 0.0)) {  // rigid along u: as free as the centre, which is free
        cert_d_[p] = 0.0;
        continue;
      }
      // the shapes' bounding boxes first (cheap, and most pairs end there), their hulls
      // only when the boxes are close enough to shorten the certificate
      double d = box_distance(pr) - pr.margin - kSlack;
      // the sphere covers, when they prove the pair as far as the certificate needs (the
      // pair does not shorten it), spare the hulls' GJK distance
      if (d < best * rate && world_->use_covers &&
          World::covers_apart(geom_a(pr), tf_a(pr), geom_b(pr), tf_b(pr), best * rate + pr.margin + kSlack))
        d = best * rate;
      if (d < best * rate) d = std::max(d, lower_distance(pr) - pr.margin - kSlack);
      if (!(d > 0.0)) {
        first_pair_ = p;
        return 0.0;
      }
      cert_d_[p] = d;
      if (d / rate < best) {
        best = d / rate;
        limiting = p;
      }
      if (best < floor_t) {
        first_pair_ = p;
        return 0.0;
      }
    }
    first_pair_ = limiting;
    cert_ok_ = true;
    return best;
  }

  // `certify`, unless a certificate failed just before: after a failure (the states
  // around are close to something) the next 1, 3, 7, 15 states (doubling with each
  // failure in a row, back to none after a success) are checked without one, since a
  // certificate there mostly costs a distance query and spares nothing.
  static constexpr int kMaxBackoff = 15;
  double try_certify(const double* q, double cap_t, double floor_t) {
    if (cooldown_ > 0) {
      --cooldown_;
      cert_ok_ = false;
      return 0.0;
    }
    const double r = certify(q, cap_t, floor_t);
    if (r > 0.0) {
      backoff_ = 0;
    } else {
      backoff_ = std::min(2 * backoff_ + 1, kMaxBackoff);
      cooldown_ = backoff_;
    }
    return r;
  }

  // Sets the direction u = b - a that `certify` bounds the motion along.
  void direction(const double* a, const double* b) {
    const int nq = world_->chain.nq;
    u_.resize(nq);
    for (int i = 0; i < nq; ++i) u_[i] = b[i] - a[i];
    body_rates(u_.data(), w_);
  }

  // Whether q lies inside the last certificate: then q is free, and so is the straight
  // segment from q to any other state inside it.
  bool certified(const double* q) {
    if (!cert_ok_) return false;
    const int nq = world_->chain.nq;
    du_.resize(nq);
    for (int i = 0; i < nq; ++i) du_[i] = q[i] - cert_q_[i];
    body_rates(du_.data(), w2_);
    for (size_t p = 0; p < pairs_.size(); ++p) {
      const Pair& pr = pairs_[p];
      if (w2_[pr.body_a] + w2_[pr.body_b] - 2.0 * w2_[pr.common] >= cert_d_[p]) return false;
    }
    return true;
  }

 private:
  // One pair the world checks: kind as in Contact (0 self, 1 robot-env, 2 robot-object,
  // 3 object-env), the two shapes' indices, the bodies that carry them (0: the world) and
  // their deepest common ancestor, and the distance they must keep (m).
  struct Pair {
    int kind, a, b;
    int body_a, body_b, common;
    double margin;
    int slot_a, slot_b;  // the pair as World::gjk_start names it (a self pair by its index)
  };

  // What the pair list depends on: rebuilt when any of it changes (a manifold's checker
  // sets the held object and the allowed contacts before planning).
  struct Signature {
    size_t robot = 0, env = 0, object = 0, self = 0;
    int object_mode = -1, attach_body = -1;
    bool fingers = false, table = false;
    std::vector<char> finger, env_skip, env_is_table;
    std::vector<const void*> shapes;  // every geometry's shape, robot, env, object
  };

  bool stale() const {
    const World& w = *world_;
    const Signature& s = sig_;
    return !built_ || s.robot != w.robot.size() || s.env != w.env.size() || s.object != w.object.size() ||
           s.self != w.self_pairs.size() || s.object_mode != w.object_mode || s.attach_body != w.attach_body ||
           s.fingers != w.fingers_touch_object || s.table != w.object_touch_table || s.finger != w.finger ||
           s.env_skip != w.robot_env_skip || s.env_is_table != w.env_is_table || !same_shapes(s.shapes);
  }

  bool same_shapes(const std::vector<const void*>& shapes) const {
    const World& w = *world_;
    size_t k = 0;
    for (const auto* gs : {&w.robot, &w.env, &w.object})
      for (const Geom& g : *gs)
        if (k >= shapes.size() || shapes[k++] != g.shape.get()) return false;
    return k == shapes.size();
  }

  Signature signature() const {
    const World& w = *world_;
    Signature s;
    s.robot = w.robot.size();
    s.env = w.env.size();
    s.object = w.object.size();
    s.self = w.self_pairs.size();
    s.object_mode = w.object_mode;
    s.attach_body = w.attach_body;
    s.fingers = w.fingers_touch_object;
    s.table = w.object_touch_table;
    s.finger = w.finger;
    s.env_skip = w.robot_env_skip;
    s.env_is_table = w.env_is_table;
    for (const auto* gs : {&w.robot, &w.env, &w.object})
      for (const Geom& g : *gs) s.shapes.push_back(g.shape.get());
    return s;
  }

  int common_ancestor(int a, int b) const {
    const Chain& c = world_->chain;
    for (int x = a; x > 0; x = c.joints[x].parent)
      if (c.is_ancestor(x, b) || x == b) return x;
    return 0;
  }

  // The pairs World::collides checks, in its order, less those that can never move
  // relative to each other (a static object and the environment).
  void refresh_pairs() {
    if (!stale()) return;
    const World& w = *world_;
    pairs_.clear();
    auto add = [&](int kind, int a, int b, int ba, int bb, double margin, int slot_a, int slot_b) {
      if (ba == bb) return;  // rigidly together (both the world, or the same body)
      pairs_.push_back(Pair{kind, a, b, ba, bb, common_ancestor(ba, bb), margin, slot_a, slot_b});
    };
    for (size_t i = 0; i < w.robot.size(); ++i) {
      if (w.robot_env_skip[i]) continue;
      for (size_t e = 0; e < w.env.size(); ++e) add(1, (int)i, (int)e, w.robot[i].body, 0, 0.0, (int)i, (int)e);
    }
    for (size_t sp = 0; sp < w.self_pairs.size(); ++sp) {
      const auto& pr = w.self_pairs[sp];
      add(0, pr.first, pr.second, w.robot[pr.first].body, w.robot[pr.second].body, 0.0, (int)sp, 0);
    }
    if (w.object_mode != OBJECT_NONE) {
      const int ob = w.object_mode == OBJECT_ATTACHED ? w.attach_body : 0;
      for (size_t k = 0; k < w.object.size(); ++k) {
        for (size_t i = 0; i < w.robot.size(); ++i) {
          if (w.fingers_touch_object && w.finger[i]) continue;
          add(2, (int)i, (int)k, w.robot[i].body, ob, 0.0, (int)i, (int)k);
        }
        for (size_t e = 0; e < w.env.size(); ++e) {
          if (w.object_touch_table && w.env_is_table[e]) continue;
          add(3, (int)k, (int)e, ob, 0, w.env_is_table[e] ? World::kLiftedTableClearance : 0.0, (int)k, (int)e);
        }
      }
    }
    sig_ = signature();
    first_pair_ = 0;
    built_ = true;
    cert_ok_ = false;
  }

  // Per body, how far its points move at most along u (World::reach per joint).
  void body_rates(const double* u, std::vector<double>& w) const {
    const Chain& c = world_->chain;
    const size_t nb = std::max<size_t>(c.joints.size(), 1);
    w.assign(nb, 0.0);
    for (size_t j = 1; j < c.joints.size(); ++j) {
      const Joint& jt = c.joints[j];
      w[j] = w[jt.parent] + (jt.qidx >= 0 ? world_->reach[jt.qidx] * std::abs(u[jt.qidx]) : 0.0);
    }
  }

  const Geom& geom_a(const Pair& p) const { return p.kind == 3 ? world_->object[p.a] : world_->robot[p.a]; }
  const Geom& geom_b(const Pair& p) const {
    return p.kind == 0 ? world_->robot[p.b] : (p.kind == 2 ? world_->object[p.b] : world_->env[p.b]);
  }
  const Tf& tf_a(const Pair& p) const { return p.kind == 3 ? world_->object_tf[p.a] : world_->robot_tf[p.a]; }
  const Tf& tf_b(const Pair& p) const {
    return p.kind == 0 ? world_->robot_tf[p.b] : (p.kind == 2 ? world_->object_tf[p.b] : world_->env[p.b].local);
  }
  const Aabb& box_a(const Pair& p) const { return p.kind == 3 ? world_->object_box[p.a] : world_->robot_box[p.a]; }
  const Aabb& box_b(const Pair& p) const {
    return p.kind == 0 ? world_->robot_box[p.b] : (p.kind == 2 ? world_->object_box[p.b] : world_->env_box[p.b]);
  }

  static double aabb_gap(const Aabb& x, const Aabb& y) {
    const Vec3 g = (y.lo - x.hi).cwiseMax(x.lo - y.hi).cwiseMax(0.0);
    return g.norm();
  }

  // A lower bound on the distance between the pair's shapes: between their convex hulls
  // where they have one (a mesh lies inside its hull), else, or when the hulls touch,
  // between the shapes themselves.
  double lower_distance(const Pair& p) const {
    const Geom& ga = geom_a(p);
    const Geom& gb = geom_b(p);
    const Tf& ta = tf_a(p);
    const Tf& tb = tf_b(p);
    const coal::Transform3s t1(ta.R, ta.p), t2(tb.R, tb.p);
    // started where the pair's last GJK run (a check's or a certificate's) ended
    World::PairMemo& start = world_->gjk_start(p.kind, p.slot_a, p.slot_b);
    auto between = [&](const coal::CollisionGeometry* x, const coal::CollisionGeometry* y) {
      coal::DistanceRequest req(false, false);  // no nearest points, no penetration depth (0 when touching)
      req.gjk_initial_guess = coal::GJKInitialGuess::CachedGuess;
      req.cached_gjk_guess = start.guess();
      req.cached_support_func_guess = start.hint;
      coal::DistanceResult res;
      coal::distance(x, t1, y, t2, req, res);
      start.ray = res.cached_gjk_guess;
      start.hint = res.cached_support_func_guess;
      return res.min_distance;
    };
    return between(ga.hull ? ga.hull.get() : ga.shape.get(), gb.hull ? gb.hull.get() : gb.shape.get());
  }

  // A lower bound on the pair's distance from their oriented bounding boxes (the
  // geometries' local AABBs, which contain them): the largest gap between the boxes'
  // projections on the 15 separating-axis candidates (a projection on a unit axis never
  // lengthens a distance). Cheap, and it settles most pairs a certificate looks at.
  double box_distance(const Pair& p) const {
    const Geom& ga = geom_a(p);
    const Geom& gb = geom_b(p);
    const Tf& ta = tf_a(p);
    const Tf& tb = tf_b(p);
    return obb_gap(ta.R * ga.c_local + ta.p, ta.R, ga.h_local, tb.R * gb.c_local + tb.p, tb.R, gb.h_local);
  }

  static double obb_gap(const Vec3& ca, const Mat3& Ra, const Vec3& ha, const Vec3& cb, const Mat3& Rb,
                        const Vec3& hb) {
    const Mat3 R = Ra.transpose() * Rb;        // b's axes in a's frame
    const Vec3 t = Ra.transpose() * (cb - ca);  // b's centre in a's frame
    const Mat3 A = R.cwiseAbs();
    double gap = 0.0;
    for (int i = 0; i < 3; ++i) gap = std::max(gap, std::abs(t(i)) - ha(i) - A.row(i).dot(hb));
    for (int j = 0; j < 3; ++j) gap = std::max(gap, std::abs(t.dot(R.col(j))) - A.col(j).dot(ha) - hb(j));
    for (int i = 0; i < 3; ++i) {
      const int i1 = (i + 1) % 3, i2 = (i + 2) % 3;
      for (int j = 0; j < 3; ++j) {
        const double norm2 = 1.0 - R(i, j) * R(i, j);  // |a_i x b_j|^2
        if (norm2 < 1e-12) continue;                  // (nearly) parallel: covered by the face axes
        const int j1 = (j + 1) % 3, j2 = (j + 2) % 3;
        const double ra = ha(i1) * A(i2, j) + ha(i2) * A(i1, j);
        const double rb = hb(j1) * A(i, j2) + hb(j2) * A(i, j1);
        gap = std::max(gap, (std::abs(t(i2) * R(i1, j) - t(i1) * R(i2, j)) - ra - rb) / std::sqrt(norm2));
      }
    }
    return gap;
  }

  World* world_;
  std::vector<Pair> pairs_;
  Signature sig_;
  bool built_ = false;
  bool cert_ok_ = false;
  int backoff_ = 0, cooldown_ = 0;
  size_t first_pair_ = 0;  // where the next certificate starts (< pairs_.size() once built)
  std::vector<double> cert_q_, cert_d_;
  std::vector<double> u_, du_, w_, w2_, q_, ts_;
  std::vector<std::pair<int, int>> open_;
};

}  // namespace regrasp
