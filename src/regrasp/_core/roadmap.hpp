// The roadmap kept across the queries of one manifold: vertices and edges, each unknown,
// valid or invalid until checked; the weighted A* that prefers proven edges; lazy route
// validation (an edge is steered only when a route needs it); densification by samples;
// and solved paths absorbed as proven edges for the next query.
#pragma once

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <queue>
#include <vector>

#include "nn.hpp"
#include "steering.hpp"

namespace regrasp {

class Roadmap : public Steering {
 public:
  using Steering::Steering;

  enum : char { UNKNOWN = 0, VALID = 1, INVALID = 2 };
  struct Edge {
    int to;
    double cost;
    int id;  // index into edges
  };
  struct EdgeData {
    int a, b;  // a < b
    char state = UNKNOWN;
    int proven = -1;  // the query that validated it (or added it valid)
    std::vector<double> path;  // interior waypoints from a to b (constrained edges), flattened
    long long checks = 0;      // collision checks its validation took (profiling)
    char probed = 0;           // its straight line's midpoint was found free
  };
  std::vector<double> verts;     // flattened nq x N
  std::vector<char> vstate;
  std::vector<std::vector<Edge>> adj;
  std::vector<EdgeData> edges;
  std::vector<char> query_vertex;  // start/goal of the current query, unmarked by clear_query
  int query_no_ = 0;               // queries planned so far on this roadmap
  std::vector<int> invalidated_;   // edges found invalid during the current query, in order
  NearIndex near_;                 // every vertex, for connect and query_end
  // the vertices a solved query's trees left unlinked: the next query on this roadmap links
  // them (connect) before it searches, so the query that grew them does not pay for it
  std::vector<int> pending_links_;
  double pending_budget_s_ = 0.0;  // the time they may take: a tenth of the query that grew them

  int num_vertices() const { return (int)vstate.size(); }
  const double* vertex(int i) const { return verts.data() + (size_t)i * nq; }

  void clear() {
    verts.clear();
    vstate.clear();
    adj.clear();
    edges.clear();
    query_vertex.clear();
    near_.clear();
    pending_links_.clear();
  }

  // The last query's start and goal become ordinary roadmap vertices (they are valid
  // states, and the validated edges that hang off them are what the next query on this
  // manifold reuses); the next query adds its own.
  void clear_query() { std::fill(query_vertex.begin(), query_vertex.end(), 0); }

  int add_vertex(const double* q, char state, bool is_query) {
    verts.insert(verts.end(), q, q + nq);
    vstate.push_back(state);
    adj.emplace_back();
    query_vertex.push_back(is_query ? 1 : 0);
    near_.insert(num_vertices() - 1, q, nq);
    return num_vertices() - 1;
  }

