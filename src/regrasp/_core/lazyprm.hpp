// Constrained LazyPRM: samples projected onto a manifold, lazy vertex/edge validation,
// A* search, shortcutting that stays on the manifold, a roadmap kept across queries.
//
// Everything per sample runs here: constraint residual and Jacobian, Newton projection,
// constrained interpolation, nearest neighbours, graph search and collision checks.
#pragma once

#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <limits>
#include <queue>
#include <random>
#include <stdexcept>
#include <string>
#include <unordered_map>
#include <vector>

#include "world.hpp"

namespace regrasp {

// Most waypoints one straight edge (or Cartesian escape) is cut into: a step count is
// computed in double and compared with this before any cast to int.
constexpr double kMaxSegmentSteps = 16777216.0;  // 2^24
// Longest planning time limit kept (s, ~31 years): the binding clamps to it too.
constexpr double kMaxTimeLimitS = 1e9;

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

struct PlannerSettings {
  double resolution_m = 0.01;        // collision-check resolution along edges (m of point travel)
  double max_step = 0.05;            // largest change of any joint between path waypoints (rad or m)
  double interp_step = 0.04;         // constrained interpolation step (joint-space norm)
  double stray_factor = 2.0;         // reject a step longer than stray_factor * interp_step
  double tolerance = 1e-5;           // projection tolerance on |F| (m, or sine of tilt)
  int max_newton = 50;               // Newton iterations per projection
  int k_neighbors = 12;              // roadmap connections per new vertex
  double max_edge = 1.5;             // longest roadmap edge (joint-space norm)
  int batch = 64;                    // samples added when the roadmap has no path
  int shortcut_rounds = 60;          // shortcut attempts on a found path
  double tree_range = 1.0;           // longest tree extension in free space (joint-space norm)
  double tree_range_constrained = 0.6;  // longest tree extension on a manifold
  int tree_rounds = 256;             // tree extensions per round before the roadmap grows
  double min_extension = 0.05;       // shortest partial tree extension kept (joint-space norm)
  bool partial_extension = false;    // keep the free part of a blocked tree extension
  double batch_growth = 1.0;         // factor on the densification batch after each round
  int lazy_routes_per_round = 8;     // candidate roadmap routes validated per round
  double escape_distance_m = 0.6;    // Cartesian escape from the query's ends (0: off)
  double escape_step_m = 0.01;       // its step
  bool lazy_trees = true;            // tree edges are checked only when a route uses them
  double unknown_edge_factor = 1.5;  // search cost of an unchecked edge, per unit length
  double absorb_spacing = 0.3;       // a solved path enters the roadmap with a vertex this often (rad)
  double local_fraction = 0.3;       // tree extensions from a random tree vertex toward a nearby sample
};

struct PlanStats {
  long long collision_checks = 0;
  long long samples = 0;
  long long projections_failed = 0;
  int roadmap_nodes = 0;
  int roadmap_edges = 0;
  int searches = 0;
  double time_s = 0.0;
  // where the time went (s), for profiling: roadmap search, route validation, tree growth,
  // escapes, roadmap densification, linking tree vertices into the roadmap
  double t_search = 0.0, t_validate = 0.0, t_trees = 0.0, t_escape = 0.0, t_grow = 0.0, t_link = 0.0;
  int tree_meets = 0;     // times the two trees met
  int tree_nodes = 0;     // vertices in both trees at the end
};

// How one query ended: mirrored by regrasp.trajectory.PathStatus, which the binding maps
// each value to (and which plan files spell as "solved", "timeout", ...).
enum PathStatus : int { PATH_SOLVED = 0, PATH_TIMEOUT = 1, PATH_INVALID_START = 2, PATH_INVALID_GOAL = 3 };

class LazyPRM {
 public:
  World* world;
  Constraint constraint;
  PlannerSettings settings;
  std::vector<double> lower, upper;
  int nq;

  // The end effector's grasp frame, for Cartesian escape motions (ee_body < 0: unknown).
  int ee_body = -1;
  Tf body_grasp;

  LazyPRM(World* w, const double* lo, const double* hi) : world(w), nq(w->chain.nq) {
    lower.assign(lo, lo + nq);
    upper.assign(hi, hi + nq);
  }

  // ---------------------------------------------------------------- roadmap
  enum : char { UNKNOWN = 0, VALID = 1, INVALID = 2 };
  struct Edge {
    int to;
    double cost;
    int id;  // index into edge_data
  };
  struct EdgeData {
    int a, b;  // a < b
    char state = UNKNOWN;
    int proven = -1;  // the query that validated it (or added it valid)
    std::vector<double> path;  // interior waypoints from a to b (constrained edges), flattened
  };
  std::vector<double> verts;     // flattened nq x N
  std::vector<char> vstate;
  std::vector<std::vector<Edge>> adj;
  std::vector<EdgeData> edges;
  std::vector<char> query_vertex;  // start/goal of the current query, dropped by clear_query
  int query_no_ = 0;               // queries planned so far on this roadmap
  std::vector<int> invalidated_;   // edges found invalid during the current query, in order
  std::mt19937_64 rng{0};

