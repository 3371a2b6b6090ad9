// Bidirectional trees (RRT-Connect) grown from a query's ends when the roadmap cannot
// answer. Their vertices and edges are roadmap vertices and (lazy or proven) edges, so
// what one query grows the next reuses; a tree cut by an edge found invalid is pruned.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "roadmap.hpp"

namespace regrasp {

class Trees : public Roadmap {
 public:
  using Roadmap::Roadmap;

  // One tree: its vertices (parents before children) and each one's parent.
  struct Tree {
    std::vector<int> nodes;
    std::vector<int> parent_of;  // by vertex id; -1: the root, or not in the tree
    int tried = 0, grown = 0;    // extensions toward samples attempted / that added a vertex
    size_t pruned_upto = 0;      // invalidated edges (Roadmap::invalidated_) already pruned for
    NearIndex index;             // its vertices (and pruned ones, filtered out) for nearest_in
    std::vector<double> domain_of;  // by vertex id: how far a uniform sample may lie (inf: never blocked)
    std::vector<char> dead;      // prune's scratch, by vertex id
    int parent(int v) const { return v < (int)parent_of.size() ? parent_of[v] : -1; }
    void set_parent(int v, int p) {
      if (v >= (int)parent_of.size()) parent_of.resize(v + 1, -1);
      parent_of[v] = p;
    }
    // v (at x) joins the tree below p (-1: v is the root).
    void add(int v, int p, const double* x, int nq) {
      nodes.push_back(v);
      if (p >= 0) set_parent(v, p);
      index.insert(v, x, nq);
    }
    // v is in the tree: its root, or a vertex with a parent (pruning unsets it).
    bool holds(int v) const { return v == nodes[0] || parent(v) >= 0; }
    double domain(int v) const {
      return v < (int)domain_of.size() ? domain_of[v] : std::numeric_limits<double>::infinity();
    }
    // An extension from v was blocked: v's dynamic domain shrinks to `radius` (if larger).
    void blocked_from(int v, double radius) {
      if (v >= (int)domain_of.size()) domain_of.resize(v + 1, std::numeric_limits<double>::infinity());
      domain_of[v] = std::min(domain_of[v], radius);
    }
  };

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
    std::vector<char>& dead = t.dead;
    dead.assign(num_vertices(), 0);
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
    // the index filters the pruned vertices out; once they are most of it, it starts over
    if (t.index.size() > 2 * t.nodes.size() + NearIndex::kBucket) {
      t.index.clear();
      for (int v : t.nodes) t.index.insert(v, vertex(v), nq);
    }
  }

  // The tree's vertex nearest to q (the first inserted on a tie, as a scan in `nodes`
  // order finds it).
  int nearest_in(const Tree& t, const double* q) const {
    if (t.nodes.empty()) return -1;
    return t.index.nearest(q, [&](int v) { return t.holds(v); });
  }

  // One step from the tree's nearest vertex toward `target`; returns the new vertex, or
  // the vertex at `target` when reached (reached = true), or -1 when blocked. With
  // `in_domain` (a uniform sample, or a connection's first step), a target beyond the
  // nearest vertex's dynamic domain is dropped unchecked (rejected_). A `target_valid`
  // target (a vertex of the other tree) is not checked again when reached.
  int extend(Tree& t, const double* target, bool& reached, const TimePoint& deadline,
             int from = -1, bool in_domain = false, bool target_valid = false) {
    reached = false;
    rejected_ = false;
    const int near = from >= 0 ? from : nearest_in(t, target);
    if (near < 0) return -1;
    const double range = constraint.dim() == 0 ? settings.tree_range : settings.tree_range_constrained;
    const double d = dist(vertex(near), target);
    if (in_domain && d > t.domain(near)) {
      rejected_ = true;
      return -1;
    }
    const int v = step_from(t, near, target, d, range, reached, deadline, target_valid);
    // a blocked step shrinks the dynamic domain of the vertex it left from (Yershova et
    // al.'s dynamic-domain RRT): most uniform samples (and the other tree's vertices)
    // whose nearest vertex faces an obstacle lie beyond it and would only hit it again
    if (v < 0 && blocked_ && uses_domains()) t.blocked_from(near, settings.domain_factor * range);
    return v;
  }

  // Dynamic domains in free space only: on a manifold a sample drawn again costs a Newton
  // projection, more than the blocked check it would spare (peer slide queries were slower).
  bool uses_domains() const { return settings.domain_factor > 0.0 && constraint.dim() == 0; }