  // Links v to its k nearest valid vertices within max_edge (ties by vertex order).
  void connect(int v) {
    std::vector<std::pair<double, int>>& cand = cand_;
    near_.nearest_k(vertex(v), settings.k_neighbors, settings.max_edge,
                    [&](int i) { return i != v && vstate[i] != INVALID; }, cand);
    const int k = (int)cand.size();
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

  std::vector<std::pair<double, int>> cand_;  // connect's scratch

  // Stores an edge and lists it in both ends' adjacency, weighted by their distance.
  int push_edge(EdgeData&& e, int a, int b) {
    edges.push_back(std::move(e));
    const int id = (int)edges.size() - 1;
    const double c = dist(vertex(a), vertex(b));
    adj[a].push_back(Edge{b, c, id});
    adj[b].push_back(Edge{a, c, id});
    return id;
  }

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

  int add_lazy_edge(int a, int b) {
    EdgeData e;
    e.a = std::min(a, b);
    e.b = std::max(a, b);
    return push_edge(std::move(e), a, b);
  }

  int edge_between(int a, int b) const {
    for (const Edge& e : adj[a])
      if (e.to == b && edges[e.id].state != INVALID) return e.id;
    return -1;
  }

  char edge_state(int a, int b) const {
    for (const Edge& e : adj[a])
      if (e.to == b) return edges[e.id].state;
    return INVALID;
  }

  // The roadmap vertex for a query's (valid) end: the vertex already at that configuration
  // when an earlier query or path left one there (a repeated query then finds its proven
  // route without a new, unchecked edge to it), else a new vertex linked to its neighbours.
  int query_end(const double* q) {
    double d2 = 0.0;
    const int i = near_.nearest(q, [&](int j) { return vstate[j] != INVALID; }, &d2);
    if (i >= 0 && d2 <= 1e-24) {
      vstate[i] = VALID;
      query_vertex[i] = 1;
      connect(i);  // vertices added since it was linked
      return i;
    }
    const int v = add_vertex(q, VALID, true);
    connect(v);
    return v;
  }

  // ---------------------------------------------------------------- search and validation
  bool astar(int s, int g, std::vector<int>& route, const TimePoint& deadline,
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
    // (a proven route only: every edge costs its length, and the plain heuristic finds the
    // shortest one, which the inflated one, greedy, need not)
    const double w = known_only ? 1.0 : settings.unknown_edge_factor;
    open.emplace(w * dist(vertex(s), vertex(g)), s);
    long long pops = 0;
    while (!open.empty()) {
      const int v = open.top().second;
      open.pop();
      if (closed[v]) continue;
      closed[v] = 1;
      if ((++pops & 4095) == 0 && Clock::now() > deadline) return false;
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

  // Validate a route lazily: vertices first, then the midpoints of its unchecked straight
  // edges, then the edges from both ends inward.
  bool route_was_known_ = false;  // every edge of the last validated route was proven before it

  // the checks route validation spent this query on what it found free / in collision
  long long route_free_checks_ = 0, route_blocked_checks_ = 0;

  // Before any edge of a route is checked in full, the midpoint of each unchecked straight
  // edge, in the same order (from both ends inward), each edge once: an edge that blocks a
  // route mostly does so in its middle (a blocked edge took one or two checks in the
  // profiles), so one check per edge finds it, where checking the free edges before it in
  // full first spent hundreds on edges the failed route (and a pruned tree) then dropped.
  // A midpoint in collision makes its edge invalid: the straight edge passes through it.
  // On a manifold the local path is not the straight line: no probe there.
  bool probe_midpoints(const std::vector<int>& route) {
    if (!settings.probe_midpoints || constraint.dim() != 0) return true;
    probe_q_.resize(nq);
    const int m = (int)route.size() - 1;
    for (int k = 0; k < m; ++k) {
      const int i = (k % 2 == 0) ? k / 2 : m - 1 - k / 2;
      const int id = edge_between(route[i], route[i + 1]);
      if (id < 0) return false;
      EdgeData& e = edges[id];
      if (e.state != UNKNOWN || e.probed) continue;
      for (int j = 0; j < nq; ++j) probe_q_[j] = 0.5 * (vertex(e.a)[j] + vertex(e.b)[j]);
      const bool free = world->valid(probe_q_.data());
      (free ? route_free_checks_ : route_blocked_checks_) += 1;
      if (!free) {
        e.state = INVALID;
        invalidated_.push_back(id);
        return false;
      }
      e.probed = 1;
    }
    return true;
  }
  std::vector<double> probe_q_;

  bool validate(const std::vector<int>& route, const TimePoint& deadline) {
    route_was_known_ = true;
    for (int v : route) {
      if (vstate[v] == UNKNOWN) {
        vstate[v] = world->valid(vertex(v)) ? VALID : INVALID;
        (vstate[v] == VALID ? route_free_checks_ : route_blocked_checks_) += 1;
      }
      if (vstate[v] == INVALID) return false;
    }
    std::vector<double> buf;
    const int m = (int)route.size() - 1;
    if (!probe_midpoints(route)) return false;
    for (int k = 0; k < m; ++k) {
      const int i = (k % 2 == 0) ? k / 2 : m - 1 - k / 2;
      const int id = edge_between(route[i], route[i + 1]);
      if (id < 0) return false;
      EdgeData& e = edges[id];
      if (e.state == VALID) continue;
      route_was_known_ = false;
      if (Clock::now() > deadline) return false;
      const long long before = world->checks;
      const bool ok = steer(vertex(e.a), vertex(e.b), buf, deadline);
      e.checks = world->checks - before;
      (ok ? route_free_checks_ : route_blocked_checks_) += e.checks;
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

  void grow(int count, const TimePoint& deadline, PlanStats& st) {
    std::vector<double> q;
    for (int i = 0; i < count; ++i) {
      if ((i & 7) == 0 && Clock::now() > deadline) return;
      ++st.samples;
      if (!sample(q)) { ++st.projections_failed; continue; }
      const char state = world->valid(q.data()) ? VALID : INVALID;
      if (state == INVALID) continue;  // an invalid sample would never be used: do not keep it
      const int v = add_vertex(q.data(), state, false);
      connect(v);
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
};

}  // namespace regrasp