  int num_vertices() const { return (int)vstate.size(); }
  const double* vertex(int i) const { return verts.data() + (size_t)i * nq; }

  void clear() {
    verts.clear();
    vstate.clear();
    adj.clear();
    edges.clear();
    query_vertex.clear();
  }

  // The last query's start and goal become ordinary roadmap vertices (they are valid
  // states, and the validated edges that hang off them are what the next query on this
  // manifold reuses); the next query adds its own.
  void clear_query() { std::fill(query_vertex.begin(), query_vertex.end(), 0); }

  double dist(const double* a, const double* b) const {
    double s = 0.0;
    for (int i = 0; i < nq; ++i) {
      const double d = a[i] - b[i];
      s += d * d;
    }
    return std::sqrt(s);
  }

  int add_vertex(const double* q, char state, bool is_query) {
    verts.insert(verts.end(), q, q + nq);
    vstate.push_back(state);
    adj.emplace_back();
    query_vertex.push_back(is_query ? 1 : 0);
    return num_vertices() - 1;
  }

  void connect(int v) {
    // k nearest among existing vertices (brute force: the roadmaps stay in the thousands)
    const int n = num_vertices();
    std::vector<std::pair<double, int>> cand;
    cand.reserve(n);
    for (int i = 0; i < n; ++i) {
      if (i == v || vstate[i] == INVALID) continue;
      const double d = dist(vertex(v), vertex(i));
      if (d <= settings.max_edge) cand.emplace_back(d, i);
    }
    const int k = std::min<int>(settings.k_neighbors, (int)cand.size());
    std::partial_sort(cand.begin(), cand.begin() + k, cand.end());
    for (int j = 0; j < k; ++j) {
      const int u = cand[j].second;
      bool linked = false;
      for (const Edge& x : adj[v]) linked |= x.to == u;
      if (linked) continue;
      EdgeData e;
      e.a = std::min(u, v);
      e.b = std::max(u, v);
      edges.push_back(std::move(e));
      const int id = (int)edges.size() - 1;
      adj[v].push_back(Edge{u, cand[j].first, id});
      adj[u].push_back(Edge{v, cand[j].first, id});
    }
  }

  // ---------------------------------------------------------------- constraint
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

  // ---------------------------------------------------------------- local planning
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

  // The straight segment a->b as path waypoints (densify), checked piece by piece exactly
  // as a path is checked (each waypoint, and each piece at the check resolution), so that
  // a path the planner returns passes check_path on the same states; pieces are visited in
  // bisection (van der Corput) order so that a collision in the middle is found early.
  // The endpoint a is the caller's to check.
  bool free_segment(const double* a, const double* b, std::vector<double>& out) {
    out.clear();
    densify(a, b, out);
    const int n = (int)out.size() / nq;
    int levels = 0;
    while ((1 << levels) < n) ++levels;
    const int denom = 1 << levels;
    std::vector<int> order;
    order.reserve(n);
    for (int k = 0; k < denom; ++k) {
      int rev = 0;
      for (int bit = 0; bit < levels; ++bit)
        if (k & (1 << bit)) rev |= 1 << (levels - 1 - bit);
      if (rev < n) order.push_back(rev);
    }
    // coarse to fine: every waypoint first, then the pieces between them
    for (int i : order)
      if (!world->valid(&out[(size_t)i * nq])) return false;
    for (int i : order) {
      const double* from = i == 0 ? a : &out[(size_t)(i - 1) * nq];
      if (!world->edge_valid(from, &out[(size_t)i * nq], settings.resolution_m, scratch_)) return false;
    }
    return true;
  }