  bool blocked_ = false;   // the last step_from ended in a collision
  bool rejected_ = false;  // the last extend dropped its uniform sample (dynamic domain)

  // extend's step from `near` (at distance d from target) toward target.
  int step_from(Tree& t, int near, const double* target, double d, double range, bool& reached,
                const TimePoint& deadline, bool target_valid) {
    blocked_ = false;
    std::vector<double>& q = ext_q_;
    q.assign(target, target + nq);
    if (d > range) {
      for (int i = 0; i < nq; ++i) q[i] = vertex(near)[i] + (target[i] - vertex(near)[i]) * (range / d);
      if (!project(q.data())) return -1;
    } else {
      reached = true;
    }
    if (dist(vertex(near), q.data()) < 1e-9) return -1;
    if (settings.lazy_trees) {
      // lazy: only the new state is checked, and in free space the new edge's midpoint (the
      // probe a route's validation would start with, Roadmap::probe_midpoints): a tree
      // then does not hop through a shelf board, whose far side the other tree "met" only
      // for the route to fail; the rest of the edge waits until a route needs it
      // (a step that reaches a valid target sits on it exactly: its verdict is known)
      if (!(reached && target_valid) && !world->valid(q.data())) { reached = false; blocked_ = true; return -1; }
      const bool probe = settings.probe_midpoints && constraint.dim() == 0;
      if (probe) {
        mid_.resize(nq);
        for (int i = 0; i < nq; ++i) mid_[i] = 0.5 * (vertex(near)[i] + q[i]);
        if (!world->valid(mid_.data())) { reached = false; blocked_ = true; return -1; }
      }
      const int v = add_vertex(q.data(), VALID, false);
      const int id = add_lazy_edge(near, v);
      if (probe) edges[id].probed = 1;
      t.add(v, near, vertex(v), nq);
      return v;
    }
    std::vector<double> buf;
    if (constraint.dim() == 0) {
      if (settings.partial_extension) {
        // walk toward q and keep the free part: trees creep into narrow openings. The part
        // kept ends on a waypoint, every state before it checked as a path check checks it
        if (!free_start(vertex(near), q.data(), buf)) { blocked_ = true; return -1; }
        const double* last = &buf[buf.size() - nq];
        if (dist(last, q.data()) > 1e-12) {
          reached = false;
          if (dist(vertex(near), last) < settings.min_extension) return -1;
          std::copy(last, last + nq, q.begin());
        }
      } else if (!world->valid(q.data()) || !free_segment(vertex(near), q.data(), buf)) {
        blocked_ = true;
        return -1;
      }
    } else {
      if (!world->valid(q.data())) { blocked_ = true; return -1; }
      if (!steer(vertex(near), q.data(), buf, deadline)) return -1;
    }
    const int v = add_vertex(q.data(), VALID, false);
    buf.resize(buf.size() - nq);  // interior only
    add_valid_edge(near, v, buf);
    t.add(v, near, vertex(v), nq);
    return v;
  }

  std::vector<double> mid_;    // extend's midpoint probe
  std::vector<double> ext_q_;  // extend's new state (a scratch kept: extend runs per sample)

  // Grow both trees for `rounds` extensions; on meeting, fill `route` (s ... g).
  bool grow_trees(Tree& ta, Tree& tb, int s, int g, int rounds, const TimePoint& deadline,
                  PlanStats& st, std::vector<int>& route, double local_fraction) {
    std::vector<double> q;
    Tree* a = &ta;
    Tree* b = &tb;
    std::uniform_real_distribution<double> U(0.0, 1.0);
    std::normal_distribution<double> N(0.0, 1.0);
    const double range = constraint.dim() == 0 ? settings.tree_range : settings.tree_range_constrained;
    int rejected = 0;
    for (int r = 0; r < rounds; ++r) {
      if ((r & 3) == 0 && Clock::now() > deadline) return false;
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
      const int v = extend(*a, q.data(), reached, deadline, from, from < 0);
      if (rejected_) {
        // the sample fell beyond its nearest vertex's dynamic domain: no extension was
        // tried; the same tree draws again, without using up the round (up to `rounds`
        // such draws a round, the deadline checked as for the rounds)
        if (++rejected <= rounds) --r;
        if ((rejected & 3) == 0 && Clock::now() > deadline) return false;
        continue;
      }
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
          const int w = extend(*b, vertex(v), hit, deadline, last, last < 0, true);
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
          const auto tv = Clock::now();
          const bool ok = validate(route, deadline);
          st.t_validate += std::chrono::duration<double>(Clock::now() - tv).count();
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
};

}  // namespace regrasp