  // Waypoints from a to b (excluding a, including b), each step <= max_step in every
  // joint, on the manifold and collision-checked. Returns false when the manifold path
  // strays, stalls or collides.
  bool steer(const double* a, const double* b, std::vector<double>& out, const std::chrono::steady_clock::time_point& deadline) {
    out.clear();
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
      if ((guard & 7) == 0 && std::chrono::steady_clock::now() > deadline) return false;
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
      if (!world->valid(next.data())) return false;
      if (!world->edge_valid(cur.data(), next.data(), settings.resolution_m, scratch_)) return false;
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

  // ---------------------------------------------------------------- search
  std::vector<double> scratch_;

  bool astar(int s, int g, std::vector<int>& route, const std::chrono::steady_clock::time_point& deadline,
             bool known_only = false) {
    const int n = num_vertices();
    std::vector<double> gcost(n, std::numeric_limits<double>::infinity());
    std::vector<int> parent(n, -1);
    std::vector<char> closed(n, 0);
    using QE = std::pair<double, int>;
    std::priority_queue<QE, std::vector<QE>, std::greater<QE>> open;
    gcost[s] = 0.0;
    // weighted A*: unchecked edges cost `unknown_edge_factor` per unit length, so the
    // Euclidean heuristic scaled by it keeps the search focused (at most that factor
    // from the cheapest route, which shortcutting then straightens)
    const double w = settings.unknown_edge_factor;
    open.emplace(w * dist(vertex(s), vertex(g)), s);
    long long pops = 0;
    while (!open.empty()) {
      const int v = open.top().second;
      open.pop();
      if (closed[v]) continue;
      closed[v] = 1;
      if ((++pops & 4095) == 0 && std::chrono::steady_clock::now() > deadline) return false;
      if (v == g) break;
      for (const Edge& e : adj[v]) {
        if (edges[e.id].state == INVALID || vstate[e.to] == INVALID) continue;
        if (known_only && edges[e.id].state != VALID) continue;
        // unchecked edges cost more: reuse what earlier searches proved, try the rest after
        const double c = gcost[v] + e.cost * (edges[e.id].state == VALID ? 1.0 : settings.unknown_edge_factor);
        if (c < gcost[e.to]) {
          gcost[e.to] = c;
          parent[e.to] = v;
          open.emplace(c + w * dist(vertex(e.to), vertex(g)), e.to);
        }
      }
    }
    if (parent[g] < 0 && s != g) return false;
    route.clear();
    for (int v = g; v != -1; v = parent[v]) route.push_back(v);
    std::reverse(route.begin(), route.end());
    return true;
  }

  int edge_between(int a, int b) const {
    for (const Edge& e : adj[a])
      if (e.to == b && edges[e.id].state != INVALID) return e.id;
    return -1;
  }

  // Validate a route lazily: vertices first, then edges from both ends inward.
  bool route_was_known_ = false;  // every edge of the last validated route was proven before it

  bool validate(const std::vector<int>& route, const std::chrono::steady_clock::time_point& deadline) {
    route_was_known_ = true;
    for (int v : route) {
      if (vstate[v] == UNKNOWN) vstate[v] = world->valid(vertex(v)) ? VALID : INVALID;
      if (vstate[v] == INVALID) return false;
    }
    std::vector<double> buf;
    const int m = (int)route.size() - 1;
    for (int k = 0; k < m; ++k) {
      const int i = (k % 2 == 0) ? k / 2 : m - 1 - k / 2;
      const int id = edge_between(route[i], route[i + 1]);
      if (id < 0) return false;
      EdgeData& e = edges[id];
      if (e.state == VALID) continue;
      route_was_known_ = false;
      if (std::chrono::steady_clock::now() > deadline) return false;
      const bool ok = steer(vertex(e.a), vertex(e.b), buf, deadline);
      if (!ok) {
        e.state = INVALID;
        invalidated_.push_back(id);
        return false;
      }
      e.state = VALID;
      e.proven = query_no_;
      e.path.assign(buf.begin(), buf.end() - nq);  // interior waypoints
    }
    return true;
  }

  void append_edge(int from, int to, std::vector<double>& path) {
    const int id = edge_between(from, to);
    const EdgeData& e = edges[id];
    const int inner = (int)e.path.size() / nq;
    if (from == e.a) {
      path.insert(path.end(), e.path.begin(), e.path.end());
    } else {
      for (int k = inner - 1; k >= 0; --k) path.insert(path.end(), e.path.begin() + (size_t)k * nq, e.path.begin() + (size_t)(k + 1) * nq);
    }
    path.insert(path.end(), vertex(to), vertex(to) + nq);
  }

  bool sample(std::vector<double>& q) {
    std::uniform_real_distribution<double> U(0.0, 1.0);
    q.resize(nq);
    for (int i = 0; i < nq; ++i) q[i] = lower[i] + U(rng) * (upper[i] - lower[i]);
    return project(q.data());
  }

  void grow(int count, const std::chrono::steady_clock::time_point& deadline, PlanStats& st) {
    std::vector<double> q;
    for (int i = 0; i < count; ++i) {
      if ((i & 7) == 0 && std::chrono::steady_clock::now() > deadline) return;
      ++st.samples;
      if (!sample(q)) { ++st.projections_failed; continue; }
      const char state = world->valid(q.data()) ? VALID : INVALID;
      if (state == INVALID) continue;  // an invalid sample would never be used: do not keep it
      const int v = add_vertex(q.data(), state, false);
      connect(v);
    }
  }

  // Shortcut: replace the stretch between two random waypoints by a direct (manifold) path.
  void shortcut(std::vector<double>& path, int rounds, const std::chrono::steady_clock::time_point& deadline) {
    std::vector<double> buf;
    for (int round = 0; round < rounds; ++round) {
      const int n = (int)path.size() / nq;
      if (n < 3 || std::chrono::steady_clock::now() > deadline) return;
      std::uniform_int_distribution<int> U(0, n - 1);
      int i = U(rng), j = U(rng);
      if (i > j) std::swap(i, j);
      if (j - i < 2) continue;
      double old_len = 0.0;
      for (int k = i; k < j; ++k) old_len += dist(&path[(size_t)k * nq], &path[(size_t)(k + 1) * nq]);
      const double direct = dist(&path[(size_t)i * nq], &path[(size_t)j * nq]);
      if (direct > 0.95 * old_len) continue;
      if (!steer(&path[(size_t)i * nq], &path[(size_t)j * nq], buf, deadline)) continue;
      double new_len = 0.0;
      const double* prev = &path[(size_t)i * nq];
      for (size_t k = 0; k < buf.size() / nq; ++k) {
        new_len += dist(prev, &buf[k * nq]);
        prev = &buf[k * nq];
      }
      if (new_len >= old_len) continue;
      std::vector<double> out(path.begin(), path.begin() + (size_t)(i + 1) * nq);
      out.insert(out.end(), buf.begin(), buf.end());
      out.insert(out.end(), path.begin() + (size_t)(j + 1) * nq, path.end());
      path.swap(out);
    }
  }


  // ---------------------------------------------------------------- trees
  // Bidirectional tree growth (RRT-Connect) between the query's ends. Tree vertices and
  // edges are roadmap vertices and validated edges, so what one query grows the next reuses.
  struct Tree {
    std::vector<int> nodes;
    std::vector<int> parent_of;  // by vertex id; -1: the root, or not in the tree
    int tried = 0, grown = 0;    // extensions toward samples attempted / that added a vertex
    size_t pruned_upto = 0;      // invalidated edges (LazyPRM::invalidated_) already pruned for
    int parent(int v) const { return v < (int)parent_of.size() ? parent_of[v] : -1; }
    void set_parent(int v, int p) {
      if (v >= (int)parent_of.size()) parent_of.resize(v + 1, -1);
      parent_of[v] = p;
    }
  };

  int add_valid_edge(int a, int b, const std::vector<double>& interior_from_a) {
    EdgeData e;
    e.a = std::min(a, b);
    e.b = std::max(a, b);
    e.state = VALID;
    e.proven = query_no_;
    if (a == e.a) {
      e.path = interior_from_a;
    } else {
      const int inner = (int)interior_from_a.size() / nq;
      for (int k = inner - 1; k >= 0; --k)
        e.path.insert(e.path.end(), interior_from_a.begin() + (size_t)k * nq, interior_from_a.begin() + (size_t)(k + 1) * nq);
    }
    return push_edge(std::move(e), a, b);
  }

  // Stores an edge and lists it in both ends' adjacency, weighted by their distance.
  int push_edge(EdgeData&& e, int a, int b) {
    edges.push_back(std::move(e));
    const int id = (int)edges.size() - 1;
    const double c = dist(vertex(a), vertex(b));
    adj[a].push_back(Edge{b, c, id});
    adj[b].push_back(Edge{a, c, id});
    return id;
  }

  int add_lazy_edge(int a, int b) {
    EdgeData e;
    e.a = std::min(a, b);
    e.b = std::max(a, b);
    return push_edge(std::move(e), a, b);
  }

  char edge_state(int a, int b) const {
    for (const Edge& e : adj[a])
      if (e.to == b) return edges[e.id].state;
    return INVALID;
  }

  // Drop from a tree every vertex whose way to the root crosses an edge found invalid
  // (the vertices stay in the roadmap). Parents always precede children in `nodes`.
  // Only the edges invalidated since the tree was last pruned can cut it: when none of
  // them is a tree edge, nothing is scanned.
  void prune(Tree& t) {
    bool cut = false;
    for (; t.pruned_upto < invalidated_.size(); ++t.pruned_upto) {
      const EdgeData& e = edges[invalidated_[t.pruned_upto]];
      cut |= t.parent(e.b) == e.a || t.parent(e.a) == e.b;
    }
    if (!cut) return;
    std::vector<int> keep;
    keep.reserve(t.nodes.size());
    std::vector<char> dead(num_vertices(), 0);
    for (size_t k = 0; k < t.nodes.size(); ++k) {
      const int v = t.nodes[k];
      const int p = t.parent(v);
      if (k == 0 || p < 0) { keep.push_back(v); continue; }
      if (dead[p] || edge_state(p, v) == INVALID) {
        dead[v] = 1;
        t.set_parent(v, -1);
      } else {
        keep.push_back(v);
      }
    }
    t.nodes.swap(keep);
  }

  // (squared distances: the same vertex as with dist, without a square root per vertex)
  int nearest_in(const Tree& t, const double* q) const {
    int best = -1;
    double bd = std::numeric_limits<double>::infinity();
    for (int v : t.nodes) {
      const double* x = vertex(v);
      double d2 = 0.0;
      for (int i = 0; i < nq; ++i) {
        const double d = x[i] - q[i];
        d2 += d * d;
      }
      if (d2 < bd) { bd = d2; best = v; }
    }
    return best;
  }

  // One step from the tree's nearest vertex toward `target`; returns the new vertex, or
  // the vertex at `target` when reached (reached = true), or -1 when blocked.
  int extend(Tree& t, const double* target, bool& reached, const std::chrono::steady_clock::time_point& deadline,
             int from = -1) {
    reached = false;
    const int near = from >= 0 ? from : nearest_in(t, target);
    if (near < 0) return -1;
    const double range = constraint.dim() == 0 ? settings.tree_range : settings.tree_range_constrained;
    const double d = dist(vertex(near), target);
    std::vector<double> q(target, target + nq);
    if (d > range) {
      for (int i = 0; i < nq; ++i) q[i] = vertex(near)[i] + (target[i] - vertex(near)[i]) * (range / d);
      if (!project(q.data())) return -1;
    } else {
      reached = true;
    }
    if (dist(vertex(near), q.data()) < 1e-9) return -1;
    if (settings.lazy_trees) {
      // lazy: only the new state is checked; the edge waits until a route needs it
      if (!world->valid(q.data())) { reached = false; return -1; }
      const int v = add_vertex(q.data(), VALID, false);
      add_lazy_edge(near, v);
      t.nodes.push_back(v);
      t.set_parent(v, near);
      return v;
    }
    std::vector<double> buf;
    if (constraint.dim() == 0) {
      // walk toward q and keep the free part: trees creep into narrow openings
      const double frac = settings.partial_extension
                              ? world->free_fraction(vertex(near), q.data(), settings.resolution_m, scratch_)
                              : ((world->valid(q.data()) &&
                                  world->edge_valid(vertex(near), q.data(), settings.resolution_m, scratch_)) ? 1.0 : 0.0);
      if (frac < 1.0) {
        if (!settings.partial_extension) return -1;
        reached = false;
        if (frac * dist(vertex(near), q.data()) < settings.min_extension) return -1;
        // the last state the walk found free (checked, and reached at the check resolution)
        for (int i = 0; i < nq; ++i) q[i] = vertex(near)[i] + frac * (q[i] - vertex(near)[i]);
      }
      // the path's pieces are what a path check checks: check them as such
      if (!free_segment(vertex(near), q.data(), buf)) return -1;
    } else {
      if (!world->valid(q.data())) return -1;
      if (!steer(vertex(near), q.data(), buf, deadline)) return -1;
    }
    const int v = add_vertex(q.data(), VALID, false);
    buf.resize(buf.size() - nq);  // interior only
    add_valid_edge(near, v, buf);
    t.nodes.push_back(v);
    t.set_parent(v, near);
    return v;
  }

  // Grow both trees for `rounds` extensions; on meeting, fill `route` (s ... g).
  bool grow_trees(Tree& ta, Tree& tb, int s, int g, int rounds, const std::chrono::steady_clock::time_point& deadline,
                  PlanStats& st, std::vector<int>& route, double local_fraction) {
    std::vector<double> q;
    Tree* a = &ta;
    Tree* b = &tb;
    std::uniform_real_distribution<double> U(0.0, 1.0);
    std::normal_distribution<double> N(0.0, 1.0);
    const double range = constraint.dim() == 0 ? settings.tree_range : settings.tree_range_constrained;
    for (int r = 0; r < rounds; ++r) {
      if ((r & 3) == 0 && std::chrono::steady_clock::now() > deadline) return false;
      ++st.samples;
      // mostly toward a uniform sample from the tree's nearest vertex (Voronoi bias, which
      // favours the tree's outer vertices); sometimes from a vertex drawn uniformly from the
      // tree toward a Gaussian sample around it, so that a tree shut in a pocket (a
      // pre-grasp in a shelf) keeps growing from inside it and feels its way out
      int from = -1;
      bool ok = true;
      if (local_fraction > 0.0 && a->nodes.size() > 1 && U(rng) < local_fraction) {
        std::uniform_int_distribution<size_t> pick(0, a->nodes.size() - 1);
        from = a->nodes[pick(rng)];
        const double sigma = range / std::sqrt((double)nq);
        q.resize(nq);
        for (int i = 0; i < nq; ++i)
          q[i] = std::min(std::max(vertex(from)[i] + sigma * N(rng), lower[i]), upper[i]);
        ok = project(q.data());
      } else {
        ok = sample(q);
      }
      if (!ok) { ++st.projections_failed; std::swap(a, b); continue; }
      bool reached = false;
      const int v = extend(*a, q.data(), reached, deadline, from);
      ++a->tried;
      if (v >= 0) {
        ++a->grown;
        // connect the other tree toward the new vertex as far as it goes
        bool met = false;
        int last = -1;
        for (int guard = 0; guard < 64; ++guard) {
          bool hit = false;
          // after the first step the connection goes on from the vertex it just added
          // (RRT-Connect's straight "connect"), without a nearest search over the tree
          const int w = extend(*b, vertex(v), hit, deadline, last);
          if (w < 0) break;
          last = w;
          if (hit) { met = true; break; }
        }
        if (met) {
          // `last` sits exactly on v's configuration: splice the two trees there
          const Tree& from_s = (a == &ta) ? *a : *b;
          const Tree& from_g = (a == &ta) ? *b : *a;
          const int meet_s = (a == &ta) ? v : last;
          const int meet_g = (a == &ta) ? last : v;
          std::vector<int> left, right;
          for (int x = meet_s; x != s; x = from_s.parent(x)) left.push_back(x);
          left.push_back(s);
          std::reverse(left.begin(), left.end());
          for (int x = meet_g; x != g; x = from_g.parent(x)) right.push_back(x);
          right.push_back(g);
          // meet_s and meet_g are the same configuration: join them with a zero-length edge
          add_valid_edge(meet_s, meet_g, {});
          route = left;
          route.insert(route.end(), right.begin(), right.end());
          ++st.tree_meets;
          const auto tv = std::chrono::steady_clock::now();
          const bool ok = validate(route, deadline);
          st.t_validate += std::chrono::duration<double>(std::chrono::steady_clock::now() - tv).count();
          if (ok) return true;
          // a lazy edge on the way was blocked: drop what hangs below it and grow on
          // (going back to the roadmap search after every such meeting costs more than it finds)
          prune(ta);
          prune(tb);
        }
      }
      std::swap(a, b);
    }
    st.tree_nodes = (int)(ta.nodes.size() + tb.nodes.size());
    return false;
  }


  // ---------------------------------------------------------------- escapes
  // A query end in a narrow pocket (a pre-grasp inside a shelf) is left most easily the
  // way the gripper came in. From `root`, move the grasp frame along a world direction in
  // small Cartesian steps (damped least squares on the position and approach-axis rows of
  // the frame Jacobian, joints at a limit held there, shorter steps near a singularity),
  // on the manifold, collision-checked, and hang the states on `tree` as a chain.
  void escape(Tree& tree, int root, const Vec3& direction, const std::chrono::steady_clock::time_point& deadline) {
    if (ee_body < 0 || settings.escape_distance_m <= 0.0) return;
    std::vector<double> cur(vertex(root), vertex(root) + nq), next(nq), full(6 * nq), buf;
    std::vector<Tf> bodies;
    std::vector<char> locked(nq);
    int last = root;
    std::vector<double> since(vertex(root), vertex(root) + nq);
    const int steps = (int)std::min(std::ceil(settings.escape_distance_m / settings.escape_step_m), kMaxSegmentSteps);
    Eigen::Matrix<double, 5, Eigen::Dynamic> J(5, nq);
    auto keep = [&]() {
      if (buf.empty()) return;
      // the edge's waypoints are the very steps that were checked (the last one is cur)
      buf.resize(buf.size() - nq);
      const int v = add_vertex(cur.data(), VALID, false);
      add_valid_edge(last, v, buf);
      buf.clear();
      tree.nodes.push_back(v);
      tree.set_parent(v, last);
      last = v;
      since = cur;
    };
    for (int k = 0; k < steps; ++k) {
      if (std::chrono::steady_clock::now() > deadline) break;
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
      Eigen::VectorXd dq(nq);
      for (int pass = 0; pass <= nq; ++pass) {
        Eigen::Matrix<double, 5, Eigen::Dynamic> Jl = J;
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
      if (!world->valid(next.data()) || !world->edge_valid(cur.data(), next.data(), settings.resolution_m, scratch_)) break;
      cur = next;
      buf.insert(buf.end(), cur.begin(), cur.end());
      // keep a tree vertex every max_step of joint motion
      double moved = 0.0;
      for (int i = 0; i < nq; ++i) moved = std::max(moved, std::abs(cur[i] - since[i]));
      if (moved >= settings.max_step) keep();
    }
    keep();  // and where the escape ended
  }

  void seed_escapes(Tree& tree, int root, const std::chrono::steady_clock::time_point& deadline) {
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


  // A solved path becomes a chain of validated roadmap edges, so the next query on this
  // manifold finds it at once (the shortcut path is shorter than the route it came from).
  void absorb(const std::vector<double>& path, int s, int g) {
    const int n = (int)path.size() / nq;
    if (n < 2) return;
    int last = s;
    std::vector<double> interior;
    double since = 0.0;
    for (int k = 1; k < n; ++k) {
      const double* q = &path[(size_t)k * nq];
      since += dist(&path[(size_t)(k - 1) * nq], q);
      const bool end = k == n - 1;
      if (!end && since < settings.absorb_spacing) {
        interior.insert(interior.end(), q, q + nq);
        continue;
      }
      const int v = end ? g : add_vertex(q, VALID, false);
      add_valid_edge(last, v, interior);
      interior.clear();
      since = 0.0;
      last = v;
    }
  }

  // ---------------------------------------------------------------- query
  // The roadmap vertex for a query's (valid) end: the vertex already at that configuration
  // when an earlier query or path left one there (a repeated query then finds its proven
  // route without a new, unchecked edge to it), else a new vertex linked to its neighbours.
  int query_end(const double* q) {
    const int n = num_vertices();
    for (int i = 0; i < n; ++i) {
      if (vstate[i] == INVALID || dist(vertex(i), q) > 1e-12) continue;
      vstate[i] = VALID;
      query_vertex[i] = 1;
      connect(i);  // vertices added since it was linked
      return i;
    }
    const int v = add_vertex(q, VALID, true);
    connect(v);
    return v;
  }

  // t0 + limit, without overflow: the limit is clamped to kMaxTimeLimitS (~31 years; NaN
  // and infinity included) before it becomes integer clock ticks, and to what is left of
  // the clock's range after t0, so a huge limit is a long one, never a past deadline.
  static std::chrono::steady_clock::time_point deadline_after(std::chrono::steady_clock::time_point t0,
                                                              double limit_s) {
    using clk = std::chrono::steady_clock;
    if (!(limit_s > 0.0)) limit_s = 0.0;  // NaN or negative: already due
    if (!(limit_s < kMaxTimeLimitS)) limit_s = kMaxTimeLimitS;
    const auto wanted = std::chrono::duration_cast<clk::duration>(std::chrono::duration<double>(limit_s));
    const auto room = clk::time_point::max() - t0;
    return t0 + std::min(wanted, room);
  }

  PathStatus plan(const double* start, const double* goal, double time_limit_s, unsigned long long seed,
                  std::vector<double>& path, PlanStats& st) {
    const auto t0 = std::chrono::steady_clock::now();
    const auto deadline = deadline_after(t0, time_limit_s);
    const long long checks0 = world->checks;
    ++query_no_;
    invalidated_.clear();
    rng.seed(seed);
    path.clear();
    st = PlanStats{};
    auto finish = [&](PathStatus status) {
      st.collision_checks = world->checks - checks0;
      st.roadmap_nodes = num_vertices();
      st.roadmap_edges = (int)edges.size();
      st.time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      return status;
    };
    clear_query();
    if (!world->valid(start) || !supported_at(start)) return finish(PATH_INVALID_START);
    if (!world->valid(goal) || !supported_at(goal)) return finish(PATH_INVALID_GOAL);
    const int s = query_end(start);
    const int g = query_end(goal);
    // the direct connection is one more lazy edge: the search tries it first (it is the
    // shortest), and only once per pair of ends
    bool linked_sg = s == g;
    for (const Edge& e : adj[s]) linked_sg |= e.to == g;
    if (!linked_sg) add_lazy_edge(s, g);
    std::vector<int> route;
    Tree ts, tg;
    ts.nodes.push_back(s);
    tg.nodes.push_back(g);
    bool escaped = false;  // escapes are grown only when the roadmap cannot answer
    auto emit = [&](const std::vector<int>& r) {
      path.assign(start, start + nq);
      for (size_t k = 0; k + 1 < r.size(); ++k) append_edge(r[k], r[k + 1], path);
      // drop repeated waypoints (where the two trees met)
      std::vector<double> unique(path.begin(), path.begin() + nq);
      for (size_t k = 1; k < path.size() / nq; ++k)
        if (dist(&path[k * nq], &unique[unique.size() - nq]) > 1e-12)
          unique.insert(unique.end(), path.begin() + k * nq, path.begin() + (k + 1) * nq);
      path.swap(unique);
      // the stretches proven by earlier queries were shortcut and absorbed then: shortcut
      // in proportion to the part of the route this query added
      double fresh = 0.0, total = 0.0;
      for (size_t k = 0; k + 1 < r.size(); ++k) {
        const int id = edge_between(r[k], r[k + 1]);
        const double c = dist(vertex(r[k]), vertex(r[k + 1]));
        total += c;
        if (id >= 0 && edges[id].proven == query_no_) fresh += c;
      }
      if (!route_was_known_ && fresh > 0.0) {
        const int rounds = (int)std::ceil(settings.shortcut_rounds * std::min(1.0, fresh / std::max(total, 1e-12)));
        shortcut(path, rounds, deadline);
        absorb(path, s, g);
      }
    };
    double batch = settings.batch;
    std::vector<char> linked;  // tree vertices already linked into the roadmap
    auto link_trees = [&](bool solved) {
      // once solved, linking is for the next query: it may take a tenth of this one's time
      auto until = deadline;
      if (solved) {
        const auto now = std::chrono::steady_clock::now();
        until = std::min(deadline, now + (now - t0) / 10);
      }
      // each link is a scan of the whole roadmap: between rounds, a big tree is linked
      // through an even sample of its new vertices (the others stay reachable along
      // their tree edges), about as many as the densification adds
      linked.resize(num_vertices(), 0);
      std::vector<int> fresh;
      for (const Tree* t : {&ts, &tg})
        for (int v : t->nodes)
          if (!linked[v]) fresh.push_back(v);
      const size_t cap = solved ? fresh.size() : (size_t)std::max(4.0 * batch, 256.0);
      const double stride = fresh.size() > cap ? (double)fresh.size() / cap : 1.0;
      int n = 0;
      for (double x = 0.0; x < (double)fresh.size(); x += stride) {
        const int v = fresh[(size_t)x];
        if ((++n & 15) == 0 && std::chrono::steady_clock::now() > until) return;
        linked[v] = 1;
        connect(v);
      }
      for (int v : fresh) linked[v] = 1;  // the rest are not linked later either
    };
    int tree_rounds = settings.tree_rounds;
    int tree_round = 0;
    using clk = std::chrono::steady_clock;
    auto lap = [](clk::time_point& since, double& acc) {
      const auto now = clk::now();
      acc += std::chrono::duration<double>(now - since).count();
      since = now;
    };
    {
      // a route made only of edges proven by earlier queries (a repeated query, or ends an
      // earlier path passed through) is taken as it is: the weighted search below, which
      // also tries unchecked edges, could prefer a shorter unchecked route and pay for it
      auto tp = clk::now();
      ++st.searches;
      const bool found = astar(s, g, route, deadline, true);
      lap(tp, st.t_search);
      if (found && validate(route, deadline)) {
        emit(route);
        return finish(PATH_SOLVED);
      }
    }
    while (clk::now() < deadline) {
      auto tp = clk::now();
      // 1. the roadmap (what earlier queries left), searched lazily: a bounded number of
      //    candidate routes per round, so invalid lazy edges cannot eat the whole budget
      for (int tries = 0; tries < settings.lazy_routes_per_round; ++tries) {
        if (clk::now() > deadline) break;
        ++st.searches;
        const bool found = astar(s, g, route, deadline);
        lap(tp, st.t_search);
        if (!found) break;
        const bool ok = validate(route, deadline);
        lap(tp, st.t_validate);
        if (ok) {
          emit(route);
          link_trees(true);
          return finish(PATH_SOLVED);
        }
      }
      // 2. grow trees from both ends into the roadmap; where they meet, check the route
      // a first round of plain RRT-Connect answers the open queries; when it does not,
      // an end may sit in a pocket: escapes out of it, and local growth from inside
      // (from an end whose tree is boxed in: most of its extensions were blocked)
      if (!escaped && tree_round > 0) {
        if (2 * ts.grown < ts.tried) seed_escapes(ts, s, deadline);
        if (2 * tg.grown < tg.tried) seed_escapes(tg, g, deadline);
        escaped = true;
        lap(tp, st.t_escape);
      }
      const double validated_before = st.t_validate;
      const bool met = grow_trees(ts, tg, s, g, tree_rounds, deadline, st, route,
                                  tree_round > 0 ? settings.local_fraction : 0.0);
      ++tree_round;
      // each round the roadmap did not answer, the trees get twice as many extensions
      // before it is searched and densified again: its search and linking grow with its
      // size, and a query the roadmap cannot answer is one for the trees
      tree_rounds = std::min(2 * tree_rounds, 64 * settings.tree_rounds);
      lap(tp, st.t_trees);
      st.t_trees -= st.t_validate - validated_before;  // meetings validated in there count apart
      if (met) {  // a validated route between the trees
        route_was_known_ = false;  // a new route between the trees, even if checked as it grew
        emit(route);
        link_trees(true);  // for the next query on this manifold
        return finish(PATH_SOLVED);
      }
      // 3. densify the roadmap, and link the new tree vertices into it
      grow((int)batch, deadline, st);
      lap(tp, st.t_grow);
      link_trees(false);
      lap(tp, st.t_link);
      batch = std::min(batch * settings.batch_growth, 4096.0);
    }
    return finish(PATH_TIMEOUT);
  }
};

}  // namespace regrasp
